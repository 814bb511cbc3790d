"""A sweep's record in its output folder: the manifest, the lock, which points
are complete, and what --resume keeps and --overwrite discards.

What is written to the output folder, and when:
    .sweep/manifest.json   first: the sweep's experiments, grid and base
                           scenario (what --resume must match) and its command.
    .sweep/lock            held while a sweep writes the folder.
    scenario.yaml          at the start: the base scenario, fully resolved.
    points/<i>_<slug>/     each point's results folder, written by
                           `experiments.runner.run` (its own record and resume).
    sweep.csv, sweep.json  rewritten as each point finishes.
    sweep.png              at the end.

A point is complete when its folder holds a finished run of its scenario:
the run's manifest matches, every trial is recorded (none lost), and
summary.json and report.md are newer than the last trial's record.
No drake is needed.
"""

from __future__ import annotations

import json
import shlex
import shutil
from collections.abc import Sequence
from pathlib import Path

import filelock

from drake_wbgrasp.experiments import records
from drake_wbgrasp.experiments.files import atomic_write_text, is_temporary
from drake_wbgrasp.scenario.errors import InputError

SWEEP_DIR = ".sweep"
MANIFEST = "manifest.json"
LOCK = "lock"
POINTS_DIR = "points"
RECORD_FORMAT = 1
#: The sweep's own files in the output folder; --overwrite removes them (and
#: the results folders under points/).
OUTPUT_FILES = ("sweep.csv", "sweep.json", "sweep.png", "scenario.yaml")
#: The manifest's keys that --resume must match.
IDENTITY_KEYS = ("format", "experiments", "grid", "base_scenario_yaml")


def identity(*, experiments: Sequence[str], grid: Sequence[dict],
             base_scenario_yaml: str) -> dict:
    """What makes a sweep this sweep: --resume refuses a folder of another."""
    return {"format": RECORD_FORMAT, "experiments": list(experiments),
            "grid": [{"field": axis["field"], "texts": list(axis["texts"])}
                     for axis in grid],
            "base_scenario_yaml": base_scenario_yaml}


def read_manifest(out_dir: Path) -> dict | None:
    """The sweep's manifest, or None if there is none (or it is unreadable)."""
    try:
        manifest = json.loads((out_dir / SWEEP_DIR / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


def write_manifest(out_dir: Path, sweep_identity: dict, command: str) -> None:
    """Writes the manifest: from then on the folder holds this sweep."""
    atomic_write_text(out_dir / SWEEP_DIR / MANIFEST,
                      json.dumps({**sweep_identity, "command": command}, indent=1) + "\n",
                      durable=True)


def take_lock(out_dir: Path) -> filelock.BaseFileLock:
    """Takes the sweep's lock (held until released or this process ends).

    Raises:
        InputError: another process holds it.
    """
    path = out_dir / SWEEP_DIR / LOCK
    lock = filelock.FileLock(path)
    try:
        lock.acquire(timeout=0)
    except filelock.Timeout:
        raise InputError("--out", str(out_dir),
                         "a folder no other sweep is writing (another process holds "
                         f"{path}: wait for it or stop it)") from None
    return lock


def point_complete(point_dir: Path, *, scenario_yaml: str, experiments: Sequence[str],
                   trials: int) -> bool:
    """Whether the folder holds a finished run of this scenario (see the module)."""
    record = point_dir / records.RECORD_DIR
    manifest = records.read_manifest(record)
    if manifest is None or manifest.get("scenario_yaml") != scenario_yaml or list(
            manifest.get("experiments") or []) != list(experiments):
        return False
    jobs = [(experiment, trial) for experiment in experiments for trial in range(trials)]
    if len(records.read_finished(record, jobs)) != len(jobs):
        return False
    try:
        analysed = min((point_dir / name).stat().st_mtime
                       for name in ("summary.json", "report.md"))
        newest = max(path.stat().st_mtime for path in record.glob("*.json"))
    except (OSError, ValueError):
        return False
    return analysed >= newest


def _refusal(out_dir: Path, manifest: dict | None, sweep_identity: dict, resume: bool,
             points_done: tuple[int, int]) -> InputError | None:
    """Why the folder holds no sweep to write here (None: it may be resumed)."""
    if manifest is None:
        return InputError(
            "--out", str(out_dir),
            "a new or empty folder (this one is not empty and holds no sweep to "
            "resume): choose another folder with --out, or pass --overwrite to write "
            "here (replacing only the files and point folders the sweep writes)")
    if any(manifest.get(key) != sweep_identity[key] for key in IDENTITY_KEYS):
        command = manifest.get("command") or shlex.join(
            ["python", "-m", "drake_wbgrasp.sweep", "...", "--resume"])
        return InputError(
            "--out", str(out_dir),
            "holds a sweep of another grid, base scenario or experiments (see "
            f"{out_dir / SWEEP_DIR / MANIFEST}): resume that sweep with `{command}`, "
            "choose another folder with --out, or discard it with --overwrite")
    if resume:
        return None
    done, total = points_done
    state = "a finished" if done == total else "an unfinished"
    return InputError(
        "--out", str(out_dir),
        f"holds {state} sweep of this grid ({done} of {total} points done): finish it "
        "with --resume (complete points are kept), discard it with --overwrite, or "
        "choose another folder with --out")


def check_previous_sweep(out_dir: Path, sweep_identity: dict, *, resume: bool,
                         overwrite: bool, points_done: tuple[int, int]
                         ) -> filelock.BaseFileLock | None:
    """Decides what to do with what the output folder holds; writes nothing.

    Args:
        out_dir: the sweep's folder.
        sweep_identity: from `identity`.
        resume: finish the sweep the folder holds.
        overwrite: discard it.
        points_done: (complete points, all points), for the message.

    Returns:
        The sweep's lock if it was taken (only an existing lock file is
        locked here), else None.

    Raises:
        InputError: the folder holds another sweep, this sweep without
            --resume, or other files, and --overwrite is not given; or another
            process is writing it.
    """
    if not out_dir.exists() or all(is_temporary(path.name) for path in out_dir.iterdir()):
        return None
    lock = take_lock(out_dir) if (out_dir / SWEEP_DIR / LOCK).is_file() else None
    try:
        refusal = None if overwrite else _refusal(
            out_dir, read_manifest(out_dir), sweep_identity, resume, points_done)
        if refusal is not None:
            raise refusal
        return lock
    except BaseException:
        records.release(lock)
        raise


def remove_outputs(out_dir: Path) -> None:
    """Removes what a sweep writes (for --overwrite): its files, its manifest,
    and each results folder under points/ (a folder holding a run's record);
    other files are left alone."""
    for name in OUTPUT_FILES:
        (out_dir / name).unlink(missing_ok=True)
    (out_dir / SWEEP_DIR / MANIFEST).unlink(missing_ok=True)
    points = out_dir / POINTS_DIR
    if not points.is_dir():
        return
    for folder in points.iterdir():
        if folder.is_dir() and (folder / records.RECORD_DIR).is_dir():
            shutil.rmtree(folder)
    if not any(points.iterdir()):
        points.rmdir()
