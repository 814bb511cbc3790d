"""Running a two-armed scenario's experiments and writing what they give.

`run(scenario=..., experiments=..., out_dir=..., workers=...)` runs every
(experiment, trial) of the scenario's schedules (`scenario.schedules`)
with `trial.twoarm_runner.TwoArmTrialRunner`, in this process or in
spawned worker processes (each builds its own runner; a trial's result
depends only on the seed and its index, so the files are the same bytes
however the trials are spread), and writes probes.csv, trials.csv,
scenario.yaml, one figure per experiment, a comparison figure, summary.json
and report.md (`twoarm.report`). With `record_dir` the trials run in this
process, each drawn in Meshcat and written as a self-contained HTML replay,
{record_dir}/{experiment}_trial{trial:03d}.html
(`visualization.VisualizedTwoArmTrialRunner`, as the experiments command's
--record).
"""

from __future__ import annotations

import csv
import io
import json
import multiprocessing
import time
from collections.abc import Sequence
from pathlib import Path

from drake_wbgrasp.experiments.files import atomic_write_text
from drake_wbgrasp.scenario.schema import Scenario, scenario_to_yaml
from drake_wbgrasp.trial.result import PHYSICS_KEYS, PROBE_ROW_KEYS

#: The columns of probes.csv: the trial's keys, then a probe row's.
PROBE_COLUMNS = ("experiment", "trial", *PROBE_ROW_KEYS)
#: The columns of trials.csv (deterministic: the CPU times are in
#: timing.csv).
TRIAL_COLUMNS = ("experiment", "trial", "status", "message", "probes",
                 *PHYSICS_KEYS, "initial_condition")
TIMING_COLUMNS = ("experiment", "trial", "cpu_s")

_RUNNERS: dict = {}  # the worker process's runner of each scenario (its YAML)


def _runner(scenario_yaml: str):
    if scenario_yaml not in _RUNNERS:
        from drake_wbgrasp.scenario.schema import load_scenario
        from drake_wbgrasp.trial.twoarm_runner import TwoArmTrialRunner

        _RUNNERS.clear()
        _RUNNERS[scenario_yaml] = TwoArmTrialRunner(load_scenario(text=scenario_yaml,
                                                                  experiments=()))
    return _RUNNERS[scenario_yaml]


def run_trial(scenario_yaml: str, experiment: str, trial: int, runner=None) -> dict:
    """One trial of the scenario (its resolved YAML) as plain data: its
    trial row, its probe rows and its CPU time; run by `runner` if given
    (else this process's runner of the scenario)."""
    start = time.process_time()
    result = (runner or _runner(scenario_yaml)).run(experiment, trial)
    cpu = time.process_time() - start
    row = {"experiment": experiment, "trial": trial, "status": result.status,
           "message": result.message, "probes": len(result.probes),
           **{key: result.physics.get(key) for key in PHYSICS_KEYS},
           "initial_condition": json.dumps(result.initial_condition, sort_keys=True)}
    probes = [{"experiment": experiment, "trial": trial, **p} for p in result.probes]
    return {"trial": row, "probes": probes,
            "timing": {"experiment": experiment, "trial": trial, "cpu_s": round(cpu, 3)}}


def _job(arguments):
    scenario, experiment, trial = arguments
    return run_trial(scenario, experiment, trial)


def _csv(rows: Sequence[dict], columns: Sequence[str]) -> str:
    stream = io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=list(columns), extrasaction="ignore",
                            lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({key: _cell(row.get(key)) for key in columns})
    return stream.getvalue()


def _cell(value):
    return repr(value) if isinstance(value, float) else value


def run(*, scenario: Scenario, experiments: Sequence[str], out_dir: str | Path,
        workers: int = 1, record_dir: str | Path | None = None) -> dict:
    """Runs the experiments' trials and writes the run's files into out_dir.

    With record_dir, every trial runs in this process (workers unused) and
    is also written there as an HTML replay (see the module).

    Returns:
        The summary (`report.summarise`), also written as summary.json.
    """
    from drake_wbgrasp.twoarm.report import write_report

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    text = scenario_to_yaml(scenario)
    jobs = [(text, name, trial) for name in experiments
            for trial in range(scenario.experiment.trials)]
    wall = time.perf_counter()
    if record_dir is not None:
        from drake_wbgrasp.scenario.schema import load_scenario
        from drake_wbgrasp.visualization.twoarm_replay import VisualizedTwoArmTrialRunner

        workers = 1
        runner = VisualizedTwoArmTrialRunner(load_scenario(text=text, experiments=()),
                                             record_dir=Path(record_dir))
        results = [run_trial(*job, runner=runner) for job in jobs]
    elif workers <= 1:
        results = [_job(job) for job in jobs]
    else:
        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            results = pool.map(_job, jobs, chunksize=1)
    wall = time.perf_counter() - wall
    trials = [r["trial"] for r in results]
    probes = [p for r in results for p in r["probes"]]
    atomic_write_text(out / "probes.csv", _csv(probes, PROBE_COLUMNS))
    atomic_write_text(out / "trials.csv", _csv(trials, TRIAL_COLUMNS))
    timing = [r["timing"] for r in results]
    atomic_write_text(out / "timing.csv", _csv(timing, TIMING_COLUMNS))
    atomic_write_text(out / "scenario.yaml", text)
    return write_report(out, scenario=scenario, experiments=experiments, trials=trials,
                        probes=probes, timing=timing, wall_s=wall, workers=workers)
