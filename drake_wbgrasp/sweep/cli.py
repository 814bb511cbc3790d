"""The command `python -m drake_wbgrasp.sweep`: the experiments over a grid of
scenario fields.

`main` only turns the command line into a sweep: the base scenario's layers
are the experiments command's (`experiments.cli.scenario_layers`: the
defaults, --scenario-name, --scenario, --scenario-text, the shortcuts), each
`--grid FIELD=V1,V2,...` is an axis (`grid.parse_axis`), and
`runner.run_sweep` checks every point and runs them (docs/sweep.md).

Exit status: 0 every trial of every point succeeded; 1 some trial failed
(recorded; the sweep completes); 2 bad input (one line `error: <field>:
<value>: <allowed>` on stderr, nothing written); 130 or 143 interrupted by
SIGINT or SIGTERM (finish with --resume).
"""

from __future__ import annotations

import shlex
import sys
from collections.abc import Sequence

from drake_wbgrasp.experiments.cli import (
    Parser,
    ParserExit,
    add_scenario_options,
    scenario_layers,
    workers_option,
)
from drake_wbgrasp.experiments.runner import EXIT_BAD_INPUT, check_out_dir, select_experiments
from drake_wbgrasp.scenario.errors import InputError
from drake_wbgrasp.scenario.names import ALL, EXPERIMENTS
from drake_wbgrasp.sweep.grid import parse_axis

#: Where a sweep writes when --out is not given.
DEFAULT_OUT = "sweep_results"


def _parser() -> Parser:
    parser = Parser(
        prog="python -m drake_wbgrasp.sweep",
        description="Runs the experiments of Platt, Fagg & Grupen (ICRA 2003) §5 at "
        "every point of a grid of scenario fields: one results folder per point "
        "(DIR/points/<i>_<slug>/, as python -m drake_wbgrasp.experiments writes it), "
        "plus DIR/sweep.csv, sweep.json and sweep.png (docs/sweep.md). Exit status: "
        "0 all trials ok, 1 some failed, 2 bad input, 130/143 interrupted (finish "
        "with --resume).",
    )
    parser.add_argument(
        "experiment", nargs="*", metavar="EXPERIMENT",
        help=f"one or more of {', '.join(EXPERIMENTS)}, {ALL} (default {ALL})")
    parser.add_argument(
        "--grid", action="append", default=[], metavar="FIELD=V1,V2,...",
        help="a dotted scenario field and its values, each read as YAML (quote a "
        "list: 'cylinder.position=[0, 0, 0],[0, 0, 0.01]'); repeat for more fields: "
        "the points are the product, the first --grid varying slowest")
    add_scenario_options(parser)
    parser.add_argument("--workers", metavar="W",
                        help="worker processes of each point's run (default: the "
                        "number of CPUs)")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="run every point's trials on the Dask scheduler at ADDRESS "
                        "(connected once) instead of local workers (docs/scaling.md)")
    parser.add_argument("--out", metavar="DIR", default=DEFAULT_OUT,
                        help=f"the sweep's folder (default {DEFAULT_OUT}/)")
    parser.add_argument("--resume", action="store_true",
                        help="finish the sweep in --out (same grid, scenario and "
                        "experiments): complete points are kept, a half-done one is "
                        "resumed, the others run")
    parser.add_argument("--overwrite", action="store_true",
                        help="discard the sweep in --out (its files and point folders) "
                        "and start again")
    return parser


def main(argv: Sequence[str] | None = None, *, runner_factory=None) -> int:
    """Parses the command line, checks it, and runs the sweep.

    Args:
        argv: the arguments after the program name (default sys.argv[1:]).
        runner_factory: builds the trial runners (default
            `simulation.TrialRunners()`); see `experiments.runner.run`.

    Returns:
        The exit status: 0 all trials succeeded, 1 some failed, 2 bad input,
        130 or 143 interrupted by SIGINT or SIGTERM.
    """
    # Imported here, as in the experiments command: --help needs no drake.
    from drake_wbgrasp.scenario.yaml_layers import name_by_option
    from drake_wbgrasp.sweep.runner import run_sweep

    argv = list(sys.argv[1:] if argv is None else argv)
    layers = []
    try:
        args = _parser().parse_intermixed_args(argv)
        axes = [parse_axis(text) for text in args.grid]
        experiments = select_experiments(args.experiment)
        workers = workers_option(args)
        out_dir = check_out_dir(args.out)
        if args.resume and args.overwrite:
            raise InputError("--overwrite", "given with --resume",
                             "one or the other (--resume keeps the complete points, "
                             "--overwrite discards them)")
        layers = scenario_layers(args)
        resume_argv = [arg for arg in argv if arg not in ("--resume", "--overwrite")]
        command = shlex.join(["python", "-m", "drake_wbgrasp.sweep", *resume_argv,
                              "--resume"])
        return run_sweep(scenario_layers=layers, axes=axes, experiments=experiments,
                         out_dir=out_dir, workers=workers, dask=args.dask,
                         resume=args.resume, overwrite=args.overwrite, progress=True,
                         resume_command=command, runner_factory=runner_factory)
    except ParserExit as parser_exit:
        return parser_exit.status
    except InputError as error:
        print(name_by_option(error, layers).line(), file=sys.stderr)
        return EXIT_BAD_INPUT
