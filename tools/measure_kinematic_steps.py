"""The kinematic world's displacements and bounds, trial by trial.

Runs the experiments' trials in this process in the kinematic world (the
scenario's defaults and `--scenario-text` over `world: !Kinematic {}`) and
prints, per experiment, the median of each displacement's executed length
over its commanded length (probes.csv's `executed_length` and
`step_length`), over every displacement and over those no joint limit held
(`KinematicStats.displacements`), the first-order realisable part, and how
over those whose command the mechanism can make (first-order realisable
part at least 95 % of it) and no limit held, how often each safety bound of
the motions bound (`MotionLog`), and the world's checks (signed-distance
queries) per probe:

    python tools/measure_kinematic_steps.py --trials 40 --probes 40
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial.runner import TrialRunner


def measure(runner: TrialRunner, experiment: str, trials: int) -> dict:
    displacements, logs, checks = [], [], 0
    for trial in range(trials):
        result = runner.run(experiment, trial)
        if result.status != "ok":
            continue
        grasp = runner.diagram(experiment)
        context = runner.last_simulator.get_context()
        stats = grasp.controller.state(grasp.controller.GetMyContextFromRoot(context)).stats
        displacements += stats.displacements
        logs.append(stats.log)
        checks += stats.checks
    commanded = np.array([d.commanded for d in displacements])
    executed = np.array([d.executed for d in displacements]) / commanded
    realisable = np.array([d.realisable for d in displacements]) / commanded
    limited = np.array([d.limited for d in displacements])
    free = executed[~limited]
    # Where the command is one the mechanism can make (its first-order
    # realisable part at least 95 % of it) and no joint limit holds it.
    makeable = executed[~limited & (realisable >= 0.95)]
    counts = {key: sum(getattr(log, key) for log in logs) for key in (
        "pivot_capped", "iteration_capped", "clear_capped", "limit_bound", "collided",
        "wraps")}
    return {"displacements": len(displacements), "executed": float(np.median(executed)),
            "no_limit": float(np.median(free)) if len(free) else float("nan"),
            "no_limit_count": int(len(free)), "realisable": float(np.median(realisable)),
            "makeable": float(np.median(makeable)) if len(makeable) else float("nan"),
            "makeable_count": int(len(makeable)),
            "checks_per_probe": checks / max(1, len(logs)) / runner.scenario.experiment.probes,
            **counts}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--probes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenario-text", default="")
    args = parser.parse_args(argv)
    scenario = load_scenario(text=f"world: !Kinematic {{}}\nseed: {args.seed}\nexperiment: "
                             f"{{probes: {args.probes}, switch_probe: {args.probes // 2}}}\n"
                             + args.scenario_text)
    runner = TrialRunner(scenario)
    print("experiment | displacements | executed / commanded (median) | where no limit "
          "binds (count) | realisable / commanded | where realisable >= 0.95 and no limit "
          "(count) | checks per probe | bounds that bound")
    for experiment in EXPERIMENTS:
        start = time.process_time()
        m = measure(runner, experiment, args.trials)
        print(f"{experiment} | {m['displacements']} | {m['executed']:.3f} | {m['no_limit']:.3f}"
              f" ({m['no_limit_count']}) | {m['realisable']:.3f} | {m['makeable']:.3f} "
              f"({m['makeable_count']}) | {m['checks_per_probe']:.1f} |"
              f" pivot {m['pivot_capped']}, iterations {m['iteration_capped']}, lift "
              f"{m['clear_capped']}; limit held {m['limit_bound']}, collisions "
              f"{m['collided']}, wraps {m['wraps']} ({time.process_time() - start:.0f} s cpu)")


if __name__ == "__main__":
    main()
