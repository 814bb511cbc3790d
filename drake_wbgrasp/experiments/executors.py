"""Where trials run: in this process, on local worker processes, or on a Dask
cluster, behind one interface.

An executor runs *jobs* (experiment, trial index) with a picklable *task*: a
callable `task(experiment, trial) -> dict`, with `task.lost(experiment,
trial, message) -> dict` for a job whose worker died. `executor.results(jobs)`
yields each job's result as it finishes; closing that iterator stops the work
not yet done. `TrialTask` is the experiments' task (one trial, its result as
the record holds it); the bench passes its own.

    InProcess      the jobs one after another in this process.
    LocalPool      on W spawned worker processes (pebble's ProcessPool); a
                   worker that dies (killed, out of memory, crashed) is
                   replaced and its job run again, up to MAX_WORKER_ATTEMPTS
                   in all; then it is `lost`.
    DaskCluster    one Dask task per job on a dask.distributed cluster (see
                   docs/scaling.md); a task the cluster gives up on is `lost`.

A worker builds its trial runner the first time it gets a job of a scenario
and reuses it, diagrams and all, for the others (`worker_runner`). Drake
diagrams are not shared between threads; Dask workers should run one thread
each (the Python controller holds the GIL anyway).
"""

from __future__ import annotations

import collections
import multiprocessing
import signal
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent import futures

import pebble

from drake_wbgrasp.experiments.records import (
    Job,
    failed_result,
    lost_result,
    plain_result,
    result_to_dict,
)
from drake_wbgrasp.scenario.errors import one_line

# [ours] A job whose worker process dies is run again on a fresh worker, up to
# this many attempts in all; then it is lost (for trials: recorded as failed,
# and --resume runs it again).
MAX_WORKER_ATTEMPTS = 2
# [ours] How many scenarios' runners a worker thread keeps (each holds one
# diagram per experiment); a sweep over scenarios rebuilds the others.
RUNNERS_PER_THREAD = 2

# [ours] How often the pool's result loop looks for a held SIGINT/SIGTERM, s.
SIGNAL_POLL_S = 0.1

_worker = threading.local()


def _warn(message: str) -> None:
    print(message, file=sys.stderr)


def build_runner(runner_factory: Callable[[str], object], scenario_yaml: str):
    """(runner, None), or (None, why) if building the runner failed."""
    try:
        return runner_factory(scenario_yaml), None
    except Exception as error:  # Reported as every trial's failure.
        return None, f"building the trial runner failed: {type(error).__name__}: {error}"


def worker_runner(runner_factory: Callable[[str], object], scenario_yaml: str):
    """(runner, None) or (None, why): this thread's runner of a scenario, built
    by `runner_factory` (hashable) on first use and kept for the next jobs."""
    cache = getattr(_worker, "runners", None)
    if cache is None:
        cache = _worker.runners = collections.OrderedDict()
    key = (runner_factory, scenario_yaml)
    if key in cache:
        cache.move_to_end(key)
    else:
        cache[key] = build_runner(runner_factory, scenario_yaml)
        while len(cache) > RUNNERS_PER_THREAD:
            cache.popitem(last=False)
    return cache[key]


def run_one(runner, runner_error: str | None, experiment: str, trial: int) -> dict:
    """Runs one trial; a trial never raises out of here (failures are results)."""
    start = time.monotonic()
    if runner is None:
        return failed_result(experiment, trial, runner_error or "no runner", 0.0)
    try:
        result = result_to_dict(runner.run(experiment, trial))
    except Exception as error:  # The runner promises not to raise; if it does,
        # the trial fails and the others still run.
        return failed_result(experiment, trial,
                             f"runner raised {type(error).__name__}: {error}",
                             time.monotonic() - start)
    if (result.get("experiment"), result.get("trial")) != (experiment, trial):
        return failed_result(
            experiment, trial,
            f"runner returned {result.get('experiment')}/{result.get('trial')} "
            f"for {experiment}/{trial}", time.monotonic() - start)
    return result


class TrialTask:
    """One trial of a scenario, its result as the record holds it.

    Picklable without its runner: a worker builds its own (`worker_runner`).

    Args:
        runner_factory: scenario YAML -> a trial runner (`run(experiment,
            trial)`); picklable and hashable to run on workers.
        scenario_yaml: the scenario, as every worker receives it.
        runner: a runner already built in this process, used instead.
    """

    def __init__(self, runner_factory, scenario_yaml: str, *, runner=None):
        self.runner_factory = runner_factory
        self.scenario_yaml = scenario_yaml
        self.runner = runner
        self.runner_error = None

    def __getstate__(self) -> dict:
        return {"runner_factory": self.runner_factory, "scenario_yaml": self.scenario_yaml}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["runner_factory"], state["scenario_yaml"])

    def build_here(self) -> TrialTask:
        """Builds the runner in this process now, unless it has one."""
        if self.runner is None and self.runner_error is None:
            self.runner, self.runner_error = build_runner(self.runner_factory,
                                                          self.scenario_yaml)
        return self

    def __call__(self, experiment: str, trial: int) -> dict:
        if self.runner is None and self.runner_error is None:
            runner, error = worker_runner(self.runner_factory, self.scenario_yaml)
        else:
            runner, error = self.runner, self.runner_error
        return plain_result(run_one(runner, error, experiment, trial))

    @staticmethod
    def lost(experiment: str, trial: int, message: str) -> dict:
        """The result of a trial lost with its worker."""
        return lost_result(experiment, trial, message)


class InProcess:
    """Runs the jobs one after another in this process."""

    def __init__(self, task):
        self._task = task

    def results(self, jobs: Iterable[Job]) -> Iterator[dict]:
        """Yields each job's result in turn."""
        for experiment, trial in jobs:
            yield self._task(experiment, trial)


class _HeldSignals:
    """SIGINT and SIGTERM, held while a pool's results are awaited and acted
    on where the loop holds no lock.

    Python runs a signal's handler in the main thread between two bytecodes.
    An exception raised there inside `concurrent.futures.wait` can leave a
    future's lock taken (between the locks `wait` takes one by one); the
    pool's result thread then blocks on that future for ever and the
    interrupted run never exits. Here the handlers only note the signal;
    `check()` then calls the handler that was in place before, which raises
    (Interrupted, KeyboardInterrupt) or ends the process as it would have.
    Outside the main thread (signals cannot be handled there) it holds nothing.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self._held: list[int] = []
        self._previous: dict = {}

    def __enter__(self) -> _HeldSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in self.SIGNALS:
                self._previous[signum] = signal.signal(signum, self._hold)
        return self

    def __exit__(self, *exc_info) -> None:
        self._restore()

    def _hold(self, signum, frame) -> None:
        self._held.append(signum)

    def _restore(self) -> None:
        while self._previous:
            signum, handler = self._previous.popitem()
            signal.signal(signum, handler)

    def check(self) -> None:
        """Acts on the first signal held, as its earlier handler would."""
        if not self._held:
            return
        signum = self._held[0]
        handler = self._previous.get(signum, signal.SIG_DFL)
        self._restore()
        if callable(handler):
            handler(signum, None)
        elif handler == signal.SIG_DFL:
            signal.raise_signal(signum)  # The default action: end the process.


class LocalPool:
    """Runs the jobs on `workers` spawned worker processes (pebble.ProcessPool).

    "spawn": each worker starts clean (Drake objects can neither be forked
    safely nor pickled) and gets the task, scenario YAML and all, pickled.
    A worker that dies is replaced by the pool; its job is scheduled again,
    up to `attempts` in all, with a warning each time.

    Args:
        task: the picklable task.
        workers: worker processes.
        initializer: run in each worker as it starts, with `initargs`.
        attempts: runs of a job whose worker dies before it is lost.
        warn: where warnings go (a line each).
    """

    def __init__(self, task, workers: int, *, initializer=None, initargs=(),
                 attempts: int = MAX_WORKER_ATTEMPTS, warn: Callable[[str], None] = _warn):
        self._task, self._workers = task, workers
        self._initializer, self._initargs = initializer, tuple(initargs)
        self._attempts, self._warn = attempts, warn
        self._pool = None

    def __enter__(self) -> LocalPool:
        self.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def start(self) -> None:
        """Starts the worker processes (once)."""
        if self._pool is None:
            self._pool = pebble.ProcessPool(
                max_workers=self._workers, initializer=self._initializer,
                initargs=self._initargs, context=multiprocessing.get_context("spawn"))
            _ = self._pool.active  # The pool starts its workers on this first look.

    def close(self) -> None:
        """Stops the workers, whatever they are doing, and waits for them."""
        if self._pool is not None:
            self._pool.stop()
            self._pool.join()
            self._pool = None

    def _schedule(self, job: Job):
        return self._pool.schedule(self._task, args=job)

    def _expired(self, job: Job, error: pebble.ProcessExpired, tries: collections.Counter,
                 running: dict) -> dict | None:
        """A job whose worker died: scheduled again, or its lost result."""
        tries[job] += 1
        again = tries[job] < self._attempts
        self._warn(f"warning: a worker process died (exit code {error.exitcode}) running "
                   f"{job[0]} trial {job[1]}; "
                   + ("running it again" if again else "recording it as lost"))
        if again:
            running[self._schedule(job)] = job
            return None
        return self._task.lost(*job, f"its worker process died (exit code "
                                     f"{error.exitcode}) on each of {tries[job]} attempts")

    def results(self, jobs: Iterable[Job]) -> Iterator[dict]:
        """Yields each job's result as it finishes (in any order)."""
        owned = self._pool is None
        running: dict = {}
        tries: collections.Counter = collections.Counter()
        try:
            with _HeldSignals() as signals:
                self.start()
                running.update((self._schedule(tuple(job)), tuple(job)) for job in jobs)
                while running:
                    done, _ = futures.wait(running, timeout=SIGNAL_POLL_S,
                                           return_when=futures.FIRST_COMPLETED)
                    signals.check()
                    for future in done:
                        job = running.pop(future)
                        try:
                            result = future.result()
                        except pebble.ProcessExpired as error:
                            result = self._expired(job, error, tries, running)
                        except Exception as error:  # The task could not be sent or run.
                            result = self._task.lost(
                                *job, f"its worker failed: {type(error).__name__}: "
                                      f"{one_line(error)}")
                        if result is not None:
                            yield result
                signals.check()  # One that came while the last result was taken.
        finally:
            for future in running:
                future.cancel()
            if owned:
                self.close()


class DaskCluster:
    """Runs one Dask task per job on a dask.distributed Client.

    Tasks are submitted at once, in job order (priority), and yielded as
    they finish (`as_completed`). A task that fails on the cluster (its
    worker died more often than the scheduler allows, the package is missing
    on a worker, ...) yields the task's lost result. Closing the iterator
    cancels the tasks not yet done.
    """

    def __init__(self, task, client):
        self._task, self._client = task, client

    def results(self, jobs: Sequence[Job]) -> Iterator[dict]:
        """Yields each job's result as it finishes."""
        from dask.distributed import as_completed

        token = uuid.uuid4().hex[:16]
        jobs_of = {}
        for index, (experiment, trial) in enumerate(jobs):
            future = self._client.submit(self._task, experiment, trial,
                                         key=f"wbgrasp-{experiment}-{trial}-{token}",
                                         pure=False, priority=-index)
            jobs_of[future] = (experiment, trial)
        pending = set(jobs_of)
        try:
            for future in as_completed(list(jobs_of), loop=self._client.loop):
                pending.discard(future)
                experiment, trial = jobs_of[future]
                try:
                    result = future.result()
                except Exception as error:  # KilledWorker, a worker's ImportError, ...
                    result = self._task.lost(
                        experiment, trial,
                        f"the Dask task failed: {type(error).__name__}: {one_line(error)}")
                finally:
                    future.release()
                yield result
        finally:
            if pending:
                self._client.cancel(list(pending))


def connect_dask(address: str, *, timeout: float, warn: Callable[[str], None] = _warn):
    """A Client of the Dask scheduler at `address`.

    Raises:
        ImportError: dask.distributed is not installed.
        OSError, TimeoutError: the scheduler cannot be reached in time.
    """
    from dask.distributed import Client

    client = Client(address, timeout=timeout, set_as_default=False)
    try:
        n_workers = len(client.scheduler_info().get("workers", {}))
    except Exception:  # Only for the warning below.
        n_workers = -1
    if n_workers == 0:
        warn(f"warning: the Dask scheduler at {address} has no workers yet; the trials "
             "wait until workers connect (see docs/scaling.md)")
    return client
