"""A run's record in its output folder: the manifest, one file per finished
trial, the lock, what --resume keeps, and probes.csv and trials.csv.

What is written to the output folder, and when:
    .trials/          the run's record: run.json (its scenario and experiments)
                      first, then one JSON file per trial as it finishes,
                      each written atomically (temporary file, fsync, rename);
                      `lock` is held while a run writes the folder.
    scenario.yaml     at the start: the fully resolved scenario.
    probes.csv, trials.csv
                      every finished trial, sorted by experiment, trial and
                      probe, rewritten atomically as trials finish.
    fig*.png, compare.png, grasps.png, summary.json, report.md
                      at the end, from the two CSV files read back.

A trial's result is a plain dict (the JSON its record holds): experiment,
trial, status ("ok" or "failed"), message, wall_s, initial_condition,
physics, probes (one dict per probe), and "lost": true for a trial lost with
its worker, which --resume runs again.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shlex
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import filelock

from drake_wbgrasp.experiments import columns
from drake_wbgrasp.experiments.files import atomic_write_text, is_temporary
from drake_wbgrasp.scenario.errors import InputError, short

# The files the command writes in the output folder (besides RECORD_DIR);
# --overwrite removes them and leaves any other file alone.
OUTPUT_FILES = (
    "probes.csv",
    "trials.csv",
    "scenario.yaml",
    "fig3a.png",
    "fig3b.png",
    "fig4a.png",
    "fig4b.png",
    "compare.png",
    "grasps.png",
    "summary.json",
    "report.md",
)
# The run's record, inside the output folder: MANIFEST names the run's
# scenario and experiments, one JSON file per finished trial holds its whole
# result, LOCK is held while a run writes the folder.
RECORD_DIR = ".trials"
MANIFEST = "run.json"
LOCK = "lock"
RECORD_FORMAT = 1

Job = tuple[str, int]


# --- Results. -----------------------------------------------------------------------


def failed_result(experiment: str, trial: int, message: str, wall_s: float) -> dict:
    """A failed trial's result, with nothing measured."""
    return {"experiment": experiment, "trial": trial, "status": "failed",
            "message": message, "wall_s": wall_s, "initial_condition": {},
            "physics": {}, "probes": []}


def lost_result(experiment: str, trial: int, message: str) -> dict:
    """A trial lost with its worker: failed now, run again by --resume."""
    result = failed_result(experiment, trial, f"{message}; --resume runs it again", 0.0)
    result["lost"] = True
    return result


def result_to_dict(result) -> dict:
    """A runner's result (a TrialResult dataclass or a mapping) as a dict."""
    if dataclasses.is_dataclass(result) and not isinstance(result, type):
        return dataclasses.asdict(result)
    return dict(result)


def _json_default(value):
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return value.tolist()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    raise TypeError(f"{type(value).__name__} is not a plain value")


def plain_result(result) -> dict:
    """The result as the record holds it (a JSON round trip), so that a trial
    run now and one read back by --resume write the same cells."""
    result = result_to_dict(result)
    try:
        return json.loads(json.dumps(result, default=_json_default))
    except (TypeError, ValueError) as error:
        return failed_result(result["experiment"], result["trial"],
                             f"result could not be recorded: {error}",
                             result.get("wall_s") or 0.0)


def result_problem(result: Mapping, probes: int) -> str:
    """Why an "ok" result is not one (NaN, missing probes), or ""."""
    numbers_seen = sorted(int(probe.get("probe", 0)) for probe in result.get("probes") or [])
    if numbers_seen != list(range(1, probes + 1)):
        return (f"returned {len(numbers_seen)} probe rows numbered "
                f"{short(str(numbers_seen), 40)}, expected 1..{probes}")
    for probe in sorted(result["probes"], key=lambda row: int(row["probe"])):
        for key, value in probe.items():
            if isinstance(value, float) and not math.isfinite(value):
                return f"{value} in {key} at probe {probe['probe']}"
    for key, value in (result.get("physics") or {}).items():
        if isinstance(value, float) and not math.isfinite(value):
            return f"{value} in physics check {key}"
    return ""


# --- The record. --------------------------------------------------------------------


def record_name(key: Job) -> str:
    """The record's file name for a trial."""
    return f"{key[0]}-{int(key[1]):05d}.json"


def read_manifest(record: Path) -> dict | None:
    """The record's manifest, or None if there is none (or it is unreadable)."""
    try:
        manifest = json.loads((record / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


def write_manifest(record: Path, *, experiments: Sequence[str], scenario_yaml: str) -> None:
    """Writes the manifest: from then on the folder holds this run."""
    atomic_write_text(record / MANIFEST, json.dumps({
        "format": RECORD_FORMAT, "experiments": list(experiments),
        "scenario_yaml": scenario_yaml}, indent=1) + "\n", durable=True)


def read_finished(record: Path, jobs: Sequence[Job]) -> dict:
    """The finished trials in the record: (experiment, trial) -> result.

    Lost trials (their worker died) are not finished: they run again.
    """
    wanted = set(jobs)
    finished = {}
    for path in sorted(record.glob("*.json")):
        if path.name == MANIFEST:
            continue
        try:
            result = json.loads(path.read_text(encoding="utf-8"))
            key = (result["experiment"], int(result["trial"]))
        except (OSError, ValueError, KeyError, TypeError):
            continue  # Not one of ours: ignored (atomic writes leave no halves).
        if key in wanted and not result.get("lost"):
            finished[key] = result
    return finished


def take_lock(out_dir: Path) -> filelock.BaseFileLock:
    """Takes the record's lock (held until released or this process ends).

    Raises:
        InputError: another process holds it.
    """
    path = out_dir / RECORD_DIR / LOCK
    lock = filelock.FileLock(path)
    try:
        lock.acquire(timeout=0)
    except filelock.Timeout:
        raise InputError("--out", str(out_dir),
                         "a folder no other run is writing (another process holds "
                         f"{path}: wait for it or stop it)") from None
    return lock


def release(lock: filelock.BaseFileLock | None) -> None:
    """Releases a lock from take_lock (None: nothing to release)."""
    if lock is not None:
        lock.release()


def remove_outputs(out_dir: Path) -> None:
    """Removes the files this command writes (for --overwrite)."""
    for name in OUTPUT_FILES:
        (out_dir / name).unlink(missing_ok=True)
    for path in (out_dir / RECORD_DIR).glob("*.json"):
        path.unlink()


def _not_this_run(out_dir: Path, manifest: dict | None, scenario_yaml: str,
                  experiments: Sequence[str]) -> InputError | None:
    """Why the folder holds no run to resume here (None: it holds this run)."""
    if manifest is None:
        return InputError(
            "--out", str(out_dir),
            "a new or empty folder (this one is not empty and holds no run of this "
            "command to resume): choose another folder with --out, or pass "
            "--overwrite to write here (replacing only the files this command "
            "writes)")
    theirs = list(manifest.get("experiments") or [])
    if manifest.get("scenario_yaml") == scenario_yaml and theirs == list(experiments):
        return None
    command = shlex.join(["python", "-m", "drake_wbgrasp.experiments", *theirs,
                          "--scenario", str(out_dir / "scenario.yaml"),
                          "--out", str(out_dir), "--resume"])
    return InputError(
        "--out", str(out_dir),
        f"holds a run of another scenario or other experiments "
        f"({', '.join(theirs) or 'none'}; its scenario is "
        f"{out_dir / 'scenario.yaml'}): resume that run with `{command}`, "
        f"choose another folder with --out, or discard it with --overwrite")


def check_previous_run(out_dir: Path, scenario_yaml: str, experiments: Sequence[str],
                       jobs: Sequence[Job], *, resume: bool, overwrite: bool
                       ) -> tuple[dict, filelock.BaseFileLock | None]:
    """Decides what to do with what the output folder holds; writes nothing.

    Returns:
        (finished trials to keep, the record's lock if it was taken: only an
        existing lock file is locked here).

    Raises:
        InputError: the folder holds another run, this run without --resume,
            or other files, and neither --resume nor --overwrite applies; or
            another process is writing it.
    """
    if not out_dir.exists():
        return {}, None
    if not any(not is_temporary(path.name) for path in out_dir.iterdir()):
        return {}, None
    record = out_dir / RECORD_DIR
    lock = take_lock(out_dir) if (record / LOCK).is_file() else None
    try:
        if overwrite:
            return {}, lock
        refusal = _not_this_run(out_dir, read_manifest(record), scenario_yaml, experiments)
        if refusal is not None:
            raise refusal
        finished = read_finished(record, jobs)
        if not resume:
            state = "a finished" if len(finished) == len(jobs) else "an unfinished"
            raise InputError(
                "--out", str(out_dir),
                f"holds {state} run of this scenario ({len(finished)} of {len(jobs)} "
                f"trials done): finish it with --resume (finished trials are kept), "
                f"discard it with --overwrite, or choose another folder with --out")
        return finished, lock
    except BaseException:
        release(lock)
        raise


# --- The writer. --------------------------------------------------------------------


class ResultWriter:
    """Records each finished trial and keeps probes.csv and trials.csv current.

    A result goes first to its own file in the record (written atomically and
    fsynced: what --resume reads), then both CSV files are rewritten, sorted,
    through a temporary file and a rename, so that a reader or a kill never
    meets half a row. A rewrite costing more than ALWAYS_REWRITE_S (a very
    large run) is repeated at most once per ten times its cost; `flush`
    rewrites at once.
    """

    ALWAYS_REWRITE_S = 0.05

    def __init__(self, out_dir: Path, finished: Mapping, *, probes: int):
        self._out_dir = out_dir
        self._record = out_dir / RECORD_DIR
        self._probes = probes
        self._results: dict[Job, dict] = {}
        self._probe_text: dict[Job, str] = {}
        for result in finished.values():
            self._keep(result)
        self._cost, self._last = 0.0, -math.inf
        self.flush()

    def _keep(self, result: dict) -> None:
        key = (result["experiment"], int(result["trial"]))
        self._results[key] = result
        self._probe_text[key] = columns.csv_rows_text(columns.probe_rows(result))

    def add(self, result) -> dict:
        """Records one trial's result; returns it as recorded."""
        result = plain_result(result)
        if result["status"] == "ok":
            problem = result_problem(result, self._probes)
            if problem:
                result["status"], result["message"] = "failed", problem
        key = (result["experiment"], int(result["trial"]))
        atomic_write_text(self._record / record_name(key), json.dumps(result) + "\n",
                          durable=True)
        self._keep(result)
        if (self._cost < self.ALWAYS_REWRITE_S
                or time.monotonic() - self._last >= 10 * self._cost):
            self.flush()
        return result

    def flush(self) -> None:
        """Rewrites probes.csv and trials.csv now."""
        start = time.monotonic()
        keys = sorted(self._results, key=columns.job_sort_key)
        probes_text = (columns.csv_text(columns.PROBE_COLUMNS, [])
                       + "".join(self._probe_text[key] for key in keys))
        atomic_write_text(self._out_dir / "probes.csv", probes_text)
        atomic_write_text(self._out_dir / "trials.csv",
                          columns.trials_text([self._results[key] for key in keys]))
        self._last = time.monotonic()
        self._cost = self._last - start

    @property
    def count(self) -> int:
        """How many trials are recorded."""
        return len(self._results)

    @property
    def results(self) -> list[dict]:
        """The recorded results, in the files' order."""
        return [self._results[key] for key in sorted(self._results, key=columns.job_sort_key)]

    @property
    def physics_keys(self) -> list[str]:
        """The physics columns of trials.csv."""
        return columns.keys_in_order(self.results, "physics")
