"""The command `python -m drake_wbgrasp.landscape`: the error landscape.

Over a grid of palm poses about the object (yaw against its axis, roll about
it, tilt about the palm's finger direction: `poses.PalmPose`), in the
kinematic world, the palm is placed by the arm's inverse kinematics, brought
down and the hand closed as a probe does; landscape.csv gets one row a pose
(`poses.COLUMNS`), landscape_<quantity>.png the heat maps, landscape.md and
landscape.json the answers (`answers`): the least net force this hand
reaches, the net force at the palmar error's minimum, where thumb-fingers'
minimum lies, whether C1 and C3 can hold; with `--results DIR`, each
experiment's optimality gap there.

The scenario is built as the experiments command builds it (its options:
--scenario-name, --scenario, --object, --scenario-text, ...), over the
kinematic world (`world: !Kinematic {}`: an untagged `world:` mapping sets
its fields, e.g. `--scenario-text "world: {closing: together}"`).

Exit status: 0 done; 2 bad input (one line naming the field, nothing
written).
"""

from __future__ import annotations

import csv
import io
import multiprocessing
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from drake_wbgrasp.experiments.cli import (
    Parser,
    ParserExit,
    add_scenario_options,
    scenario_layers,
    workers_option,
    world_option_layer,
)
from drake_wbgrasp.experiments.runner import EXIT_BAD_INPUT, check_out_dir
from drake_wbgrasp.scenario.errors import InputError

#: The default grid, degrees: (start, stop, step), both ends in.
DEFAULT_YAWS, DEFAULT_ROLLS, DEFAULT_TILTS = "-90:90:10", "-40:40:10", "-20:20:10"
#: Poses per task sent to a worker.
CHUNK = 24


def _parser() -> Parser:
    parser = Parser(prog="python -m drake_wbgrasp.landscape",
                    description="The error landscape in the kinematic world: over a grid of "
                    "palm poses, the hand closed as a probe does; writes landscape.csv, "
                    "heat maps, landscape.md and landscape.json (docs/kinematic.md).")
    add_scenario_options(parser)
    for option, default, words in (
            ("--yaws", DEFAULT_YAWS, "the fingers against the object's axis (0 across)"),
            ("--rolls", DEFAULT_ROLLS, "the palm rocked about the object's axis"),
            ("--tilts", DEFAULT_TILTS, "the palm turned about its finger direction")):
        parser.add_argument(option, metavar="START:STOP:STEP", default=default,
                            help=f"{words}, degrees (default {default})")
    parser.add_argument("--results", metavar="DIR", action="append", default=[],
                        help="an experiments results folder: each experiment's optimality "
                        "gap there (repeat for more)")
    parser.add_argument("--workers", metavar="W", help="worker processes (default: the CPUs)")
    parser.add_argument("--out", metavar="DIR", default="landscape",
                        help="output folder (default landscape/)")
    parser.set_defaults(dask=None)
    return parser


def parse_range(option: str, text: str) -> list[float]:
    """START:STOP:STEP (degrees, both ends in) as the list of values.

    Raises:
        InputError: not three numbers, or a step that is not positive.
    """
    try:
        start, stop, step = (float(part) for part in text.split(":"))
    except ValueError:
        raise InputError(option, text, "START:STOP:STEP in degrees, e.g. -90:90:10") from None
    if not step > 0 or stop < start:
        raise InputError(option, text, "a step > 0 and STOP >= START")
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    return [round(start + k * step, 9) for k in range(count)]


_LANDSCAPE = None


def _start_worker(scenario_yaml: str) -> None:
    global _LANDSCAPE
    from drake_wbgrasp.landscape.poses import Landscape
    from drake_wbgrasp.scenario.schema import load_scenario
    from drake_wbgrasp.trial.runner import TrialRunner

    _LANDSCAPE = Landscape(TrialRunner(load_scenario(text=scenario_yaml, experiments=())))


def _evaluate(poses) -> list[dict]:
    return [_LANDSCAPE.evaluate(pose) for pose in poses]


def compute(scenario_yaml: str, poses: Sequence, workers: int) -> list[dict]:
    """Every pose's row, in the poses' order (the same whatever the workers)."""
    chunks = [poses[k:k + CHUNK] for k in range(0, len(poses), CHUNK)]
    if workers <= 1:
        _start_worker(scenario_yaml)
        return [row for chunk in chunks for row in _evaluate(chunk)]
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(
            "spawn"), initializer=_start_worker, initargs=(scenario_yaml,)) as pool:
        return [row for rows in pool.map(_evaluate, chunks) for row in rows]


def _csv_text(rows: Sequence[dict], columns: Sequence[str]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({key: (repr(value) if isinstance(value, float) else value)
                         for key, value in row.items()})
    return buffer.getvalue()


def main(argv: Sequence[str] | None = None) -> int:
    """Parses the command line and runs the landscape; the exit status."""
    from drake_wbgrasp.scenario.schema import (
        scenario_from_layers,
        scenario_to_yaml,
        validate_scenario,
    )
    from drake_wbgrasp.scenario.world import Kinematic
    from drake_wbgrasp.scenario.yaml_layers import name_by_option

    argv = list(sys.argv[1:] if argv is None else argv)
    layers = []
    try:
        args = _parser().parse_intermixed_args(argv)
        axes = [parse_range(option, getattr(args, option[2:]))
                for option in ("--yaws", "--rolls", "--tilts")]
        workers = workers_option(args)
        out_dir = check_out_dir(args.out)
        for folder in args.results:
            if not all((Path(folder) / name).is_file() for name in ("probes.csv", "trials.csv")):
                raise InputError("--results", folder,
                                 "a results folder with probes.csv and trials.csv")
        layers = [world_option_layer("kinematic"), *scenario_layers(args)]
        scenario = validate_scenario(scenario_from_layers(layers), experiments=())
        if not isinstance(scenario.world, Kinematic):
            raise InputError("world", type(scenario.world).__name__,
                             "!Kinematic (the landscape runs in the kinematic world)")
        return run(scenario_yaml=scenario_to_yaml(scenario), scenario=scenario, axes=axes,
                   workers=workers, out_dir=out_dir, results=args.results)
    except ParserExit as parser_exit:
        return parser_exit.status
    except InputError as error:
        print(name_by_option(error, layers).line(), file=sys.stderr)
        return EXIT_BAD_INPUT


def run(*, scenario_yaml: str, scenario, axes, workers: int, out_dir: Path,
        results: Sequence[str] = ()) -> int:
    """Computes the landscape over the grid `axes` (yaws, rolls, tilts) and
    writes its files into out_dir; 0."""
    from drake_wbgrasp.experiments.analysis import read_csv, select_ok
    from drake_wbgrasp.experiments.files import atomic_write_text
    from drake_wbgrasp.landscape import answers, figures, report
    from drake_wbgrasp.landscape.poses import COLUMNS, grid
    from drake_wbgrasp.scenario.objects import describe

    start = time.monotonic()
    poses = grid(*axes)
    rows = compute(scenario_yaml, poses, workers)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "landscape.csv", _csv_text(rows, COLUMNS))
    atomic_write_text(out_dir / "scenario.yaml", scenario_yaml)
    found = answers.answers(rows)
    least = {"palmar": (found["palmar_minimum"] or {}).get("palmar_error", float("nan")),
             "thumb_fingers": (found["thumb_fingers_minimum"] or {}).get(
                 "thumb_fingers_error", float("nan"))}
    gaps = {folder: answers.optimality_gaps(select_ok(
        read_csv(Path(folder) / "probes.csv"), read_csv(Path(folder) / "trials.csv")), least)
        for folder in results}
    title = f"{describe(scenario.object)}; kinematic world, closing {scenario.world.closing}"
    names = figures.write_heat_maps(rows, out_dir, title)
    settings = {"description": describe(scenario.object), "yaws": _axis(axes[0]),
                "rolls": _axis(axes[1]), "tilts": _axis(axes[2]), "poses": len(poses),
                "closing": scenario.world.closing, "model": scenario.model_url}
    report.write_report(out_dir, settings=settings, answers=found, gaps=gaps, figures=names,
                        wall_s=time.monotonic() - start)
    c1, c3 = found["c1_reachable"], found["c3_reachable"]
    print(f"{len(poses)} poses in {time.monotonic() - start:.1f} s; least Fig. 2 net force "
          f"{_force(found['least_net_force'])} N, at palmar's minimum "
          f"{_force(found['palmar_minimum'])} N; C1 reachable: {c1}, C3 reachable: {c3}; "
          f"see {out_dir / 'landscape.md'}", file=sys.stderr)
    return 0


def _axis(values: Sequence[float]) -> str:
    return f"{values[0]:g}..{values[-1]:g}" + (
        f" step {values[1] - values[0]:g}" if len(values) > 1 else "")


def _force(point) -> str:
    return "n/a" if point is None else f"{point['net_force']:.3g}"
