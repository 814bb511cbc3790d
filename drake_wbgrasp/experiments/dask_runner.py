"""Trials as tasks on a Dask distributed cluster: `--dask ADDRESS`.

The command submits one task per trial, `run_trial(scenario_yaml, experiment,
trial)`, and writes each result as it comes back (`as_completed`) through the
same path as local workers, so the files are the same as a local run's.

On a worker, each thread keeps the TrialRunner of the last few scenarios it
ran (keyed by the scenario's YAML) and reuses it, diagrams and all: the first
task of a scenario pays for building it, the others do not. Drake diagrams are
not shared between threads; start workers with one thread each (`dask worker
ADDRESS --nworkers N --nthreads 1`), since the Python controller holds the GIL
anyway. Every worker needs this package (and drake) installed; see
docs/scaling.md. Needs the optional `dask` extra.
"""

from __future__ import annotations

import collections
import hashlib
import threading
import uuid
from collections.abc import Iterator, Sequence

# [ours] How many scenarios' runners a worker thread keeps (each holds one
# diagram per experiment); a sweep over scenarios rebuilds the others.
RUNNERS_PER_THREAD = 2

_local = threading.local()


def _runner_for(scenario_yaml: str):
    """(runner, None) or (None, why), built once per thread and scenario."""
    from drake_wbgrasp.experiments import cli

    cache = getattr(_local, "runners", None)
    if cache is None:
        cache = _local.runners = collections.OrderedDict()
    if scenario_yaml in cache:
        cache.move_to_end(scenario_yaml)
    else:
        cache[scenario_yaml] = cli._build_runner(scenario_yaml)
        while len(cache) > RUNNERS_PER_THREAD:
            cache.popitem(last=False)
    return cache[scenario_yaml]


def run_trial(scenario_yaml: str, experiment: str, trial: int) -> dict:
    """One trial on a Dask worker; returns its result as a plain dict (never
    raises for a failed trial: that is a result)."""
    from drake_wbgrasp.experiments import cli

    runner, error = _runner_for(scenario_yaml)
    return cli._plain_result(cli._run_one(runner, error, experiment, trial))


def connect(address: str, *, timeout: float):
    """A Client of the scheduler at `address`.

    Raises:
        ImportError: dask.distributed is not installed.
        OSError, TimeoutError: the scheduler cannot be reached in time.
    """
    import sys

    from dask.distributed import Client

    client = Client(address, timeout=timeout, set_as_default=False)
    try:
        n_workers = len(client.scheduler_info().get("workers", {}))
    except Exception:  # Only for the warning below.
        n_workers = -1
    if n_workers == 0:
        print(f"warning: the Dask scheduler at {address} has no workers yet; the trials "
              "wait until workers connect (see docs/scaling.md)", file=sys.stderr)
    return client


def iter_results(client, jobs: Sequence[tuple[str, int]], scenario_yaml: str
                 ) -> Iterator[dict]:
    """Submits one task per job and yields each result as it finishes.

    A task that fails on the cluster (its worker died more often than the
    scheduler allows, the package is missing on a worker, ...) yields a
    failed result marked lost, which --resume runs again. Closing the
    generator cancels the tasks not yet done.
    """
    from dask.distributed import as_completed

    from drake_wbgrasp.experiments import cli

    token = (hashlib.sha256(scenario_yaml.encode()).hexdigest()[:8] + "-"
             + uuid.uuid4().hex[:8])
    jobs_of = {}
    for index, (experiment, trial) in enumerate(jobs):
        future = client.submit(run_trial, scenario_yaml, experiment, trial,
                               key=f"wbgrasp-{experiment}-{trial}-{token}",
                               pure=False, priority=-index)
        jobs_of[future] = (experiment, trial)
    pending = set(jobs_of)
    try:
        for future in as_completed(list(jobs_of), loop=client.loop):
            pending.discard(future)
            experiment, trial = jobs_of[future]
            try:
                result = future.result()
            except Exception as error:  # KilledWorker, a worker's ImportError, ...
                result = cli._lost_result(
                    experiment, trial,
                    f"the Dask task failed: {type(error).__name__}: {cli._one_line(error)}")
            finally:
                future.release()
            yield result
    finally:
        if pending:
            client.cancel(list(pending))
