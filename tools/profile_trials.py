"""Where a physics trial's time goes: cProfile and deterministic counts.

For each (experiment, trial) asked, one trial (the diagram built before, in
one process) under cProfile with a CPU timer (the machine is shared): its
CPU time, the time inside Drake's `AdvanceTo`, the Python systems'
callbacks, the final grasp's quality, the functions of most own time; and
counts that do not depend on the machine's load: the controller's ticks by
phase (each a `period` of sim time), the plant's steps (sim time over its
time step), the sim time per probe. With --timed, no cProfile (which
inflates the Python): the trial's CPU time and that of each phase's handler
and of the final grasp's quality. Prints a markdown table and writes the raw
numbers as JSON (profile.json, or timed.json).

    python tools/profile_trials.py --probes 20 --trials 0 1 --out DIR [--timed]
"""

from __future__ import annotations

import argparse
import collections
import cProfile
import json
import pstats
import time
from pathlib import Path

from drake_wbgrasp.controller.phases import Phases
from drake_wbgrasp.controller.probe import Mode
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial import outcome
from drake_wbgrasp.trial.runner import TrialRunner

#: Functions whose cumulative time is reported (a substring of pstats' key).
WATCHED = {
    "controller update": ("grasp_controller.py", "_update"),
    "logger update": ("logger.py", "_update"),
    "sensor": ("tactile.py", "_calc_summary"),
    "quality outcome": ("outcome.py", "quality_outcome"),
    "eps_inf": ("grasp_quality.py", "_expand_linf"),
    "AdvanceTo": ("~", "AdvanceTo"),
}


def _cumulative(stats: pstats.Stats, filename: str, name: str) -> float:
    total = 0.0
    for (file, _, function), (_, _, _, cumulative, _) in stats.stats.items():
        if file.endswith(filename) and name in function:
            total += cumulative
    return total


def _top(stats: pstats.Stats, count: int) -> list:
    """The `count` functions of most own time: (name, calls, own s, cumulative s)."""
    ranked = sorted(stats.stats.items(), key=lambda item: -item[1][2])[:count]
    return [(f"{Path(file).name}:{line}({name})", calls, own, cumulative)
            for (file, line, name), (_, calls, own, cumulative, _) in ranked]


def _counted(phases_cls):
    """Wraps Phases.handler to count the controller's ticks by mode."""
    counts: collections.Counter = collections.Counter()
    original = phases_cls.handler

    def handler(self, mode):
        counts[Mode(mode).name] += 1
        return original(self, mode)

    phases_cls.handler = handler
    return counts, lambda: setattr(phases_cls, "handler", original)


def timed(scenario, experiment: str, trial: int) -> dict:
    """One trial without cProfile: its CPU time, and the CPU time of each
    phase's handler (process_time around each call: two calls a tick)."""
    runner = TrialRunner(scenario)
    runner.diagram(experiment)
    spent: collections.Counter = collections.Counter()
    original = Phases.handler

    def handler(self, mode):
        function = original(self, mode)

        def call(tick, state):
            start = time.process_time()
            try:
                return function(tick, state)
            finally:
                spent[Mode(mode).name] += time.process_time() - start
        return call

    quality = outcome.quality_outcome

    def timed_quality(*args):
        start = time.process_time()
        try:
            return quality(*args)
        finally:
            spent["quality"] += time.process_time() - start

    Phases.handler, outcome.quality_outcome = handler, timed_quality
    cpu = time.process_time()
    try:
        result = runner.run(experiment, trial)
    finally:
        Phases.handler, outcome.quality_outcome = original, quality
    cpu = time.process_time() - cpu
    sim = runner.last_simulator.get_context().get_time()
    return {"experiment": experiment, "trial": trial, "status": result.status,
            "probes": len(result.probes), "cpu_s": cpu, "sim_s": sim,
            "phase_cpu_s": {k: v for k, v in spent.items() if k != "quality"},
            "quality_cpu_s": spent["quality"]}


def profile(scenario, experiment: str, trial: int) -> dict:
    """One trial profiled (CPU time: the machine is shared) and counted."""
    runner = TrialRunner(scenario)
    runner.diagram(experiment)
    counts, restore = _counted(Phases)
    profiler = cProfile.Profile(time.process_time)  # CPU seconds
    cpu, wall = time.process_time(), time.perf_counter()
    profiler.enable()
    result = runner.run(experiment, trial)
    profiler.disable()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    restore()
    stats = pstats.Stats(profiler)
    context = runner.last_simulator.get_context()
    sim = context.get_time()
    grasp = runner.diagram(experiment)
    snapshot = grasp.controller.state(grasp.controller.GetMyContextFromRoot(context)).last_probe
    period = scenario.controller.period
    return {
        "experiment": experiment, "trial": trial, "status": result.status,
        "probes": len(result.probes), "cpu_s": cpu, "wall_s": wall, "sim_s": sim,
        "plant_steps": round(sim / scenario.plant_config.time_step),
        "ticks": dict(counts), "tick_sim_s": {k: v * period for k, v in counts.items()},
        "final_contacts": None if snapshot is None else
        {"positions": snapshot.positions.tolist(), "normals": snapshot.normals.tolist()},
        "top_own": _top(stats, 40),
        "seconds": {key: _cumulative(stats, *where) for key, where in WATCHED.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--probes", type=int, default=20)
    parser.add_argument("--trials", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--experiments", nargs="+", default=list(EXPERIMENTS))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--timed", action="store_true",
                        help="no cProfile: CPU time of the trial and of each phase's handler")
    args = parser.parse_args()
    scenario = load_scenario(text=f"experiment: {{probes: {args.probes}}}")
    if args.timed:
        rows = [timed(scenario, e, t) for e in args.experiments for t in args.trials]
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "timed.json").write_text(json.dumps(rows, indent=1))
        for r in rows:
            phases = ", ".join(f"{k.lower()} {v:.2f}" for k, v in r["phase_cpu_s"].items())
            print(f"| {r['experiment']} {r['trial']} | {r['cpu_s']:.2f} | {r['sim_s']:.2f} | "
                  f"{sum(r['phase_cpu_s'].values()):.2f} | {r['quality_cpu_s']:.2f} | "
                  f"{phases} |")
        return
    rows = [profile(scenario, e, t) for e in args.experiments for t in args.trials]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "profile.json").write_text(json.dumps(rows, indent=1))
    modes = ["APPROACH_PALM", "CLOSE_FINGERS", "LIFT", "DISPLACE", "RETURN_TO_BEST"]
    print("| trial | cpu s | sim s | sim/probe | AdvanceTo | ctrl | logger | sensor | "
          "quality (eps_inf) | " + " | ".join(m.lower() for m in modes) + " |")
    for r in rows:
        s = r["seconds"]
        print(f"| {r['experiment']} {r['trial']} | {r['cpu_s']:.2f} | {r['sim_s']:.2f} | "
              f"{r['sim_s'] / max(1, r['probes']):.3f} | {s['AdvanceTo']:.2f} | "
              f"{s['controller update']:.2f} | {s['logger update']:.2f} | {s['sensor']:.2f} | "
              f"{s['quality outcome']:.2f} ({s['eps_inf']:.2f}) | "
              + " | ".join(f"{r['tick_sim_s'].get(m, 0):.2f}" for m in modes) + " |")


if __name__ == "__main__":
    main()
