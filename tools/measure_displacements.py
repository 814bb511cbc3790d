"""Measures what each displacement (DISPLACE phase) commands and what it executes.

A regrasp step asks the contact that moves most to move `controller.step_size`
(docs/method.md); the displacement is a resolved-rate motion that ends when it
stalls, reaches motion_tolerance, runs into the object or times out
(drake_wbgrasp/controller/phases.py, `Phases.displace`). This runs one trial
per (experiment, step size) in this process and, for that run only, wraps
`Phases.displace` and the helpers it calls (`HandKinematics.resolved_rate`,
`HandKinematics.corner_scale`, `Phases._stalled`, `Phases.collided`,
`SpeedLaws.open_step`) to record, per displacement phase:

  - commanded: the distance from the point that moves most (the target point
    with the largest commanded displacement) at the configuration commanded
    on the phase's first tick to its target;
  - realisable: how far the damped least-squares solve over the joints the
    space may move (the controller's `damping`) would carry that point along
    its commanded displacement, at the commanded configuration, were all
    the commanded displacements asked of it in one step (J J+ dx): what a
    rigid palm or a kinematic chain can do;
  - executed: how far the plant moved that point from the phase's first tick
    to its last (measured positions, in a context of the tool's own), and
    its share: the motion along the commanded displacement from the
    commanded start (probes.csv's executed_length) over the commanded;
  - the corner-speed scale: per tick, the fraction of the resolved-rate step
    that `HandKinematics.corner_scale` let through (1: not bound), its
    median over the phase's ticks, and the same with every corner held to
    MAX_POINT_SPEED (the slow bound alone, as without the clearance law);
  - the palm origin's motion over the same ticks, and the phase's duration;
  - why the phase ended: collided (a region pressed harder than GUARD_FORCE),
    reached motion_tolerance, compromise reached (the realisable part of the
    error, `RateStep.realisable`, within motion_tolerance), stalled (joint
    speed: the joints' command moved slower than STALL_JOINT_SPEED), stalled
    (progress: over STALL_TIME the measured joints carried out less than
    controller.stall_share of their commanded motion), or max_phase_time,
    in that order when several hold on the last tick.

The originals are put back after each run. To run it (a few minutes):

    python tools/measure_displacements.py --experiments palmar,thumb-fingers \
        --steps 0.005,0.01,0.02 --json /tmp/displacements.json

It prints a markdown table with one row per (experiment, step size) over the
phases that had targets: their number, medians of the commanded, realisable
and executed motion (mm), of each phase's executed share of its commanded,
of the palm origin's motion (mm), of the corner-speed scale (with the
clearance law, and the slow bound's alone), the duration (s) and the count
of each end reason.
Phases with no targets (a re-acquisition or a hold) are left out and counted
in the notes under the table. `--scenario-text` measures another setting (for
example `controller: {stall_share: 0.0}`).
"""

import argparse
import collections
import contextlib
import itertools
import json

import numpy as np

from drake_wbgrasp.controller.hand_model import HandKinematics
from drake_wbgrasp.controller.motion_end import STALL_JOINT_SPEED
from drake_wbgrasp.controller.phases import GUARD_FORCE, Phases
from drake_wbgrasp.controller.probe import Mode
from drake_wbgrasp.controller.speed_laws import SpeedLaws
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.station.kinematics import damped_least_squares
from drake_wbgrasp.trial.runner import TrialRunner

#: The methods wrapped while a run is recorded, as (class, name).
WRAPPED = ((Phases, "displace"), (Phases, "_stalled"), (Phases, "collided"),
           (HandKinematics, "resolved_rate"), (HandKinematics, "corner_scale"),
           (SpeedLaws, "open_step"))
#: The end reasons of a phase with targets, in the table's order.
REASONS = ("reached motion_tolerance", "compromise reached", "stalled (progress)",
           "stalled (joint speed)", "collided", "max_phase_time", "unknown")
COLUMNS = ("experiment", "step m", "n", "median commanded mm", "median realisable mm",
           "median executed mm (min-max)", "median executed share",
           "median palm origin mm", "median corner-speed scale (slow bound alone)",
           "median duration s (max)", "end reasons")


class DisplaceRecorder:
    """Records every displacement phase of the trials run inside `installed`."""

    def __init__(self):
        self.phases: list[dict] = []
        self._phase: dict | None = None
        self._tick: dict = {}
        self._on = False
        self._contexts: dict = {}

    @contextlib.contextmanager
    def installed(self):
        """Wraps the methods of WRAPPED in this process; puts them back on exit."""
        originals = {name: vars(cls)[name] for cls, name in WRAPPED}
        wrappers = self._wrappers(originals)
        try:
            for cls, name in WRAPPED:
                setattr(cls, name, wrappers[name])
            yield self
        finally:
            for cls, name in WRAPPED:
                setattr(cls, name, originals[name])
            self._phase, self._on = None, False

    def _wrappers(self, originals: dict) -> dict:
        def resolved_rate(hk, *args, **kwargs):
            out = originals["resolved_rate"](hk, *args, **kwargs)
            if self._on:
                self._tick.update(worst=float(out.worst), speed=float(out.joint_speed))
            return out

        def stalled(phases, tick, s, step, mask, tolerance):
            out = originals["_stalled"](phases, tick, s, step, mask, tolerance)
            if self._on:
                compromise = step.realisable < tolerance
                moved = np.linalg.norm(step.command[mask] - s.qa_command[mask])
                by_speed = not compromise and moved < STALL_JOINT_SPEED * phases.config.period
                self._tick.update(stalled=bool(out[0]), compromise=bool(out[0] and compromise),
                                  by_speed=bool(out[0] and by_speed), tolerance=tolerance)
            return out

        def collided(phases, tick):
            out = originals["collided"](phases, tick)
            if self._on:
                self._tick.update(collided=bool(out), max_force=float(np.max(tick.force)),
                                  hit=[phases.hand.region_names[i] for i in
                                       np.flatnonzero(tick.force > GUARD_FORCE)])
            return out

        def corner_scale(hk, qa, new, palm_jacobian=None, clearance=None):
            out = originals["corner_scale"](hk, qa, new, palm_jacobian, clearance)
            if self._on:
                slow = out if clearance is None else \
                    originals["corner_scale"](hk, qa, new, palm_jacobian, None)
                self._tick.update(corner_scale=float(out), slow_scale=float(slow))
            return out

        def open_step(laws, s, qa):
            out = originals["open_step"](laws, s, qa)
            if self._on:
                self._tick["hand_done"] = bool(out[1])
            return out

        def displace(phases, tick, s):
            if self._phase is None or self._phase["phase_start"] != s.phase_start:
                self._begin(phases, tick, s)
            self._tick.clear()
            self._on = True
            try:
                new = originals["displace"](phases, tick, s)
            finally:
                self._on = False
            self._phase["ticks"] += 1
            if "corner_scale" in self._tick:
                self._phase["corner_scales"].append(self._tick["corner_scale"])
                self._phase["slow_scales"].append(self._tick["slow_scale"])
            if new.mode != Mode.DISPLACE:
                self.phases.append(self._finish(phases, tick))
                self._phase = None
            return new

        return {"displace": displace, "_stalled": stalled, "collided": collided,
                "resolved_rate": resolved_rate, "corner_scale": corner_scale,
                "open_step": open_step}

    def _at(self, hk: HandKinematics, q: np.ndarray, targets) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) the target points and (3,) the palm origin in the world at
        robot positions q, in a context of the recorder's own (the
        controller's scratch context is left alone), m."""
        context = self._contexts.get(hk)
        if context is None:
            context = self._contexts[hk] = hk.plant.CreateDefaultContext()
        hk.plant.SetPositions(context, hk.kin.robot, q)
        points = [hk.frame(t.body_index).CalcPoseInWorld(context).multiply(t.p_BQ)
                  for t in targets]
        palm = hk.frame(hk.hand.palm_body_index).CalcPoseInWorld(context).translation()
        return np.array(points, dtype=float).reshape(-1, 3), np.array(palm, dtype=float)

    def _realisable(self, phases: Phases, s, targets, goal, p_command) -> np.ndarray:
        """(N,) how far one damped least-squares solve over the space's
        joints carries each target point toward its goal (along its
        commanded displacement), at the commanded configuration, m (J J+ dx:
        the linear part a rigid body can do)."""
        if not targets:
            return np.zeros(0)
        hk = phases.hk
        context = self._contexts[hk]
        hk.plant.SetPositions(context, hk.kin.robot, hk.kin.full_positions(s.qa_command))
        J = np.vstack([hk.kin.points_jacobian(context, hk.frame(t.body_index),
                                              np.asarray(t.p_BQ).reshape(1, 3))
                       for t in targets])
        mask = phases.displace_mask(phases.spaces[s.space_index])
        dx = (goal - p_command).reshape(-1)
        moved = J[:, mask] @ damped_least_squares(J[:, mask], dx, phases.config.damping)
        dx, moved = dx.reshape(-1, 3), moved.reshape(-1, 3)
        size = np.linalg.norm(dx, axis=1)
        return np.divide((moved * dx).sum(axis=1), size, out=np.zeros_like(size),
                         where=size > 0.0)

    def _begin(self, phases: Phases, tick, s) -> None:
        hk = phases.hk
        targets = tuple(s.targets)
        p_command, _ = self._at(hk, hk.kin.full_positions(s.qa_command), targets)
        p_measured, palm = self._at(hk, tick.q, targets)
        if not targets:
            kind = "empty"
        elif s.decision == "backtrack":
            kind = "after_return"  # the step taken again after RETURN_TO_BEST
        else:
            kind = "step"
        goal = np.array([t.p_WQ_target for t in targets], dtype=float).reshape(-1, 3)
        self._phase = dict(
            phase_start=s.phase_start, kind=kind, decision=s.decision,
            probes_done=int(s.probes_done), targets=targets, goal=goal,
            realisable=self._realisable(phases, s, targets, goal, p_command),
            p_command=p_command, p_measured=p_measured, palm=palm, ticks=0,
            corner_scales=[], slow_scales=[])

    def _finish(self, phases: Phases, tick) -> dict:
        phase, last = self._phase, self._tick
        targets = phase["targets"]
        p_end, palm_end = self._at(phases.hk, tick.q, targets)
        elapsed = float(tick.time - phase["phase_start"])
        record = dict(
            kind=phase["kind"], decision=phase["decision"], probes_done=phase["probes_done"],
            regions=[t.region for t in targets], start_s=float(phase["phase_start"]),
            end_s=float(tick.time), duration_s=elapsed, ticks=phase["ticks"],
            reason=end_reason(bool(targets), last, elapsed, phases.config),
            worst_end_m=last.get("worst", 0.0), max_force_end_n=last.get("max_force", 0.0),
            hit=last.get("hit", []) if last.get("collided", False) else [],
            palm_moved_m=float(np.linalg.norm(palm_end - phase["palm"])),
            corner_scale_median=(float(np.median(phase["corner_scales"]))
                                 if phase["corner_scales"] else 1.0),
            slow_scale_median=(float(np.median(phase["slow_scales"]))
                               if phase["slow_scales"] else 1.0))
        if targets:
            commanded = np.linalg.norm(phase["goal"] - phase["p_command"], axis=1)
            i = int(np.argmax(commanded))
            record["stretch_m"] = stretch(targets, phase["goal"] - phase["p_command"],
                                          phase["p_command"])
            record.update(
                commanded_m=float(commanded[i]),
                realisable_m=float(phase["realisable"][i]),
                executed_m=float(np.linalg.norm(p_end[i] - phase["p_measured"][i])),
                # As probes.csv's executed_length: from the commanded start,
                # along the commanded displacement.
                executed_along_m=float((p_end[i] - phase["p_command"][i])
                                       @ (phase["goal"][i] - phase["p_command"][i])
                                       / max(commanded[i], 1e-12)),
                remaining_m=float(np.linalg.norm(phase["goal"][i] - p_end[i])))
        return record


def stretch(targets, deltas: np.ndarray, points: np.ndarray) -> float:
    """The largest change of distance between two target points on one body
    that the commanded displacements ask for, m: no motion of a rigid body
    can carry it out (the palmar pads on the palm)."""
    largest = 0.0
    for i, j in itertools.combinations(range(len(targets)), 2):
        if targets[i].body_index != targets[j].body_index:
            continue
        line = points[j] - points[i]
        size = float(np.linalg.norm(line))
        if size > 0.0:
            largest = max(largest, abs(float((deltas[j] - deltas[i]) @ line)) / size)
    return largest


def end_reason(has_targets: bool, last: dict, elapsed: float, config) -> str:
    """Why a displacement ended, from its last tick's values (see the module's
    docstring for the order)."""
    if not has_targets:
        return "no targets"
    if last.get("collided", False):
        return "collided"
    reached = last.get("worst", float("inf")) < last.get("tolerance", config.motion_tolerance)
    if (reached or last.get("stalled", False)) and last.get("hand_done", True):
        if reached:
            return "reached motion_tolerance"
        if last.get("compromise"):
            return "compromise reached"
        return "stalled (joint speed)" if last.get("by_speed") else "stalled (progress)"
    if elapsed >= config.max_phase_time:
        return "max_phase_time"
    return "unknown"


def run_one(experiment: str, step: float, *, trial: int, probes: int, seed: int,
            scenario_text: str = "") -> dict:
    """One trial of `experiment` at step size `step` (over the scenario of
    `scenario_text`, YAML), its displacements recorded."""
    text = (f"seed: {seed}\n"
            f"experiment: {{probes: {probes}, switch_probe: {max(1, probes // 2)}}}\n"
            f"controller: {{step_size: {step}}}\n")
    base = load_scenario(text=scenario_text) if scenario_text else None
    runner = TrialRunner(load_scenario(scenario=base, text=text))
    recorder = DisplaceRecorder()
    with recorder.installed():
        result = runner.run(experiment, trial)
    return dict(experiment=experiment, step_size=step, trial=trial, probes=probes, seed=seed,
                status=result.status, message=result.message, wall_s=result.wall_s,
                phases=recorder.phases)


def table_row(run: dict) -> str:
    """The run's markdown row over its phases with targets."""
    moving = [p for p in run["phases"] if p["kind"] != "empty"]
    label = run["experiment"] if "trial" not in run else \
        f"{run['experiment']} (trial {run['trial']})"
    cells = [label, f"{run['step_size']:g}", str(len(moving))]
    if not moving:
        return "| " + " | ".join(cells + ["-"] * (len(COLUMNS) - len(cells))) + " |"
    mm = {key: 1e3 * np.array([p[key] for p in moving])
          for key in ("commanded_m", "realisable_m", "executed_m", "palm_moved_m")}
    scale = np.array([p["corner_scale_median"] for p in moving])
    slow = np.array([p["slow_scale_median"] for p in moving])
    share = np.array([p["executed_along_m"] / p["commanded_m"] for p in moving
                      if p["commanded_m"] > 0.0])
    duration = np.array([p["duration_s"] for p in moving])
    reasons = collections.Counter(p["reason"] for p in moving)
    executed = mm["executed_m"]
    cells += [f"{np.median(mm['commanded_m']):.2f}", f"{np.median(mm['realisable_m']):.2f}",
              f"{np.median(executed):.2f} ({executed.min():.2f}-{executed.max():.2f})",
              f"{np.median(share):.2f}" if len(share) else "-",
              f"{np.median(mm['palm_moved_m']):.2f}",
              f"{np.median(scale):.3f} ({np.median(slow):.3f})",
              f"{np.median(duration):.3f} ({duration.max():.3f})",
              ", ".join(f"{reason} {reasons[reason]}" for reason in REASONS if reasons[reason])]
    return "| " + " | ".join(cells) + " |"


def notes(run: dict) -> list[str]:
    """What the row leaves out: a failed trial, phases with no targets, steps
    taken again after a backtrack."""
    name = f"{run['experiment']} at {run['step_size']:g} m"
    lines = []
    if run["status"] != "ok":
        lines.append(f"{name}: trial {run['status']}: {run['message']}")
    empty = [p for p in run["phases"] if p["kind"] == "empty"]
    if empty:
        durations = ", ".join(f"{p['duration_s']:.3f}" for p in empty)
        lines.append(f"{name}: {len(empty)} phases with no targets, not counted "
                     f"(durations {durations} s)")
    stretched = [p["stretch_m"] for p in run["phases"] if p.get("stretch_m", 0.0) > 0.0]
    if stretched:
        lines.append(f"{name}: {len(stretched)} ask two points on one body to move apart or "
                     f"together, by a median {1e3 * float(np.median(stretched)):.2f} mm "
                     "(no rigid motion can)")
    hits = collections.Counter(region for p in run["phases"] for region in p.get("hit", []))
    if hits:
        lines.append(f"{name}: collided on " + ", ".join(
            f"{region} {count}" for region, count in hits.most_common()))
    again = [p for p in run["phases"] if p["kind"] == "after_return"]
    if again:
        commanded = ", ".join(f"{1e3 * p['commanded_m']:.2f}" for p in again)
        lines.append(f"{name}: {len(again)} counted are the step taken again after a "
                     f"backtrack (commanded {commanded} mm)")
    return lines


def _list(kind, text: str) -> list:
    return [kind(item) for item in text.split(",") if item.strip()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiments", default="palmar,thumb-fingers",
                        help="comma-separated experiments (default palmar,thumb-fingers)")
    parser.add_argument("--steps", default="0.005,0.01,0.02",
                        help="comma-separated controller.step_size values, m")
    parser.add_argument("--trial", default="0",
                        help="comma-separated trial indices (several: a row per trial "
                             "and one over them all)")
    parser.add_argument("--probes", type=int, default=8, help="experiment.probes")
    parser.add_argument("--seed", type=int, default=0, help="the scenario's seed")
    parser.add_argument("--scenario-text", default="", metavar="YAML",
                        help="scenario fields under the tool's own (for example "
                             "'controller: {stall_share: 0.0}')")
    parser.add_argument("--json", metavar="OUT", help="also write every phase's record here")
    args = parser.parse_args()
    experiments, steps = _list(str.strip, args.experiments), _list(float, args.steps)
    trials = _list(int, args.trial)
    unknown = sorted(set(experiments) - set(EXPERIMENTS))
    if unknown:
        parser.error(f"--experiments: unknown {', '.join(unknown)}; one of {EXPERIMENTS}")
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS), flush=True)
    runs = []
    for experiment in experiments:
        for step in steps:
            these = []
            for trial in trials:
                these.append(run_one(experiment, step, trial=trial, probes=args.probes,
                                     seed=args.seed, scenario_text=args.scenario_text))
                print(table_row(these[-1]), flush=True)
            runs += these
            if len(these) > 1:
                pooled = dict(experiment=f"{experiment} (trials {args.trial})",
                              step_size=step, phases=[p for r in these for p in r["phases"]])
                print(table_row(pooled), flush=True)
            if args.json:
                with open(args.json, "w") as file:
                    json.dump(runs, file, indent=1)
    lines = [line for run in runs for line in notes(run)]
    if lines:
        print()
        print("\n".join(lines))


if __name__ == "__main__":
    main()
