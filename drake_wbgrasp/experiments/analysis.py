"""The experiments' results as rows and trial-by-probe arrays, and their statistics.

Pure functions with no drake import, so that they can be tested and rerun on
a results folder alone. A *probe row* is a dict with the columns of
`columns.PROBE_COLUMNS`, either as read from probes.csv (every value a
string) or as built in memory (numbers); a *trial row* is a dict with the
columns of trials.csv. Units are SI: net force in N (a sum of unit contact
forces), net moment in N·m. The claims (`claims`), the figures (`figures`)
and the summary (`report`) are computed from these.
"""

from __future__ import annotations

import csv
import gzip
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from drake_wbgrasp.scenario.names import EXPERIMENTS

__all__ = ["EXPERIMENTS", "Trajectories", "failed_counts", "finite", "format_number",
           "nan_mean", "nan_median", "nan_std", "paired_t", "per_probe_stats", "read_csv",
           "select_ok", "to_float", "trajectories", "trial_key"]


# --- Reading rows. -------------------------------------------------------------


def read_csv(path: str | os.PathLike) -> list[dict[str, str]]:
    """Reads a CSV file written by the experiments.

    Args:
        path: probes.csv or trials.csv, or the same gzip-compressed (a name
            ending in .gz, as the committed results keep probes.csv).

    Returns:
        One dict per row, keyed by column name, values as strings.
    """
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "rt", newline="", encoding="utf-8") as stream:
        return list(csv.DictReader(stream))


def trial_key(row: Mapping) -> tuple[str, int]:
    """Returns (experiment, trial index) of a probe or trial row."""
    return str(row["experiment"]), int(row["trial"])


def select_ok(
    probe_rows: Iterable[Mapping], trial_rows: Iterable[Mapping]
) -> list[Mapping]:
    """Returns the probe rows of the trials whose status is "ok".

    Args:
        probe_rows: rows of probes.csv.
        trial_rows: rows of trials.csv.

    Returns:
        The probe rows of successful trials, in their original order.
    """
    ok = {trial_key(row) for row in trial_rows if row["status"] == "ok"}
    return [row for row in probe_rows if trial_key(row) in ok]


def failed_counts(trial_rows: Iterable[Mapping]) -> dict[str, int]:
    """Returns the number of failed trials per experiment (0 for none)."""
    counts: dict[str, int] = {}
    for row in trial_rows:
        counts.setdefault(str(row["experiment"]), 0)
        if row["status"] != "ok":
            counts[str(row["experiment"])] += 1
    return counts


def to_float(value) -> float:
    """A cell as a float: NaN for an empty one."""
    if value is None or value == "":
        return math.nan
    return float(value)


@dataclass
class Trajectories:
    """One experiment's probe values, trial by probe.

    Attributes:
        experiment: the experiment's name.
        trials: trial indices, sorted; row i of each array is trials[i].
        net_force: (trials, probes) net force over all contacts, N; NaN where a
            probe is missing.
        net_moment: (trials, probes) net moment over all contacts, N·m.
        contacts: contacts[i][k] is the ';'-joined regions in touch at probe
            k + 1 of trials[i] ("" where missing).
    """

    experiment: str
    trials: list[int]
    net_force: np.ndarray
    net_moment: np.ndarray
    contacts: list[list[str]]

    def at(self, field: str, probe: int) -> np.ndarray:
        """Returns the field's values at a probe (from 1) over trials, NaN kept."""
        return getattr(self, field)[:, probe - 1]


def trajectories(rows: Iterable[Mapping], experiment: str, *, probes: int) -> Trajectories:
    """Collects one experiment's rows into trial-by-probe arrays.

    Args:
        rows: probe rows (any experiments; others are skipped).
        experiment: which experiment to collect.
        probes: probes per trial; rows beyond it are ignored.

    Returns:
        The experiment's trajectories (no trials if it has no rows).

    Raises:
        ValueError: if a (trial, probe) appears twice.
    """
    by_trial: dict[int, dict[int, Mapping]] = {}
    for row in rows:
        if row["experiment"] != experiment:
            continue
        trial, probe = int(row["trial"]), int(row["probe"])
        if not 1 <= probe <= probes:
            continue
        probes_of_trial = by_trial.setdefault(trial, {})
        if probe in probes_of_trial:
            raise ValueError(f"{experiment} trial {trial} probe {probe}: appears twice")
        probes_of_trial[probe] = row
    trials = sorted(by_trial)
    net_force = np.full((len(trials), probes), math.nan)
    net_moment = np.full((len(trials), probes), math.nan)
    contacts = [[""] * probes for _ in trials]
    for i, trial in enumerate(trials):
        for probe, row in by_trial[trial].items():
            net_force[i, probe - 1] = to_float(row["net_force"])
            net_moment[i, probe - 1] = to_float(row["net_moment"])
            contacts[i][probe - 1] = str(row.get("contacts") or "")
    return Trajectories(experiment, trials, net_force, net_moment, contacts)


# --- Statistics. ----------------------------------------------------------------


def finite(values: np.ndarray) -> np.ndarray:
    """The values that are not NaN."""
    values = np.asarray(values, dtype=float)
    return values[~np.isnan(values)]


def nan_mean(values: np.ndarray) -> float:
    """Mean of the values that are not NaN (NaN if none is)."""
    values = finite(values)
    return float(values.mean()) if values.size else math.nan


def nan_std(values: np.ndarray) -> float:
    """Population standard deviation of the values that are not NaN (NaN if none is)."""
    values = finite(values)
    return float(values.std()) if values.size else math.nan


def nan_median(values: np.ndarray) -> float:
    """Median of the values that are not NaN (NaN if none is)."""
    values = finite(values)
    return float(np.median(values)) if values.size else math.nan


def paired_t(before: np.ndarray, after: np.ndarray) -> tuple[float, int]:
    """Paired t statistic of before − after over the pairs where both are known.

    t = mean(d) / (std(d, ddof=1) / sqrt(n)), computed with numpy; no p-value.

    Returns:
        (t, n). t is NaN with fewer than two pairs, ±inf if every difference is
        the same non-zero value, 0 if every difference is zero.
    """
    before, after = np.asarray(before, float), np.asarray(after, float)
    known = ~(np.isnan(before) | np.isnan(after))
    differences = before[known] - after[known]
    n = int(differences.size)
    if n < 2:
        return math.nan, n
    mean, spread = float(differences.mean()), float(differences.std(ddof=1))
    if spread == 0.0:
        return (0.0 if mean == 0.0 else math.copysign(math.inf, mean)), n
    return mean / (spread / math.sqrt(n)), n


def format_number(value: float, digits: int = 3) -> str:
    """Formats a number for a sentence: 3 significant digits."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:.{digits}g}"


def per_probe_stats(rows: Iterable[Mapping], experiment: str, *, probes: int) -> dict:
    """Mean and standard deviation over trials of net force and moment per probe.

    Returns:
        {"probe": [1..probes], "n_trials": [...], "net_force_mean": [...],
        "net_force_std": [...], "net_moment_mean": [...], "net_moment_std": [...]}
        (population standard deviation; NaN where no trial has the probe).
    """
    data = trajectories(rows, experiment, probes=probes)
    stats: dict[str, list] = {"probe": list(range(1, probes + 1)), "n_trials": []}
    for field in ("net_force", "net_moment"):
        stats[f"{field}_mean"] = []
        stats[f"{field}_std"] = []
    for probe in range(1, probes + 1):
        stats["n_trials"].append(int(finite(data.at("net_force", probe)).size))
        for field in ("net_force", "net_moment"):
            stats[f"{field}_mean"].append(nan_mean(data.at(field, probe)))
            stats[f"{field}_std"].append(nan_std(data.at(field, probe)))
    return stats
