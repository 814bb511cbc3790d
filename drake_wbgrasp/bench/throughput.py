"""Throughput with worker processes, on the experiments' own local pool
(`experiments.executors.LocalPool`): each worker one long-lived trial runner,
as `python -m drake_wbgrasp.experiments` runs them."""

from __future__ import annotations

import multiprocessing
import os
import queue
import resource
import time
from collections.abc import Sequence

from drake_wbgrasp.experiments import executors
from drake_wbgrasp.experiments.simulation import TrialRunners
from drake_wbgrasp.scenario.schema import Scenario, scenario_to_yaml


def _peak_memory_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _worker_ready(scenario_yaml: str, experiments: Sequence[str], ready) -> None:
    """A worker's start: builds its runner and diagrams (kept for its trials),
    then puts (pid, peak memory MB, error or None) on `ready`."""
    runner, error = executors.worker_runner(TrialRunners(), scenario_yaml)
    if runner is not None:
        for experiment in experiments:
            runner.diagram(experiment)
    ready.put((os.getpid(), _peak_memory_mb(), error))


class ThroughputTask:
    """One trial on a worker: its status, wall time and probes, with the
    worker's pid and peak memory so far."""

    def __init__(self, scenario_yaml: str):
        self.scenario_yaml = scenario_yaml

    def __call__(self, experiment: str, trial: int) -> dict:
        runner, error = executors.worker_runner(TrialRunners(), self.scenario_yaml)
        if runner is None:
            return self.lost(experiment, trial, error)
        result = runner.run(experiment, trial)
        return {"experiment": result.experiment, "trial": result.trial,
                "status": result.status, "wall_s": result.wall_s,
                "probes": len(result.probes), "pid": os.getpid(),
                "peak_memory_mb": _peak_memory_mb()}

    @staticmethod
    def lost(experiment: str, trial: int, message: str) -> dict:
        """A trial that did not run."""
        return {"experiment": experiment, "trial": trial, "status": "failed",
                "message": message, "wall_s": 0.0, "probes": 0, "pid": None,
                "peak_memory_mb": None}


def measure_throughput(scenario: Scenario, jobs: Sequence[tuple[str, int]],
                       workers: int, *, timeout_s: float = 1800.0) -> dict:
    """Runs `jobs` on `workers` spawned processes, each a long-lived runner.

    Timing starts once every worker has imported Drake and built its
    diagrams (that start-up is reported apart) and ends at the last result.

    Returns:
        trials_per_s, probes_per_s, elapsed_s, startup_s (slowest worker),
        peak_memory_mb (each worker's RUSAGE_SELF maxrss), children_maxrss_mb
        (RUSAGE_CHILDREN after they are joined), trials (each result).
    """
    experiments = sorted({experiment for experiment, _ in jobs})
    scenario_yaml = scenario_to_yaml(scenario)
    ready = multiprocessing.get_context("spawn").Queue()
    spawned = time.perf_counter()
    peaks: dict[int, float] = {}
    with executors.LocalPool(ThroughputTask(scenario_yaml), workers,
                             initializer=_worker_ready,
                             initargs=(scenario_yaml, experiments, ready)) as pool:
        for _ in range(workers):
            try:
                pid, peak, error = ready.get(timeout=timeout_s)
            except queue.Empty:
                raise RuntimeError(f"bench workers: not ready in {timeout_s:g} s") from None
            if error is not None:
                raise RuntimeError(f"bench worker: {error}")
            peaks[pid] = peak
        startup = time.perf_counter() - spawned
        start = time.perf_counter()
        trials = list(pool.results(jobs))
        elapsed = time.perf_counter() - start
    for trial in trials:
        if trial["pid"] is not None:
            peaks[trial["pid"]] = max(peaks.get(trial["pid"], 0.0), trial["peak_memory_mb"])
    probes = sum(t["probes"] for t in trials)
    return {"workers": workers, "elapsed_s": elapsed, "startup_s": startup,
            "trials_per_s": len(jobs) / elapsed, "probes_per_s": probes / elapsed,
            "peak_memory_mb": [peaks[pid] for pid in sorted(peaks)],
            "children_maxrss_mb":
                resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0,
            "trials": trials}
