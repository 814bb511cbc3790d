"""The command `python -m drake_wbgrasp.twoarm`: a two-armed scenario's
experiments (its `schedules:`), in the scenario's world: `twoarm_box` and
`twoarm_drum` are the kinematic world's, `twoarm_box_hydroelastic` and
`twoarm_drum_hydroelastic` the same on physics (`controller.twoarm_phases`;
the drum held against the chest at 1 N, docs/twoarm.md "Physics").

    python -m drake_wbgrasp.twoarm --scenario-name twoarm_box --workers 2 --out DIR
    python -m drake_wbgrasp.twoarm --scenario-name twoarm_drum --trials 2 --probes 8
    python -m drake_wbgrasp.twoarm --scenario-name twoarm_drum_hydroelastic --workers 2

The scenario is built in layers as the experiments command builds it (the
defaults, --scenario-name, --scenario FILE, --world, --scenario-text, then
the shortcuts). `--record DIR` writes, as the experiments command's does, every
trial run (each of --trials of each chosen experiment) as a self-contained
HTML replay DIR/{experiment}_trial{NNN}.html, running them in this process
(`visualization.twoarm_replay`: its camera frames both hands). Exit
status: 0 every trial succeeded; 1 some trial failed; 2 bad input (one line
`error: <field>: <value>: <allowed>` on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from drake_wbgrasp.scenario.errors import InputError
from drake_wbgrasp.scenario.robot import UpperBody
from drake_wbgrasp.scenario.schema import (
    named_scenario,
    scenario_from_layers,
    validate_scenario,
)
from drake_wbgrasp.scenario.yaml_layers import YamlLayer

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise InputError("arguments", "?", message)


def scenario_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """A parser with the options that build and choose a two-armed run (the
    scenario's layers, --trials, --probes, --seed, EXPERIMENT), read by
    `load`; bad options raise InputError."""
    parser = _Parser(prog=prog, description=description)
    parser.add_argument("experiment", nargs="*", help="the scenario's schedules to run "
                        "(default: all of them)")
    parser.add_argument("--scenario-name", default="twoarm_box",
                        help="a named scenario (default twoarm_box)")
    parser.add_argument("--scenario", metavar="FILE", help="a scenario YAML file")
    parser.add_argument("--scenario-text", metavar="YAML", help="inline scenario YAML")
    parser.add_argument("--trials", help="trials per experiment")
    parser.add_argument("--probes", help="probes per trial")
    parser.add_argument("--seed", help="random seed (>= 0)")
    parser.add_argument("--world", metavar="WORLD",
                        help="the world, with its defaults, applied over --scenario and "
                        "under --scenario-text: hydroelastic (physics) or kinematic (the "
                        "scenario's own: the two-armed scenarios name !Kinematic)")
    return parser


def _parser() -> argparse.ArgumentParser:
    parser = scenario_parser("python -m drake_wbgrasp.twoarm",
                             "Runs a two-armed scenario's experiments (issue 26).")
    parser.add_argument("--workers", default="1", help="worker processes (default 1)")
    parser.add_argument("--out", default="results_twoarm", help="output folder")
    parser.add_argument("--record", metavar="DIR",
                        help="write a self-contained HTML replay of each trial into DIR, "
                        "EXPERIMENT_trialNNN.html, every trial of the chosen experiments "
                        "(runs them in this process, whatever --workers; the camera in "
                        "front of the object, framing both hands)")
    return parser


def load(args) -> tuple:
    """(scenario, experiments) of the parsed arguments, checked.

    Raises:
        InputError: bad input, naming the field.
    """
    from drake_wbgrasp.experiments.cli import world_option_layer

    layers = [named_scenario(args.scenario_name)]
    if args.scenario:
        layers.append(YamlLayer(label=args.scenario, option="--scenario",
                                filename=args.scenario))
    if getattr(args, "world", None) is not None:
        layers.append(world_option_layer(args.world))
    if args.scenario_text:
        layers.append(YamlLayer(label="--scenario-text", option="--scenario-text",
                                text=args.scenario_text))
    for option, path in (("trials", "experiment: {trials: %s}"),
                         ("probes", "experiment: {probes: %s}"), ("seed", "seed: %s")):
        value = getattr(args, option)
        if value is not None:
            layers.append(YamlLayer(label=f"--{option}", option=f"--{option}",
                                    text=path % value))
    scenario = validate_scenario(scenario_from_layers(layers), experiments=())
    if not isinstance(scenario.robot, UpperBody):
        raise InputError("robot", type(scenario.robot).__name__, "!UpperBody (two arms)")
    names = [s.name for s in scenario.schedules]
    if not names:
        raise InputError("schedules", "[]", "at least one experiment of the scenario's own")
    chosen = args.experiment or names
    for name in chosen:
        if name not in names:
            raise InputError("EXPERIMENT", name, "one of " + ", ".join(names))
    from drake_wbgrasp.trial.diagram import check_schedules

    check_schedules(scenario)
    workers = getattr(args, "workers", "1")
    if not str(workers).isdigit() or int(workers) < 1:
        raise InputError("--workers", workers, "an integer >= 1")
    record = getattr(args, "record", None)
    if record is not None and Path(record).exists() and not Path(record).is_dir():
        raise InputError("--record", record, "a folder (this is a file)")
    return scenario, [n for n in names if n in chosen]


def main(argv: Sequence[str] | None = None) -> int:
    """Parses the command line and runs; returns the exit status."""
    try:
        args = _parser().parse_args(argv)
        scenario, experiments = load(args)
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from drake_wbgrasp.twoarm.run import run

    summary = run(scenario=scenario, experiments=experiments, out_dir=args.out,
                  workers=int(args.workers), record_dir=args.record)
    failed = sum(summary["failed"].values())
    print(f"{sum(1 for _ in experiments)} experiments, {failed} failed trials, "
          f"{summary['wall_s']:.0f} s; see {args.out}/report.md")
    return 1 if failed else 0
