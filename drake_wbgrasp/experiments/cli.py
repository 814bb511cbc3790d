"""The command `python -m drake_wbgrasp.experiments`: the paper's section 5
experiments.

`main` only turns the command line into a run: the scenario is built in
layers as Drake's hardware_sim builds its own (the defaults, `--scenario-name
NAME` from the shipped drake_wbgrasp/scenarios.yaml, `--scenario FILE`,
`--object SHAPE`, `--world WORLD`, `--scenario-text YAML`, then each
shortcut such as `--trials 2` as the YAML fragment `experiment: {trials:
2}`), and `runner.run` checks it once and runs it (see
drake_wbgrasp.experiments.runner for what is written, when, and how a run
is resumed).

Where trials run:
    --workers 1       in this process.
    --workers W       in W spawned worker processes, each building one runner and
                      reusing it; a worker that dies (killed, out of memory,
                      crashed) is replaced and its trial run again once.
    --dask ADDRESS    as tasks on a Dask distributed cluster (docs/scaling.md).
    --meshcat, --record DIR
                      in this process, drawn live in Meshcat and/or recorded.

Exit status: 0 every trial succeeded; 1 some trial failed; 2 bad input (one
line `error: <field>: <value>: <allowed>` on stderr, nothing written); 130 or
143 interrupted by SIGINT or SIGTERM (finished trials kept; finish with
--resume).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from drake_wbgrasp.experiments.runner import EXIT_BAD_INPUT, check_out_dir, run, select_experiments
from drake_wbgrasp.experiments.simulation import TrialRunners, ViewerOptions
from drake_wbgrasp.scenario.errors import InputError
from drake_wbgrasp.scenario.names import ALL, EXPERIMENTS

#: The shortcuts: (option, metavar, the scenario field it sets, help). Each is
#: a YAML layer over the scenario (`--trials 2`: `experiment: {trials: 2}`).
SHORTCUTS = (
    ("--trials", "N", "experiment.trials", "trials per experiment"),
    ("--probes", "N", "experiment.probes", "probes per trial"),
    ("--switch-probe", "K", "experiment.switch_probe",
     "last palmar probe of proximal-distal, 1..probes (default: half the probes)"),
    ("--seed", "S", "seed", "random seed (>= 0)"),
    ("--radius", "METRES", "object.radius",
     "the object's radius, m (a cylinder, sphere or capsule; a box or mesh has none)"),
)


def _destination(option: str) -> str:
    return option.removeprefix("--").replace("-", "_")


class ParserExit(Exception):
    """The parser asked to exit (--help): its status."""

    def __init__(self, status: int):
        super().__init__(status)
        self.status = status


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are InputError and that never exits."""

    def error(self, message: str):
        if message.startswith("argument "):
            field, _, what = message[len("argument "):].partition(": ")
            raise InputError(field, "(missing)" if "expected" in what else "?", what)
        if message.startswith("unrecognized arguments: "):
            raise InputError("arguments", message.split(": ", 1)[1],
                             "not recognised (see --help)")
        raise InputError("arguments", "?", message)

    def exit(self, status: int = 0, message: str | None = None):
        if message:
            sys.stderr.write(message)
        raise ParserExit(status)


def _parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="python -m drake_wbgrasp.experiments",
        description="Runs the experiments of Platt, Fagg & Grupen (ICRA 2003) §5 "
        "and writes probes.csv, trials.csv, scenario.yaml, figures, summary.json "
        "and report.md. The scenario is built in layers: the defaults, then "
        "--scenario-name, --scenario FILE, --object, --world, --scenario-text, then the "
        "shortcuts. "
        "Exit status: 0 all trials ok, 1 some failed, 2 bad input, 130/143 "
        "interrupted (finish with --resume).",
    )
    parser.add_argument(
        "experiment", nargs="*", metavar="EXPERIMENT",
        help=f"one or more of {', '.join(EXPERIMENTS)}, {ALL} (default {ALL})",
    )
    add_scenario_options(parser)
    parser.add_argument("--workers", metavar="W",
                        help="worker processes (default: the number of CPUs)")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="run the trials as tasks on the Dask scheduler at ADDRESS "
                        "(e.g. tcp://10.0.0.1:8786) instead of local workers; needs "
                        "the dask extra (see docs/scaling.md)")
    parser.add_argument("--out", metavar="DIR", default="results",
                        help="output folder (default results/)")
    parser.add_argument("--resume", action="store_true",
                        help="finish the run in --out: keep its finished trials and run "
                        "the others (same scenario and experiments); a new or empty "
                        "folder starts a run")
    parser.add_argument("--overwrite", action="store_true",
                        help="discard the run in --out (the files this command writes) "
                        "and start again")
    parser.add_argument("--meshcat", action="store_true",
                        help="show the trials live in Meshcat (runs them in this process)")
    parser.add_argument("--record", metavar="DIR",
                        help="write a self-contained HTML replay of each trial into DIR "
                        "(runs them in this process)")
    return parser


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    """The options that build the scenario's layers (see `scenario_layers`):
    the shortcuts, --scenario-name, --scenario and --scenario-text."""
    for option, metavar, _, words in SHORTCUTS:
        parser.add_argument(option, metavar=metavar, help=words)
    parser.add_argument("--hold-test", action="store_true",
                        help="after each trial, the physical hold test of its final grasp "
                        "(hold_test.enabled: about 3 s a trial)")
    parser.add_argument("--scenario-name", metavar="NAME",
                        help="a named scenario of drake_wbgrasp/scenarios.yaml (paper, "
                        "smoke, ...)")
    parser.add_argument("--scenario", metavar="FILE", help="scenario YAML file")
    parser.add_argument("--object", metavar="SHAPE",
                        help="the object's shape with its defaults, applied over --scenario "
                        "and under --scenario-text: " + ", ".join(_shape_names())
                        + " (docs/objects.md)")
    parser.add_argument("--world", metavar="WORLD",
                        help="the world, with its defaults, applied over --scenario and "
                        "--object and under --scenario-text: " + ", ".join(_world_names())
                        + " (hydroelastic: Drake's physics, the default; kinematic: the "
                        "paper's own setting, docs/kinematic.md)")
    parser.add_argument("--scenario-text", metavar="YAML",
                        help="scenario YAML applied over --scenario, --object and --world")


def _shape_names() -> list[str]:
    from drake_wbgrasp.scenario.objects import SHAPES

    return list(SHAPES)


def _world_names() -> list[str]:
    from drake_wbgrasp.scenario.world import WORLD_TYPES

    return list(WORLD_TYPES)


def world_option_layer(name: str):
    """`--world NAME` as a layer: `world: !Name {}` (the world's defaults, or
    the current world's fields if it is that world).

    Raises:
        InputError: an unknown world.
    """
    from drake_wbgrasp.scenario.world import WORLD_TYPES, world_tag
    from drake_wbgrasp.scenario.yaml_layers import YamlLayer

    if name not in WORLD_TYPES:
        raise InputError("--world", name, f"one of {', '.join(WORLD_TYPES)}")
    return YamlLayer(label="--world", option="--world", typed=name,
                     text=f"world: {world_tag(WORLD_TYPES[name])} {{}}\n")


def object_option_layer(shape: str):
    """`--object SHAPE` as a layer: `object: !Shape {}` (the shape's
    defaults, or the current object's fields if it has that shape).

    Raises:
        InputError: an unknown shape.
    """
    from drake_wbgrasp.scenario.objects import SHAPES, shape_tag
    from drake_wbgrasp.scenario.yaml_layers import YamlLayer

    if shape not in SHAPES:
        raise InputError("--object", shape, f"one of {', '.join(SHAPES)}")
    return YamlLayer(label="--object", option="--object", typed=shape,
                     text=f"object: {shape_tag(SHAPES[shape])} {{}}\n")


def scenario_layers(args: argparse.Namespace) -> list:
    """The scenario's layers, in the order they apply (from the options of
    `add_scenario_options`)."""
    from drake_wbgrasp.scenario.schema import named_scenario
    from drake_wbgrasp.scenario.yaml_layers import YamlLayer, option_layer

    layers = []
    if args.scenario_name is not None:
        layers.append(named_scenario(args.scenario_name))
    if args.scenario is not None:
        if not Path(args.scenario).is_file():
            raise InputError("--scenario", args.scenario, "an existing scenario YAML file")
        layers.append(YamlLayer(label=args.scenario, option="--scenario",
                                filename=args.scenario))
    if getattr(args, "object", None) is not None:
        layers.append(object_option_layer(args.object))
    if getattr(args, "world", None) is not None:
        layers.append(world_option_layer(args.world))
    if args.scenario_text is not None:
        layers.append(YamlLayer(label="--scenario-text", option="--scenario-text",
                                text=args.scenario_text))
    for option, _, field, _ in SHORTCUTS:
        typed = getattr(args, _destination(option))
        if typed is not None:
            layers.append(option_layer(option, field, typed))
    if getattr(args, "hold_test", False):
        layers.append(YamlLayer(label="--hold-test", option="--hold-test",
                                text="hold_test: {enabled: true}"))
    return layers


def workers_option(args: argparse.Namespace) -> int:
    """The worker count of --workers (default: the CPUs), checked against --dask
    and, where the parser has them, --meshcat and --record."""
    if args.dask is not None and args.workers is not None:
        raise InputError("--workers", args.workers,
                         "not used with --dask (the cluster's workers run the "
                         "trials; size it where you start them)")
    if getattr(args, "meshcat", False) or getattr(args, "record", None) is not None:
        if args.dask is not None:
            raise InputError("--dask", args.dask,
                             "not used with --meshcat or --record (one local viewer)")
        if args.record is not None and Path(args.record).exists() \
                and not Path(args.record).is_dir():
            raise InputError("--record", args.record, "a folder (this is a file)")
        return 1
    if args.workers is None:
        return os.cpu_count() or 1
    try:
        workers = int(args.workers)
    except ValueError:
        raise InputError("--workers", args.workers, "a whole number >= 1") from None
    if workers < 1:
        raise InputError("--workers", args.workers, "a whole number >= 1")
    return workers


def main(argv: Sequence[str] | None = None, *, runner_factory=None) -> int:
    """Parses the command line, checks it, and runs the experiments.

    Args:
        argv: the arguments after the program name (default sys.argv[1:]).
        runner_factory: builds the trial runners (default
            `simulation.TrialRunners`, with the viewer options of --meshcat
            and --record); see `runner.run`.

    Returns:
        The exit status: 0 all trials succeeded, 1 some failed, 2 bad input,
        130 or 143 interrupted by SIGINT or SIGTERM.
    """
    # drake's YAML reader, imported once a run is built: importing the package,
    # and --help, need no drake.
    from drake_wbgrasp.scenario.schema import scenario_from_layers
    from drake_wbgrasp.scenario.yaml_layers import name_by_option

    argv = list(sys.argv[1:] if argv is None else argv)
    layers = []
    try:
        args = _parser().parse_intermixed_args(argv)
        experiments = select_experiments(args.experiment)
        workers = workers_option(args)
        out_dir = check_out_dir(args.out)
        if args.resume and args.overwrite:
            raise InputError("--overwrite", "given with --resume",
                             "one or the other (--resume keeps the finished trials, "
                             "--overwrite discards them)")
        layers = scenario_layers(args)
        scenario = scenario_from_layers(layers)
        viewer = ViewerOptions(meshcat=bool(args.meshcat),
                               record_dir=None if args.record is None else Path(args.record))
        resume_argv = [arg for arg in argv if arg not in ("--resume", "--overwrite")]
        command = shlex.join(["python", "-m", "drake_wbgrasp.experiments", *resume_argv,
                              "--resume"])
        # run checks everything before it writes anything: an InputError from
        # it is bad input with nothing written.
        return run(scenario=scenario, experiments=experiments, out_dir=out_dir,
                   workers=workers, progress=True, resume=args.resume,
                   overwrite=args.overwrite, dask=args.dask, resume_command=command,
                   runner_factory=runner_factory or TrialRunners(viewer))
    except ParserExit as parser_exit:
        return parser_exit.status
    except InputError as error:
        print(name_by_option(error, layers).line(), file=sys.stderr)
        return EXIT_BAD_INPUT
