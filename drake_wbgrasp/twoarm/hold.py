"""The hold test of the two-armed runs' final grasps (issue 26: a heavier
object, 5 kg, its weight in 6 directions): does the whole-body grasp hold
where the hands alone do not?

    python -m drake_wbgrasp.twoarm.hold --scenario-name twoarm_drum --out DIR
    python -m drake_wbgrasp.twoarm.hold --scenario-name twoarm_box box-sequence --trials 5
    python -m drake_wbgrasp.twoarm.hold --scenario-name twoarm_drum_hydroelastic --out DIR

The two-arm command's results folder keeps no final grasp, so each trial is
run again in this process (`TwoArmTrialRunner`, in the scenario's world: a
trial's result depends only on the seed and its index, the same trial as
the run's), its final grasp (positions, last command) handed to the
physics hold test (`trial.hold_test`) on the scenario's robot with the
object free at the trial's pose, of mass --mass-kg (default 5).

The rule, fixed before any result was read (docs/twoarm.md, "The hold test
at 5 kg"):
  - only the load changes with the question: weight m g, each direction
    duration_s, the same thresholds; the squeeze (the hand's grip, 0.1 rad
    on each closing joint) and the depth bound (a check on the contact
    model, 5 mm) do not scale with the load;
  - the squeeze is ramped (`RampedHoldTester`): the kinematic world hands
    over contacts at a gap of up to 0.2 mm, which the discrete solver does
    not see as contact in its first step, so a squeeze applied as a step is
    carried out unopposed (0.04-0.05 rad in 10 ms, a fingertip 5.95 mm
    deep on drum-sequence trial 0; 5.86 mm before the trials were run
    again on the exact box-cylinder reading); the command advances at most
    MAX_SQUEEZE_PER_STEP_RAD a time step, then holds settle_s;
  - a settle past the depth bound: the trial holds in no direction, with
    that reason; a direction past it under the load, or slipping: that
    direction does not hold, with its reason; the others are still tested
    from the same settled state.
Writes DIR/hold.csv (a row a trial), DIR/grasps.json (the final grasps)
and DIR/hold.md (the table). Exit status 0; 2 bad input (one line naming
the field, nothing run).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drake_wbgrasp.trial.hold_test import DIRECTIONS, HoldFailure, HoldTester

#: [ours] The squeeze's ramp: at most this much a time step on each closing
#: joint, rad (0.2 mm at a 10 cm lever: the kinematic world's touch band).
MAX_SQUEEZE_PER_STEP_RAD = 0.002
#: The plant's gravity, m/s^2 (Drake's default field), for the table's weight.
GRAVITY = 9.81
DIRECTION_NAMES = tuple(name for name, _, _ in DIRECTIONS)
#: The question's mass, kg (issue 26: "a heavier object, for example 5 kg").
DEFAULT_MASS_KG = "5"
EXIT_BAD_INPUT = 2


class RampedHoldTester(HoldTester):
    """`HoldTester` whose settle ramps the squeeze (MAX_SQUEEZE_PER_STEP_RAD)
    and whose directions are tested one by one, a physics check in one
    ending that one alone (`hold`)."""

    def __init__(self, scenario, **options):
        super().__init__(scenario, squeeze_ramp=MAX_SQUEEZE_PER_STEP_RAD, **options)

    def hold(self, robot_positions, robot_command, *, X_WO=None) -> dict:
        """The 6 directions' holds of one grasp (no slip ramp); never raises.

        Returns:
            hold_status ("ok" or "failed": the settle failed), hold_reason,
            settle_depth_m, and per direction held_<d> (0/1), reason_<d>
            ("" if held), depth_<d>_m, translation_<d>_m, rotation_<d>_deg;
            sim_s, wall_s.
        """
        start = time.perf_counter()
        row: dict = {"hold_status": "ok", "hold_reason": ""}
        for name in DIRECTION_NAMES:
            row.update({f"held_{name}": 0, f"reason_{name}": "", f"depth_{name}_m": math.nan,
                        f"translation_{name}_m": math.nan, f"rotation_{name}_deg": math.nan})
        self._max_penetration, self._min_margin = 0.0, math.inf
        sim = 0.0
        try:
            settled, X_WO = self._settle(robot_positions, robot_command, X_WO, [], False)
        except HoldFailure as failure:
            settled = None
            row.update(hold_status="failed", hold_reason=f"settle: {failure}")
        except (RuntimeError, ValueError) as error:  # Drake's: the solver, the inputs
            settled = None
            row.update(hold_status="failed",
                       hold_reason=f"settle: {type(error).__name__}: {error}".splitlines()[0])
        row["settle_depth_m"] = self._max_penetration
        if settled is None:
            for name in DIRECTION_NAMES:
                row[f"reason_{name}"] = "settle failed"
        else:
            sim += self.settle_time_s()
            settle_depth = self._max_penetration
            for name, axis, sign in DIRECTIONS:
                self._max_penetration = settle_depth
                sim += self._one_direction(row, name, settled, X_WO,
                                           sign * X_WO.rotation().col(axis))
        row.update(sim_s=sim, wall_s=time.perf_counter() - start)
        return row

    def _one_direction(self, row: dict, name: str, settled, X_WO, direction) -> float:
        """Fills one direction's columns of `row`; returns its sim time."""
        config = self.scenario.hold_test
        try:
            watch = self._released(settled, X_WO, direction, base=self._weight, rate=0.0,
                                   duration=config.duration_s, stop_on_slip=True, trace=None)
        except HoldFailure as failure:
            row[f"reason_{name}"] = f"{failure} under the load"
            row[f"depth_{name}_m"] = self._max_penetration
            return 0.0
        except (RuntimeError, ValueError) as error:  # Drake's: the solver, the inputs
            row[f"reason_{name}"] = f"{type(error).__name__}: {error}".splitlines()[0]
            return 0.0
        held = not watch.slipped
        row[f"held_{name}"] = int(held)
        row[f"translation_{name}_m"] = watch.translation
        row[f"rotation_{name}_deg"] = watch.rotation
        row[f"depth_{name}_m"] = self._max_penetration
        if not held:
            which = "moved" if watch.translation >= config.max_translation_m else "turned"
            row[f"reason_{name}"] = (f"slipped ({which}: {watch.translation * 1000:.1f} mm, "
                                     f"{watch.rotation:.1f} deg, at {watch.elapsed:.2f} s)")
        return watch.elapsed


def final_grasp_of_trial(runner, experiment: str, trial: int) -> dict:
    """Runs one trial of `runner` (a `TwoArmTrialRunner`) and returns its
    status, message, initial condition and final grasp (q, command)."""
    from drake_wbgrasp.trial.hold_test import final_grasp

    result = runner.run(experiment, trial)
    record = {"experiment": experiment, "trial": trial, "trial_status": result.status,
              "trial_message": result.message, "initial_condition": result.initial_condition}
    if result.status == "ok":
        q, command = final_grasp(runner, experiment)
        record.update(q=q.tolist(), command=command.tolist())
    return record


def hold_of_grasp(base_scenario, record: dict) -> dict:
    """The hold row of one trial's grasp record (`final_grasp_of_trial`)."""
    from drake_wbgrasp.trial.twoarm_starts import trial_scenario

    row = {"experiment": record["experiment"], "trial": record["trial"],
           "trial_status": record["trial_status"], "trial_message": record["trial_message"]}
    if record["trial_status"] != "ok":
        row.update(hold_status="failed", hold_reason=f"trial: {record['trial_message']}")
        for name in DIRECTION_NAMES:
            row.update({f"held_{name}": 0, f"reason_{name}": "trial failed"})
        return row
    tester = RampedHoldTester(trial_scenario(base_scenario, record["initial_condition"]))
    row.update(tester.hold(np.array(record["q"]), np.array(record["command"])))
    return row


def run_holds(scenario, experiments: Sequence[str], trials: Sequence[int], *,
              log=None, done=None) -> tuple[list, list]:
    """(hold rows, grasp records) of every (experiment, trial), in order;
    `done(rows, grasps)` after each trial (the command writes its files
    there, so that a run stopped part way keeps what it finished)."""
    import dataclasses

    from drake_wbgrasp.trial.twoarm_runner import TwoArmTrialRunner

    scenario = dataclasses.replace(scenario, hold_test=dataclasses.replace(
        scenario.hold_test, enabled=False))
    runner = TwoArmTrialRunner(scenario)
    rows, grasps = [], []
    for experiment in experiments:
        for trial in trials:
            start = time.perf_counter()
            record = final_grasp_of_trial(runner, experiment, trial)
            trial_wall = time.perf_counter() - start
            row = hold_of_grasp(scenario, record)
            row["trial_wall_s"] = trial_wall
            rows.append(row)
            grasps.append(record)
            if done is not None:
                done(rows, grasps)
            if log is not None:
                held = "".join("+" if row.get(f"held_{n}") else "." for n in DIRECTION_NAMES)
                print(f"{experiment} trial {trial}: {held} {row.get('hold_reason', '')} "
                      f"({trial_wall:.1f} s trial, {row.get('wall_s', 0.0):.1f} s hold)",
                      file=log, flush=True)
    return rows, grasps


def summarise(rows: Sequence[dict]) -> list[dict]:
    """Per run (experiment): trials, holds per direction, all six, the
    reasons of the non-holds (reason -> count, numbers stripped)."""
    table = []
    for experiment in dict.fromkeys(r["experiment"] for r in rows):
        mine = [r for r in rows if r["experiment"] == experiment]
        reasons: Counter = Counter()
        for r in mine:
            for name in DIRECTION_NAMES:
                if not r.get(f"held_{name}"):
                    reasons[_reason_kind(r.get(f"reason_{name}", ""), r)] += 1
        table.append({"experiment": experiment, "trials": len(mine),
                      **{name: sum(int(r.get(f"held_{name}", 0)) for r in mine)
                         for name in DIRECTION_NAMES},
                      "all_six": sum(all(r.get(f"held_{n}") for n in DIRECTION_NAMES)
                                     for r in mine),
                      "reasons": dict(reasons.most_common())})
    return table


def _reason_kind(reason: str, row: dict) -> str:
    """A non-hold's reason without its numbers."""
    if reason in ("settle failed", "trial failed"):
        words = row.get("hold_reason", "").split(" ")
        return f"{reason}: {words[1]}" if len(words) > 1 else reason
    if reason.startswith("slipped"):
        return "slipped (" + reason.split("(", 1)[1].split(":")[0] + ")"
    return reason.split(" ")[0] + (" under the load" if "under the load" in reason else "")


def table_markdown(table: Sequence[dict], mass_kg: float) -> str:
    """The per-run table as Markdown."""
    head = ("| run | trials | " + " | ".join(f"{n.replace('_', ' ')}" for n in DIRECTION_NAMES)
            + " | all 6 | reasons of the non-holds (direction-trials) |")
    lines = [f"Hold test at {mass_kg:g} kg (weight {mass_kg * GRAVITY:.2f} N), holds of trials "
             "per direction of the object's frame:", "", head,
             "|" + "---|" * (len(DIRECTION_NAMES) + 4)]
    for t in table:
        reasons = "; ".join(f"{k} {v}" for k, v in t["reasons"].items()) or "-"
        lines.append(f"| {t['experiment']} | {t['trials']} | "
                     + " | ".join(str(t[n]) for n in DIRECTION_NAMES)
                     + f" | {t['all_six']} | {reasons} |")
    return "\n".join(lines) + "\n"


def write(out: Path, rows: Sequence[dict], grasps: Sequence[dict], scenario) -> str:
    """Writes hold.csv, grasps.json, hold.md and the resolved scenario.yaml
    into `out`; returns the table."""
    from drake_wbgrasp.scenario.schema import scenario_to_yaml

    mass_kg = scenario.hold_test.mass_kg
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.yaml").write_text(scenario_to_yaml(scenario))
    columns = list(dict.fromkeys(key for row in rows for key in row))
    stream = io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    (out / "hold.csv").write_text(stream.getvalue())
    (out / "grasps.json").write_text(json.dumps(list(grasps)))
    text = table_markdown(summarise(rows), mass_kg)
    (out / "hold.md").write_text(text)
    return text


def _parser() -> argparse.ArgumentParser:
    """The two-arm command's options (the scenario's layers, --trials,
    --probes, --seed, EXPERIMENT) and --mass-kg; --out is this command's."""
    from drake_wbgrasp.twoarm import cli

    parser = cli.scenario_parser(
        "python -m drake_wbgrasp.twoarm.hold",
        "The physics hold test of a two-armed scenario's final grasps: each trial run "
        "again, its grasp held against the weight in 6 directions. Exit status 0 every "
        "trial and settle ran; 1 some failed (recorded with their reasons); 2 bad input.")
    parser.add_argument("--mass-kg", default=None,
                        help="the object's mass, kg (default 5, over the scenario's "
                             "hold_test.mass_kg)")
    parser.add_argument("--out", default="results_twoarm_hold", help="output folder")
    return parser


def load(argv: Sequence[str] | None) -> tuple:
    """(scenario, experiments, trials, out) of the command line, checked as
    the two-arm command checks it (`twoarm.cli.load`), with the mass.

    Raises:
        InputError: bad input, naming the field.
    """
    import dataclasses

    from drake_wbgrasp.scenario.errors import InputError
    from drake_wbgrasp.twoarm import cli

    args = _parser().parse_args(argv)
    scenario, experiments = cli.load(args)
    text = DEFAULT_MASS_KG if args.mass_kg is None else args.mass_kg
    try:
        mass = float(text)
    except ValueError:
        raise InputError("--mass-kg", text, "a number of kg > 0") from None
    if not (math.isfinite(mass) and mass > 0.0):
        raise InputError("--mass-kg", text, "a number of kg > 0")
    scenario = dataclasses.replace(scenario, hold_test=dataclasses.replace(
        scenario.hold_test, mass_kg=mass))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", args.out, "a folder (this is a file)")
    return scenario, experiments, range(scenario.experiment.trials), out


def main(argv: Sequence[str] | None = None) -> int:
    """Parses the command line and runs; returns the exit status (1 when a
    trial or a settle failed: every row says why)."""
    from drake_wbgrasp.scenario.errors import InputError

    try:
        scenario, experiments, trials, out = load(argv)
    except InputError as error:
        print(error.line(), file=sys.stderr)
        return EXIT_BAD_INPUT
    start = time.perf_counter()
    rows, grasps = run_holds(scenario, experiments, trials, log=sys.stderr,
                             done=lambda rows, grasps: write(out, rows, grasps, scenario))
    text = write(out, rows, grasps, scenario)
    failed = sum(row.get("hold_status") != "ok" for row in rows)
    print(text + f"\n{len(rows)} trials ({failed} failed), "
          f"{time.perf_counter() - start:.0f} s wall; see {out}/hold.csv")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
