"""The bench's entry points: `run` (from Python) and `main`
(`python -m drake_wbgrasp.bench`)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
from collections.abc import Sequence
from pathlib import Path

from drake_wbgrasp.bench.closed_loop import measure_closed_vs_physics
from drake_wbgrasp.bench.profiling import format_profile, profile_trial
from drake_wbgrasp.bench.smoke import format_smoke, time_smoke_run
from drake_wbgrasp.bench.table import FULL_RUN_PROBES, format_table, summarize
from drake_wbgrasp.bench.throughput import measure_throughput
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import Scenario, load_scenario

#: Worker counts whose throughput is measured.
WORKER_COUNTS = (1, 2)


def bench_scenario(scenario: Scenario, *, trials: int, probes: int) -> Scenario:
    """The scenario with `trials` and `probes`; the switch probe kept if it
    fits, else moved to the middle."""
    switch = scenario.experiment.switch_probe
    if switch > probes:
        switch = max(1, probes // 2)
    return dataclasses.replace(scenario, experiment=dataclasses.replace(
        scenario.experiment, trials=trials, probes=probes, switch_probe=switch))


def _machine() -> dict:
    from importlib import metadata

    try:
        drake_version = metadata.version("drake")
    except metadata.PackageNotFoundError:  # a source build of Drake
        drake_version = "?"
    return {"cpus": os.cpu_count(), "python": platform.python_version(),
            "drake": drake_version, "platform": platform.platform(),
            "load_average_before": list(os.getloadavg())}


def run(*, scenario: Scenario, experiments: Sequence[str], trials: int, probes: int,
        repeats: int, worker_counts: Sequence[int] = WORKER_COUNTS,
        throughput_trials: int | None = None, profile_top: int = 0,
        out: str | os.PathLike | None = None) -> dict:
    """Runs the bench.

    Args:
        scenario: the scenario (its trials and probes are replaced).
        experiments: the experiments to run, each of EXPERIMENTS.
        trials: trials per experiment (trial indices 0..trials-1).
        probes: probes per trial.
        repeats: how many times each closed-loop trial and replay is timed.
        worker_counts: the worker counts whose throughput is measured (the
            same jobs each time); empty to skip.
        throughput_trials: trials per experiment of the throughput runs
            (None: at least two per worker of the largest count, so that
            none idles; a test that checks the bench's rows, not its
            numbers, asks for fewer).
        profile_top: if > 0, profile one closed-loop trial and keep this many
            top entries.
        out: if given, bench.json is written in this folder.

    Returns:
        {"machine", "config", "closed_loop", "throughput", "profile",
        "summary": {"values", "notes"}}.
    """
    for experiment in experiments:
        if experiment not in EXPERIMENTS:
            raise ValueError(f"experiment: {experiment!r}: must be one of "
                             f"{', '.join(EXPERIMENTS)}")
    for name, value in (("trials", trials), ("probes", probes), ("repeats", repeats)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name}: {value!r}: must be an integer >= 1")
    machine = _machine()
    scenario = bench_scenario(scenario, trials=trials, probes=probes)
    jobs = [(experiment, trial) for experiment in experiments for trial in range(trials)]
    closed = measure_closed_vs_physics(scenario, jobs, repeats)
    # Every worker count runs the same jobs: at least two per worker of the
    # largest count, so that none idles (more trial indices if needed).
    if throughput_trials is None:
        throughput_trials = max(trials, 2 * max(worker_counts, default=1))
    throughput_jobs = [(experiment, trial) for experiment in experiments
                       for trial in range(throughput_trials)]
    throughput = {workers: measure_throughput(scenario, throughput_jobs, workers)
                  for workers in worker_counts}
    profile = profile_trial(scenario, *jobs[0], top=profile_top) if profile_top > 0 else None
    machine["load_average_after"] = list(os.getloadavg())
    result = {
        "machine": machine,
        "config": {"experiments": list(experiments), "trials": trials, "probes": probes,
                   "repeats": repeats, "time_step": scenario.plant_config.time_step,
                   "worker_counts": list(worker_counts),
                   "throughput_trials": throughput_trials,
                   "full_run_probes": FULL_RUN_PROBES},
        "closed_loop": closed,
        "throughput": {str(k): v for k, v in throughput.items()},
        "profile": profile,
        "summary": summarize(closed, throughput, probes=probes),
    }
    if out is not None:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "bench.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    return result


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m drake_wbgrasp.bench",
        description="Times closed-loop trials against the physics alone, with 1 and 2 "
        "workers, and extrapolates the full run; prints a markdown table.")
    parser.add_argument("--trials", type=int, default=2, metavar="N",
                        help="trials per experiment (default 2)")
    parser.add_argument("--probes", type=int, default=4, metavar="N",
                        help="probes per trial (default 4)")
    parser.add_argument("--repeats", type=int, default=3, metavar="R",
                        help="timed repeats of each closed-loop trial and replay (default 3)")
    parser.add_argument("--experiment", default="proximal-distal", metavar="NAME",
                        help=f"one of {', '.join(EXPERIMENTS)}, or all "
                        "(default proximal-distal)")
    parser.add_argument("--scenario", metavar="FILE", help="scenario YAML file")
    parser.add_argument("--scenario-text", metavar="YAML",
                        help="scenario YAML applied over --scenario")
    parser.add_argument("--no-workers", action="store_true",
                        help="skip the 1- and 2-worker throughput runs")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="also cProfile one closed-loop trial and print N top entries")
    parser.add_argument("--out", metavar="DIR", help="write DIR/bench.json")
    parser.add_argument("--smoke", action="store_true",
                        help="only time the smoke run (--scenario-name smoke, README's "
                        "first run) against its minute, and print one line")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parses the command line and runs the bench; 0 on success, 2 on bad input
    (with --smoke: 0 if the smoke run exits 0, else 1)."""
    args = _parser().parse_args(argv)
    if args.smoke:
        result = time_smoke_run()
        print(format_smoke(result))
        return 0 if result["status"] == 0 else 1
    experiments = list(EXPERIMENTS) if args.experiment == "all" else [args.experiment]
    try:
        scenario = load_scenario(filename=args.scenario, text=args.scenario_text)
        result = run(scenario=scenario, experiments=experiments, trials=args.trials,
                     probes=args.probes, repeats=args.repeats,
                     worker_counts=() if args.no_workers else WORKER_COUNTS,
                     profile_top=args.profile, out=args.out)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(format_table(result))
    if result["profile"] is not None:
        print()
        print(format_profile(result["profile"], top=args.profile))
    return 0
