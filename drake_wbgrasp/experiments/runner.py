"""A run of the experiments: plan it (every check, nothing written), execute
it (trials, record, CSV files), then analyse what the files hold.

`run` is `python -m drake_wbgrasp.experiments` from Python: on local worker
processes, or on a Dask cluster with ``dask=`` (docs/scaling.md). What it
writes, and when, is in `records`; where trials run, in `executors`.

A trial's result depends only on the scenario, the experiment and the trial
index, so every way of running writes the same probes.csv and trials.csv; the
only timing column is trials.csv's wall_s. A trial that raises, returns NaN,
or breaks a physics invariant is recorded as failed with the reason and left
out of the claims and figures (their titles count it); the others run on.

Interruptions: Ctrl-C or SIGTERM stops the workers and keeps every finished
trial (so does SIGKILL: the record is on disk); `resume=True` finishes the
run without redoing finished trials, and its files are the same as an
uninterrupted run's. A folder that holds another run, or this run without
resume, is refused, saying how to resume it, discard it (overwrite) or choose
another folder; so is a folder that is not empty and holds no run.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from drake_wbgrasp.experiments import analysis, executors, records
from drake_wbgrasp.experiments.claims import compute_claims, verdict_word
from drake_wbgrasp.experiments.figures import write_figures
from drake_wbgrasp.experiments.files import atomic_write_text, remove_temporaries
from drake_wbgrasp.experiments.outcomes import write_outcome_figure
from drake_wbgrasp.experiments.report import build_summary, write_report, write_summary
from drake_wbgrasp.experiments.simulation import TrialRunners, physics_limits
from drake_wbgrasp.scenario.errors import InputError, one_line, short
from drake_wbgrasp.scenario.names import ALL, EXPERIMENTS

#: How long `dask=ADDRESS` waits for the scheduler by default, s.
DASK_CONNECT_TIMEOUT_S = 10.0

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class Interrupted(KeyboardInterrupt):
    """SIGTERM, raised in the main thread while trials run (SIGINT raises a
    plain KeyboardInterrupt). A KeyboardInterrupt, so that no `except
    Exception` in a trial records it as the trial's failure."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def select_experiments(names: Sequence[str]) -> list[str]:
    """Expands "all", checks names, and orders them as the paper does.

    Args:
        names: experiment names or "all"; empty means all.

    Returns:
        The selected experiments in EXPERIMENTS order, each once.

    Raises:
        InputError: on an unknown name.
    """
    selected = set()
    for name in list(names) or [ALL]:
        if name == ALL:
            selected.update(EXPERIMENTS)
        elif name in EXPERIMENTS:
            selected.add(name)
        else:
            raise InputError("EXPERIMENT", name, f"one of {', '.join(EXPERIMENTS)}, {ALL}")
    return [name for name in EXPERIMENTS if name in selected]


def check_out_dir(out_dir: str | os.PathLike) -> Path:
    """Checks that the output folder exists as a folder or can be created.

    Raises:
        InputError: the path is empty, an existing file, under a file, or not
            writable.
    """
    if str(out_dir) == "":
        raise InputError("--out", "", "a folder path")
    path = Path(out_dir)
    if path.exists() and not path.is_dir():
        raise InputError("--out", str(out_dir), "a folder (this is an existing file)")
    ancestor = path.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError("--out", str(out_dir), f"a folder path ({ancestor} is a file)")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError("--out", str(out_dir), f"a writable folder ({ancestor} is not)")
    return path


def run(*, scenario, experiments: Sequence[str], out_dir: str | os.PathLike,
        workers: int = 1, progress: bool = False, resume: bool = False,
        overwrite: bool = False, dask=None, resume_command: str | None = None,
        runner_factory=None, dask_timeout_s: float = DASK_CONNECT_TIMEOUT_S) -> int:
    """Runs the experiments' trials and writes every output (see the module).

    Args:
        scenario: a drake_wbgrasp.scenario.schema.Scenario (trials, probes and the
            switch probe from scenario.experiment), checked here once
            (scenario.validate_scenario) for the experiments selected.
        experiments: experiment names, or "all".
        out_dir: the output folder, created if needed.
        workers: worker processes; 1 runs the trials in this process.
        progress: show a progress bar on stderr.
        resume: keep the finished trials of the run in out_dir and run the
            others.
        overwrite: discard the run in out_dir first.
        dask: a Dask scheduler address, or a dask.distributed.Client, to run
            the trials on instead of local workers (a Client is not closed).
        resume_command: the command to show, if interrupted, for finishing the
            run.
        runner_factory: builds the trial runners and checks the scenario
            against the simulation (default `simulation.TrialRunners()`).
        dask_timeout_s: how long to wait for the scheduler at a `dask`
            address, s.

    Returns:
        0 if every trial succeeded, 1 if any failed, 128 + the signal number if
        interrupted.

    Raises:
        InputError: on a bad scenario, experiment name or output folder,
            before anything is written.
    """
    plan = prepare(scenario=scenario, experiments=experiments, out_dir=out_dir,
                   workers=workers, resume=resume, overwrite=overwrite, dask=dask,
                   runner_factory=runner_factory or TrialRunners(),
                   dask_timeout_s=dask_timeout_s)
    return execute(plan, progress=progress, resume_hint=resume_command)


@dataclasses.dataclass
class Plan:
    """A checked run, ready to execute."""

    scenario: object
    scenario_yaml: str
    experiments: list[str]
    jobs: list[tuple[str, int]]
    out_dir: Path
    workers: int
    overwrite: bool
    finished: dict  # (experiment, trial) -> result, from the record (resume)
    runner_factory: object
    runner: object  # the checked runner when trials run in this process
    client: object  # a dask.distributed.Client, or None
    close_client: bool
    lock: object  # the record's lock if it was taken while checking


def prepare(*, scenario, experiments, out_dir, workers, resume, overwrite, dask,
            runner_factory, dask_timeout_s: float = DASK_CONNECT_TIMEOUT_S) -> Plan:
    """Every check, in order; nothing is written. Raises InputError."""
    # Imported here, as in cli.main: importing the package needs no drake.
    from drake_wbgrasp.scenario.schema import scenario_to_yaml, validate_scenario

    selected = select_experiments(experiments)
    validate_scenario(scenario, experiments=selected)
    out_dir = check_out_dir(out_dir)
    if dask is None and (isinstance(workers, bool) or not isinstance(workers, int)
                         or workers < 1):
        raise InputError("workers", workers, "a whole number >= 1")
    if resume and overwrite:
        raise InputError("overwrite", "given with resume", "one or the other")
    scenario_yaml = scenario_to_yaml(scenario)
    runner = runner_factory.check(scenario, selected)
    if dask is not None or min(workers, len(selected) * scenario.experiment.trials) > 1:
        runner = None  # Each worker builds its own; do not keep this one alive.
    # Trial indices count from 0; a trial's randomness depends on (seed, trial)
    # alone, so trial t of every experiment starts from the same condition.
    jobs = [(experiment, trial) for experiment in selected
            for trial in range(scenario.experiment.trials)]
    finished, lock = records.check_previous_run(out_dir, scenario_yaml, selected, jobs,
                                                resume=resume, overwrite=overwrite)
    try:
        client, close_client = dask_client(dask, dask_timeout_s)
    except BaseException:
        records.release(lock)
        raise
    return Plan(scenario=scenario, scenario_yaml=scenario_yaml, experiments=selected,
                jobs=jobs, out_dir=out_dir, workers=workers, overwrite=overwrite,
                finished=finished, runner_factory=runner_factory, runner=runner,
                client=client, close_client=close_client, lock=lock)


def dask_client(dask, timeout_s: float):
    """(client, whether the caller closes it) for `dask`: None, an address or a
    Client (a sweep connects once and passes the Client to each run).

    Raises:
        InputError: a bad address, no scheduler there, or no dask.distributed.
    """
    if not isinstance(dask, str):
        return dask, False
    if not dask.strip():
        raise InputError("--dask", "", "a scheduler address such as tcp://host:8786")
    try:
        return executors.connect_dask(dask, timeout=timeout_s), True
    except ImportError as error:
        raise InputError("--dask", dask,
                         "needs dask.distributed: pip install 'drake_wbgrasp[dask]' "
                         f"({one_line(error)})") from None
    except Exception as error:  # Refused, timed out, bad address: all bad input.
        raise InputError("--dask", dask,
                         f"the address of a running Dask scheduler, e.g. "
                         f"tcp://host:8786 ({type(error).__name__}: "
                         f"{short(one_line(error), 120)})") from None


# --- Executing. -------------------------------------------------------------------


def _executor(plan: Plan, jobs: Sequence[tuple[str, int]], warn):
    """Where the plan says the jobs run."""
    task = executors.TrialTask(plan.runner_factory, plan.scenario_yaml, runner=plan.runner)
    if plan.client is not None:
        return executors.DaskCluster(task, plan.client)
    workers = min(plan.workers, len(jobs))
    if workers <= 1:
        return executors.InProcess(task.build_here())
    return executors.LocalPool(task, workers, warn=warn)


def _warn(message: str) -> None:
    """A warning line on stderr, above the progress bar if one is shown."""
    tqdm.write(message, file=sys.stderr)


def is_terminal(stream) -> bool:
    """Whether `stream` is a terminal (False for a closed or odd stream)."""
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def progress_bar(total: int, done: int, enabled: bool, unit: str = "trial") -> tqdm:
    """`unit`s done of the total, starting at those already done. On a
    terminal it redraws in place; elsewhere (a log) at most every 30 s."""
    stream = sys.stderr
    tty = is_terminal(stream)
    return tqdm(total=total, initial=done, unit=unit, desc=f"{unit}s", file=stream,
                disable=not enabled, dynamic_ncols=tty, ascii=not tty,
                mininterval=0.1 if tty else 30.0, smoothing=0.1)


@contextlib.contextmanager
def sigterm_interrupts():
    """While trials (or a sweep's points) run, SIGTERM raises Interrupted in
    the main thread (a sweep's point installs its own while its trials run)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Interrupted(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _start_writing(plan: Plan) -> records.ResultWriter:
    """Makes the folder this run's: lock, manifest, scenario.yaml, the
    finished trials' CSV rows."""
    out_dir, record = plan.out_dir, plan.out_dir / records.RECORD_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    record.mkdir(exist_ok=True)
    if plan.lock is None:
        plan.lock = records.take_lock(out_dir)
    if plan.overwrite:
        records.remove_outputs(out_dir)
    remove_temporaries(out_dir, record)
    # The manifest first: from then on the folder is this run's.
    records.write_manifest(record, experiments=plan.experiments,
                           scenario_yaml=plan.scenario_yaml)
    atomic_write_text(out_dir / "scenario.yaml", plan.scenario_yaml)
    return records.ResultWriter(out_dir, plan.finished,
                                probes=plan.scenario.experiment.probes)


def _run_trials(plan: Plan, writer: records.ResultWriter, progress: bool) -> None:
    todo = [job for job in plan.jobs if job not in plan.finished]
    if plan.finished:
        print(f"resuming: {len(plan.finished)} of {len(plan.jobs)} trials already "
              f"done, {len(todo)} to run", file=sys.stderr)
    bar = progress_bar(len(plan.jobs), len(plan.finished), progress)
    failed = 0
    try:
        if not todo:
            return
        executor = _executor(plan, todo, warn=_warn)
        with contextlib.closing(executor.results(todo)) as results:
            for result in results:
                failed += writer.add(result)["status"] != "ok"
                if failed:
                    bar.set_postfix_str(f"{failed} failed", refresh=False)
                bar.update()
    finally:
        bar.close()
        writer.flush()


def execute(plan: Plan, *, progress: bool, resume_hint: str | None) -> int:
    """Runs the plan's trials, then the analysis; the exit status."""
    start = time.monotonic()
    writer = None
    try:
        with sigterm_interrupts():
            writer = _start_writing(plan)
            _run_trials(plan, writer, progress)
        return _analyse(plan, writer, start)
    except KeyboardInterrupt as interrupt:
        signum = getattr(interrupt, "signum", signal.SIGINT)
        done = writer.count if writer is not None else len(plan.finished)
        print(f"interrupted by {signal.Signals(signum).name}: {done} of {len(plan.jobs)} "
              f"trials finished, kept in {plan.out_dir}; finish the run with: "
              f"{resume_hint or 'the same arguments and --resume'}", file=sys.stderr)
        return 128 + int(signum)
    finally:
        records.release(plan.lock)
        if plan.close_client:
            plan.client.close()


def _analyse(plan: Plan, writer: records.ResultWriter, start: float) -> int:
    """Claims, figures, summary and report from the finished files; the exit
    status."""
    from drake_wbgrasp.scenario.objects import describe
    from drake_wbgrasp.scenario.world import Hydroelastic, world_name
    from drake_wbgrasp.station.object_files import is_convex

    world = world_name(plan.scenario.world)
    headline = describe(plan.scenario.object)
    if not is_convex(plan.scenario.object):
        headline += " (non-convex: run with controller.assume_convex off)"

    out_dir = plan.out_dir
    probes = plan.scenario.experiment.probes
    switch_probe = plan.scenario.experiment.switch_probe
    # The analysis reads the files back, so it is exactly what they hold.
    trial_rows = analysis.read_csv(out_dir / "trials.csv")
    rows = analysis.select_ok(analysis.read_csv(out_dir / "probes.csv"), trial_rows)
    failed = analysis.failed_counts(trial_rows)
    # A run without proximal-distal may have any switch probe (it is checked
    # only where proximal-distal runs): the claims read the paper's probe 20
    # as the nearest probe the run has.
    claims = compute_claims(rows, probes=probes,
                            switch_probe=max(1, min(switch_probe, probes)))
    # The figures name a world other than the default one.
    in_world = "" if isinstance(plan.scenario.world, Hydroelastic) else f"; {world} world"
    figures = write_figures(rows, out_dir=out_dir, experiments=plan.experiments,
                            probes=probes, switch_probe=switch_probe, failed=failed,
                            object_description=describe(plan.scenario.object) + in_world)
    grasps = write_outcome_figure(trial_rows, out_dir=out_dir, experiments=plan.experiments)
    figures += [grasps] if grasps else []
    summary = build_summary(
        claims=claims, rows=rows, trial_rows=trial_rows,
        physics_keys=writer.physics_keys, experiments=plan.experiments,
        scenario={"seed": plan.scenario.seed, "trials": plan.scenario.experiment.trials,
                  "probes": probes, "switch_probe": switch_probe,
                  "object": headline,
                  "metric_regions": list(plan.scenario.metric_regions)},
        figures=figures, wall_s=time.monotonic() - start,
        resumed_trials=len(plan.finished), physics_limits=physics_limits(plan.scenario),
        world=world)
    write_summary(out_dir / "summary.json", summary)
    write_report(out_dir / "report.md", summary=summary, scenario_yaml=plan.scenario_yaml)
    holds = " ".join(f"{claim['id']}={verdict_word(claim['holds'])}" for claim in claims)
    print(f"{len(plan.jobs)} trials in {time.monotonic() - start:.1f} s; claims: {holds}; "
          f"see {out_dir / 'report.md'}", file=sys.stderr)
    return _report_failures(plan, writer)


def _report_failures(plan: Plan, writer: records.ResultWriter) -> int:
    """The exit status; a line on the first failed trial if any failed."""
    failed = [result for result in writer.results if result["status"] != "ok"]
    if not failed:
        return EXIT_OK
    first = failed[0]
    reason = " ".join(str(first.get("message", "")).split())
    n_lost = sum(bool(result.get("lost")) for result in failed)
    lost = f"; {n_lost} lost with their worker, run again by --resume" if n_lost else ""
    print(f"error: {len(failed)} of {len(plan.jobs)} trials failed (see "
          f"{plan.out_dir / 'trials.csv'}){lost}; first: {first['experiment']} trial "
          f"{first['trial']}: {reason}", file=sys.stderr)
    return EXIT_FAILED


