"""Analysis of the experiments of Platt, Fagg & Grupen (ICRA 2003) §5.

Pure functions over rows, with no drake import, so that they can be tested and
rerun on a results directory alone. A *probe row* is a dict with the columns of
`PROBE_COLUMNS`, either as read from probes.csv (every value a string) or as
built in memory (numbers); a *trial row* is a dict with the columns of
trials.csv. Units are SI: net force in N (a sum of unit contact forces), net
moment in N·m.

The paper's claims are restated as numbers in the module constants below; each
says which words of the paper it restates. `compute_claims` tests them,
`write_figures` draws the paper's Figures 3 and 4 and a comparison,
`build_summary` gathers every number reported, and `write_report` renders that
summary as markdown.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# The experiments, in the paper's order (§5.1, §5.2, §5.3). The same names as
# drake_wbgrasp.trial.EXPERIMENTS, repeated here so that analysis needs no drake.
EXPERIMENTS = ("palmar", "thumb-fingers", "proximal-distal")

# The columns of probes.csv, in order.
PROBE_COLUMNS = (
    "experiment",
    "trial",
    "probe",
    "opposition_space",
    "net_force",
    "net_moment",
    "net_force_all",
    "net_moment_all",
    "n_contacts",
    "contacts",
    "space_net_force",
    "space_net_moment",
    "error",
    "complete",
    "missing",
    "attempts",
    "decision",
    "step_scale",
    "step_length",
    "capped",
    "moment_share",
    "best_probe",
    "best_error",
    "sim_time",
    "max_penetration",
    "untracked_contacts",
)

# The paper's probe count and switch probe (§5: "40 trials composed of 40
# tactile probes each"; §5.3: "the proximal controller for the first 20
# probes"). Only used to word the claims.
PAPER_PROBES = 40
PAPER_SWITCH_PROBE = 20

# --- Thresholds: each restates the paper's words as a number. ---------------

# §5.1 "By the twentieth probe, the net force for all trials but one has fallen
# below 1.5 Newtons."
FORCE_CONVERGED_N = 1.5
# §5.1 "all trials but one" (of 40): the share of trials that must converge.
FORCE_CONVERGED_FRACTION = 39 / 40
# §5.1 "the palmar opposition space does not significantly reduce net moment":
# a relative reduction of the mean moment below this is not significant...
MOMENT_REDUCTION_NOT_SIGNIFICANT = 0.25
# ... nor is one whose paired t statistic is below this in magnitude (about the
# two-sided 5 % critical value of Student's t for 40 pairs).
PAIRED_T_SIGNIFICANT = 2.0
# §5.2 "The average net moment converges to a value less than two ... the
# palmar (proximal) controller that remains at an average value of four":
# thumb-fingers' final mean moment at most 2/4 of palmar's.
DISTAL_TO_PALMAR_MOMENT_RATIO = 0.5
# §5.2 "several trajectories for which net force never falls below two Newtons".
STUCK_FORCE_N = 2.0
# §5.2 "several" such trajectories: at least two.
STUCK_TRIALS_SEVERAL = 2
# §5.3 "a similar effect on net force as that shown for the proximal controller
# alone": final mean force at most 25 % above palmar's.
SIMILAR_FORCE_TOLERANCE = 0.25
# §5.3 "the distal controller immediately drives net moment lower": final mean
# moment below 0.75 of the mean at the switch.
MOMENT_DROP_AFTER_SWITCH_RATIO = 0.75


# --- Reading rows. -------------------------------------------------------------


def read_csv(path: str | os.PathLike) -> list[dict[str, str]]:
    """Reads a CSV file written by the experiments.

    Args:
        path: probes.csv or trials.csv.

    Returns:
        One dict per row, keyed by column name, values as strings.
    """
    with open(path, newline="", encoding="utf-8") as stream:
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


def _float(value) -> float:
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
            net_force[i, probe - 1] = _float(row["net_force"])
            net_moment[i, probe - 1] = _float(row["net_moment"])
            contacts[i][probe - 1] = str(row.get("contacts") or "")
    return Trajectories(experiment, trials, net_force, net_moment, contacts)


# --- Statistics. ----------------------------------------------------------------


def _finite(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return values[~np.isnan(values)]


def _mean(values: np.ndarray) -> float:
    values = _finite(values)
    return float(values.mean()) if values.size else math.nan


def _std(values: np.ndarray) -> float:
    values = _finite(values)
    return float(values.std()) if values.size else math.nan


def _median(values: np.ndarray) -> float:
    values = _finite(values)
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


def _all_hold(*parts: bool | None) -> bool | None:
    """Three-valued AND: False if any part fails, else None if any is unknown."""
    if any(part is False for part in parts):
        return False
    if any(part is None for part in parts):
        return None
    return True


def _num(value: float, digits: int = 3) -> str:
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
        stats["n_trials"].append(int(_finite(data.at("net_force", probe)).size))
        for field in ("net_force", "net_moment"):
            stats[f"{field}_mean"].append(_mean(data.at(field, probe)))
            stats[f"{field}_std"].append(_std(data.at(field, probe)))
    return stats


# --- The paper's claims. --------------------------------------------------------


def _claim(claim_id: str, experiment: str, statement: str, paper: str, rule: str) -> dict:
    return {
        "id": claim_id,
        "experiment": experiment,
        "statement": statement,
        "paper": paper,
        "rule": rule,
        "measured": "",
        "holds": None,
    }


def _not_run(claim: dict, missing: Sequence[str]) -> dict:
    claim["measured"] = "not run (no successful trials): " + ", ".join(missing)
    claim["holds"] = None
    return claim


def _success_share(data: Trajectories, *, probes: int, moment_limit: float) -> float:
    """Share of trials ending with force < FORCE_CONVERGED_N and moment < limit."""
    if not data.trials or math.isnan(moment_limit):
        return math.nan
    force, moment = data.at("net_force", probes), data.at("net_moment", probes)
    succeeded = (force < FORCE_CONVERGED_N) & (moment < moment_limit)
    return float(np.count_nonzero(succeeded)) / len(data.trials)


def compute_claims(rows: Iterable[Mapping], *, probes: int, switch_probe: int) -> list[dict]:
    """Tests the paper's claims (§5) on the probe rows of successful trials.

    "Probe 20" of the paper is read as `switch_probe` (20 of 40 in the paper),
    so that shorter runs keep the paper's proportions; "the last probe" is
    probe `probes`. Means are over the trials that have the probe.

    Args:
        rows: probe rows of the trials to analyse (failed trials left out).
        probes: probes per trial.
        switch_probe: the last palmar probe of proximal-distal; also "probe 20".

    Returns:
        Claims C1..C6, each a dict with id, experiment, statement (the paper's
        words, short), paper (what the paper reports), rule (how it is tested),
        measured (a sentence with numbers), holds (True, False, or None when an
        experiment it needs did not run), and value fields.

    Raises:
        ValueError: if probes < 1 or switch_probe is not in 1..probes.
    """
    if probes < 1 or not 1 <= switch_probe <= probes:
        raise ValueError(f"switch_probe: {switch_probe}: a whole number in 1..{probes}")
    rows = list(rows)
    data = {name: trajectories(rows, name, probes=probes) for name in EXPERIMENTS}
    ran = {name: bool(data[name].trials) for name in EXPERIMENTS}
    palmar, distal, combined = (data[name] for name in EXPERIMENTS)
    last = probes

    def missing(*names: str) -> list[str]:
        return [name for name in names if not ran[name]]

    claims = []

    # C1: palmar net force below 1.5 N by probe 20 in all trials but one.
    claim = _claim(
        "C1",
        "palmar",
        "By the twentieth probe, the net force for all trials but one has fallen "
        "below 1.5 Newtons.",
        "39 of 40 trials below 1.5 N by probe 20 (Fig. 3a)",
        f"fraction of palmar trials with net force < {FORCE_CONVERGED_N} N at probe "
        f"{switch_probe} (the switch probe, the paper's probe {PAPER_SWITCH_PROBE}) "
        f">= {FORCE_CONVERGED_FRACTION:.4g} (39/40)",
    )
    if missing("palmar"):
        claims.append(_not_run(claim, missing("palmar")))
    else:
        force = palmar.at("net_force", switch_probe)
        known = _finite(force)
        n_below = int(np.count_nonzero(known < FORCE_CONVERGED_N))
        n_trials = len(palmar.trials)
        fraction = n_below / n_trials
        claim.update(
            probe=switch_probe,
            threshold_n=FORCE_CONVERGED_N,
            n_trials=n_trials,
            n_below=n_below,
            fraction=fraction,
            not_below_trials=[
                trial
                for trial, value in zip(palmar.trials, force)
                if not value < FORCE_CONVERGED_N
            ],
        )
        claim["measured"] = (
            f"{n_below} of {n_trials} trials ({fraction:.1%}) below "
            f"{FORCE_CONVERGED_N} N at probe {switch_probe}"
        )
        claim["holds"] = bool(fraction >= FORCE_CONVERGED_FRACTION)
        claims.append(claim)

    # C2: palmar does not significantly reduce net moment.
    claim = _claim(
        "C2",
        "palmar",
        "The palmar opposition space does not significantly reduce net moment.",
        "moment not significantly reduced over probes 1-20, average about 4 "
        "(labelled N·m) (Fig. 3b)",
        f"palmar mean net moment at probe {switch_probe} vs probe 1: holds if the "
        f"relative reduction is < {MOMENT_REDUCTION_NOT_SIGNIFICANT:.0%} or the "
        f"paired t statistic of (probe 1 - probe {switch_probe}) over trials, "
        f"computed with numpy, has |t| < {PAIRED_T_SIGNIFICANT}",
    )
    if missing("palmar"):
        claims.append(_not_run(claim, missing("palmar")))
    else:
        first = palmar.at("net_moment", 1)
        at_switch = palmar.at("net_moment", switch_probe)
        mean_first, mean_switch = _mean(first), _mean(at_switch)
        reduction = (
            (mean_first - mean_switch) / mean_first if mean_first > 0.0 else math.nan
        )
        t_statistic, n_pairs = paired_t(first, at_switch)
        small = bool(reduction < MOMENT_REDUCTION_NOT_SIGNIFICANT)
        not_significant = bool(abs(t_statistic) < PAIRED_T_SIGNIFICANT)
        claim.update(
            probe_first=1,
            probe_switch=switch_probe,
            mean_moment_first=mean_first,
            mean_moment_switch=mean_switch,
            relative_reduction=reduction,
            paired_t=t_statistic,
            n_pairs=n_pairs,
        )
        claim["measured"] = (
            f"mean {_num(mean_first)} -> {_num(mean_switch)} N·m from probe 1 to "
            f"{switch_probe} (reduction {_num(100 * reduction, 2)} %), paired "
            f"t = {_num(t_statistic)} (n = {n_pairs})"
        )
        claim["holds"] = small or not_significant
        claims.append(claim)

    # C3: thumb-fingers ends with about half palmar's moment.
    claim = _claim(
        "C3",
        "thumb-fingers",
        "The average net moment converges to a value less than two Newton-Meters "
        "... the palmar controller remains at an average value of four.",
        "final mean moment < 2 vs about 4 for palmar (labelled N·m; ratio 0.5) "
        "(Fig. 4b)",
        f"thumb-fingers mean net moment at probe {last} <= "
        f"{DISTAL_TO_PALMAR_MOMENT_RATIO} x palmar's mean at probe {last}",
    )
    if missing("thumb-fingers", "palmar"):
        claims.append(_not_run(claim, missing("thumb-fingers", "palmar")))
    else:
        distal_final = _mean(distal.at("net_moment", last))
        palmar_final = _mean(palmar.at("net_moment", last))
        ratio = distal_final / palmar_final if palmar_final > 0.0 else math.nan
        claim.update(
            probe=last,
            thumb_fingers_final_moment_mean=distal_final,
            palmar_final_moment_mean=palmar_final,
            ratio=ratio,
        )
        claim["measured"] = (
            f"final mean moment {_num(distal_final)} N·m vs palmar "
            f"{_num(palmar_final)} N·m (ratio {_num(ratio)})"
        )
        claim["holds"] = bool(distal_final <= DISTAL_TO_PALMAR_MOMENT_RATIO * palmar_final)
        claims.append(claim)

    # C4: several thumb-fingers trials never get net force below 2 N.
    claim = _claim(
        "C4",
        "thumb-fingers",
        "There are several trajectories for which net force never falls below "
        "two Newtons.",
        "several of 40 trials never below 2 N (stuck in minima like Fig. 1b) "
        "(Fig. 4a)",
        f"count the thumb-fingers trials whose net force stays >= {STUCK_FORCE_N} N "
        f"at every probe; holds if there are at least {STUCK_TRIALS_SEVERAL} "
        f"(\"several\")",
    )
    if missing("thumb-fingers"):
        claims.append(_not_run(claim, missing("thumb-fingers")))
    else:
        lowest = np.array([_finite(row).min() if _finite(row).size else math.nan
                           for row in distal.net_force])
        stuck = [trial for trial, value in zip(distal.trials, lowest)
                 if value >= STUCK_FORCE_N]
        claim.update(
            threshold_n=STUCK_FORCE_N,
            n_trials=len(distal.trials),
            n_stuck=len(stuck),
            stuck_trials=stuck,
        )
        if stuck:
            i = distal.trials.index(stuck[0])
            known = np.flatnonzero(~np.isnan(distal.net_force[i]))
            final = int(known[-1]) if known.size else last - 1
            claim.update(
                example_trial=stuck[0],
                example_probe=final + 1,
                example_final_net_force=float(distal.net_force[i, final]),
                example_final_net_moment=float(distal.net_moment[i, final]),
                example_final_contacts=distal.contacts[i][final],
            )
        named = ", ".join(str(trial) for trial in stuck) if stuck else "none"
        claim["measured"] = (
            f"{len(stuck)} of {len(distal.trials)} trials never below "
            f"{STUCK_FORCE_N} N (trials: {named})"
        )
        claim["holds"] = len(stuck) >= STUCK_TRIALS_SEVERAL
        claims.append(claim)

    # C5: proximal-distal: force like palmar alone, moment drops after the switch.
    claim = _claim(
        "C5",
        "proximal-distal",
        "The combination has a similar effect on net force as the proximal "
        "controller alone; the distal controller immediately drives net moment "
        "lower.",
        "force like palmar alone (not shown); clear drop of moment right after the "
        "switch at probe 20 (Fig. 3b)",
        f"(a) proximal-distal final mean net force <= "
        f"{1 + SIMILAR_FORCE_TOLERANCE:g} x palmar's (within "
        f"{SIMILAR_FORCE_TOLERANCE:.0%} or lower) and (b) its mean net moment at "
        f"probe {last} < {MOMENT_DROP_AFTER_SWITCH_RATIO} x its mean at probe "
        f"{switch_probe}",
    )
    if missing("proximal-distal"):
        claims.append(_not_run(claim, missing("proximal-distal", "palmar")))
    else:
        force_final = _mean(combined.at("net_force", last))
        moment_switch = _mean(combined.at("net_moment", switch_probe))
        moment_final = _mean(combined.at("net_moment", last))
        moment_after = (
            _mean(combined.at("net_moment", switch_probe + 1))
            if switch_probe < last else math.nan
        )
        moment_ratio = moment_final / moment_switch if moment_switch > 0.0 else math.nan
        holds_moment = bool(moment_final < MOMENT_DROP_AFTER_SWITCH_RATIO * moment_switch)
        claim.update(
            final_force_mean=force_final,
            moment_at_switch_mean=moment_switch,
            moment_after_switch_mean=moment_after,
            final_moment_mean=moment_final,
            moment_ratio=moment_ratio,
            holds_moment=holds_moment,
        )
        if ran["palmar"]:
            palmar_force = _mean(palmar.at("net_force", last))
            force_ratio = force_final / palmar_force if palmar_force > 0.0 else math.nan
            holds_force = bool(force_final <= (1 + SIMILAR_FORCE_TOLERANCE) * palmar_force)
            force_text = (
                f"(a) final mean force {_num(force_final)} N vs palmar "
                f"{_num(palmar_force)} N (ratio {_num(force_ratio)})"
            )
        else:
            palmar_force = force_ratio = math.nan
            holds_force = None
            force_text = (
                f"(a) final mean force {_num(force_final)} N; palmar not run"
            )
        claim.update(
            palmar_final_force_mean=palmar_force,
            force_ratio=force_ratio,
            holds_force=holds_force,
        )
        claim["measured"] = (
            f"{force_text}; (b) mean moment {_num(moment_switch)} N·m at probe "
            f"{switch_probe}, {_num(moment_after)} at probe {switch_probe + 1}, "
            f"{_num(moment_final)} at probe {last} (ratio {_num(moment_ratio)})"
        )
        claim["holds"] = _all_hold(holds_force, holds_moment)
        claims.append(claim)

    # C6: proximal-distal better than either alone.
    claim = _claim(
        "C6",
        "proximal-distal",
        "Combining the proximal and distal controllers is better than using "
        "either controller on its own.",
        "better than either alone (§5.3)",
        f"proximal-distal final mean force <= thumb-fingers' and final mean moment "
        f"<= palmar's (at probe {last}). Also reported, not tested: the share of "
        f"each experiment's trials ending with net force < {FORCE_CONVERGED_N} N "
        f"and net moment below the median final moment of palmar",
    )
    if missing("proximal-distal"):
        claims.append(_not_run(claim, missing("proximal-distal", "thumb-fingers",
                                              "palmar")))
    else:
        force_final = _mean(combined.at("net_force", last))
        moment_final = _mean(combined.at("net_moment", last))
        distal_force = _mean(distal.at("net_force", last)) if ran["thumb-fingers"] else math.nan
        palmar_moment = _mean(palmar.at("net_moment", last)) if ran["palmar"] else math.nan
        palmar_median = _median(palmar.at("net_moment", last)) if ran["palmar"] else math.nan
        holds_force = bool(force_final <= distal_force) if ran["thumb-fingers"] else None
        holds_moment = bool(moment_final <= palmar_moment) if ran["palmar"] else None
        shares = {
            name: _success_share(data[name], probes=last, moment_limit=palmar_median)
            for name in EXPERIMENTS
        }
        claim.update(
            final_force_mean=force_final,
            thumb_fingers_final_force_mean=distal_force,
            final_moment_mean=moment_final,
            palmar_final_moment_mean=palmar_moment,
            palmar_final_moment_median=palmar_median,
            success_share={name: shares[name] for name in EXPERIMENTS},
            holds_force=holds_force,
            holds_moment=holds_moment,
        )
        claim["measured"] = (
            f"final mean force {_num(force_final)} N vs thumb-fingers "
            f"{_num(distal_force)} N; final mean moment {_num(moment_final)} N·m vs "
            f"palmar {_num(palmar_moment)} N·m; trials ending with force < "
            f"{FORCE_CONVERGED_N} N and moment < {_num(palmar_median)} N·m: "
            + ", ".join(
                f"{name} {_num(100 * shares[name], 3)} %" for name in EXPERIMENTS
            )
        )
        claim["holds"] = _all_hold(holds_force, holds_moment)
        claims.append(claim)

    return claims


# --- Physics sanity. -------------------------------------------------------------


# What each physics check of drake_wbgrasp.trial.TrialRunner measures, for the
# report (other keys are reported by name alone).
PHYSICS_DESCRIPTIONS = {
    "max_penetration_m": "deepest robot-object penetration over the trial, m",
    "min_joint_limit_margin_rad": "closest approach of any joint to its limit over the "
                                  "trial, rad (negative: past the limit)",
    "untracked_contacts": "contacts on robot geometry that is not a tactile region "
                          "(per probe the most at once, summed over probes)",
}


def physics_summary(
    trial_rows: Iterable[Mapping],
    physics_keys: Sequence[str],
    limits: Mapping[str, str] | None = None,
) -> list[dict]:
    """Aggregates the trials' physics checks.

    A key named "max_..." is aggregated by its maximum, "min_..." by its
    minimum, any other (a count) by its sum, over the trials that report it.

    Args:
        trial_rows: rows of trials.csv (failed trials included).
        physics_keys: the physics columns of trials.csv.
        limits: optional words on the bound a check enforces, by key.

    Returns:
        One dict per key: key, description, limit ("" if none given),
        aggregate ("max", "min" or "sum"), value, n_trials, n_nonzero (trials
        with a non-zero value), and worst_trial ("experiment/trial" attaining
        it, or with the largest count).
    """
    trial_rows = list(trial_rows)
    limits = dict(limits or {})
    summary = []
    for key in physics_keys:
        reported = [(row, _float(row.get(key))) for row in trial_rows]
        reported = [(row, value) for row, value in reported if not math.isnan(value)]
        if key.startswith("max_"):
            aggregate = "max"
        elif key.startswith("min_"):
            aggregate = "min"
        else:
            aggregate = "sum"
        entry = {"key": key, "description": PHYSICS_DESCRIPTIONS.get(key, ""),
                 "limit": limits.get(key, ""), "aggregate": aggregate, "value": math.nan,
                 "n_trials": len(reported),
                 "n_nonzero": sum(value != 0.0 for _, value in reported),
                 "worst_trial": ""}
        if reported:
            values = [value for _, value in reported]
            if aggregate == "min":
                worst = int(np.argmin(values))
                entry["value"] = values[worst]
            else:
                worst = int(np.argmax(values))
                entry["value"] = values[worst] if aggregate == "max" else float(sum(values))
            row = reported[worst][0]
            if aggregate != "sum" or values[worst] != 0.0:  # No worst of all-zero counts.
                entry["worst_trial"] = f"{row['experiment']}/{row['trial']}"
        summary.append(entry)
    return summary


# --- Files. ------------------------------------------------------------------------


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, durable: bool = False) -> None:
    """Writes a file through a temporary file in the same folder and os.replace.

    Readers see the old file or the new one, never a part; a process killed
    mid-write leaves at most a hidden `.<name>.tmp-<pid>` file beside it.

    Args:
        path: the file to write.
        data: its new content.
        durable: also fsync the file before the rename, so that the new content
            survives a crash of the machine, not only of the process.
    """
    path = Path(path)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(temporary, "wb") as stream:
            stream.write(data)
            if durable:
                stream.flush()
                os.fsync(stream.fileno())
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def atomic_write_text(path: str | os.PathLike, text: str, *, durable: bool = False) -> None:
    """Writes UTF-8 text atomically (see atomic_write_bytes)."""
    atomic_write_bytes(path, text.encode("utf-8"), durable=durable)


# --- Figures. ----------------------------------------------------------------------

# (file name, experiment, field, title) of each figure after the paper's.
_PAPER_FIGURES = (
    ("fig3a.png", "palmar", "net_force",
     "Fig. 3a: net force, palmar (proximal) controller"),
    ("fig3b.png", "proximal-distal", "net_moment",
     "Fig. 3b: net moment, palmar (proximal) then thumb-fingers (distal)"),
    ("fig4a.png", "thumb-fingers", "net_force",
     "Fig. 4a: net force, thumb-fingers (distal) controller"),
    ("fig4b.png", "thumb-fingers", "net_moment",
     "Fig. 4b: net moment, thumb-fingers (distal) controller"),
)
_AXIS_LABELS = {"net_force": "net force (N)", "net_moment": "net moment (N·m)"}
_COLOURS = {"palmar": "tab:blue", "thumb-fingers": "tab:orange",
            "proximal-distal": "tab:green"}


def _new_figure(width: float, height: float):
    # The Agg canvas directly, without pyplot: no global state, no display.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save_figure(figure, path: Path) -> None:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())


def _trials_note(n_ok: int, n_failed: int, radius_m: float | None) -> str:
    note = f"{n_ok} trials"
    if radius_m is not None:
        note += f", cylinder radius {100 * radius_m:.3g} cm"
    if n_failed:
        note += f"; {n_failed} failed trial{'s' if n_failed > 1 else ''} left out"
    return note


def write_figures(
    rows: Iterable[Mapping],
    *,
    out_dir: str | os.PathLike,
    experiments: Sequence[str],
    probes: int,
    switch_probe: int,
    failed: Mapping[str, int] | None = None,
    radius_m: float | None = None,
) -> list[str]:
    """Draws the paper's Figures 3a, 3b, 4a, 4b and a comparison of the three.

    Every trial is a thin grey line, the mean over trials a bold line. A figure
    is skipped when its experiment did not run.

    Args:
        rows: probe rows of successful trials.
        out_dir: where to write the PNG files.
        experiments: the experiments that ran.
        probes: probes per trial.
        switch_probe: the last palmar probe of proximal-distal.
        failed: failed trials per experiment, shown in the titles.
        radius_m: the cylinder's radius, shown in the titles.

    Returns:
        The file names written, in order.
    """
    rows = list(rows)
    failed = dict(failed or {})
    out_dir = Path(out_dir)
    data = {name: trajectories(rows, name, probes=probes) for name in EXPERIMENTS}
    probe_numbers = np.arange(1, probes + 1)
    written = []
    thresholds = {"fig3a.png": FORCE_CONVERGED_N, "fig4a.png": STUCK_FORCE_N}
    for file_name, experiment, field, title in _PAPER_FIGURES:
        if experiment not in experiments:
            continue
        trajectory = data[experiment]
        values = getattr(trajectory, field)
        figure = _new_figure(6.4, 4.2)
        axes = figure.subplots()
        for row in values:
            axes.plot(probe_numbers, row, color="0.6", linewidth=0.6)
        if trajectory.trials:
            mean = [_mean(values[:, k]) for k in range(probes)]
            axes.plot(probe_numbers, mean, color="black", linewidth=2.4,
                      label="mean over trials")
        if file_name in thresholds:
            axes.axhline(thresholds[file_name], color="tab:red", linestyle="--",
                         linewidth=1.0, label=f"{thresholds[file_name]} N")
        if experiment == "proximal-distal":
            axes.axvline(switch_probe + 0.5, color="tab:red", linestyle=":",
                         linewidth=1.2, label=f"switch after probe {switch_probe}")
        axes.set_xlabel("probe")
        axes.set_ylabel(_AXIS_LABELS[field])
        axes.set_xlim(1, max(probes, 2))
        axes.set_ylim(bottom=0.0)
        axes.set_title(
            f"{title}\n"
            + _trials_note(len(trajectory.trials), failed.get(experiment, 0), radius_m),
            fontsize=10,
        )
        if axes.get_legend_handles_labels()[0]:
            axes.legend(fontsize=8)
        _save_figure(figure, out_dir / file_name)
        written.append(file_name)

    ran = [name for name in EXPERIMENTS if name in experiments]
    if ran:
        figure = _new_figure(11.0, 4.2)
        panels = figure.subplots(1, 2)
        for axes, field in zip(panels, ("net_force", "net_moment")):
            for name in ran:
                values = getattr(data[name], field)
                mean = np.array([_mean(values[:, k]) for k in range(probes)])
                spread = np.array([_std(values[:, k]) for k in range(probes)])
                note = f"{name} ({len(data[name].trials)} trials"
                note += f", {failed[name]} failed)" if failed.get(name) else ")"
                axes.plot(probe_numbers, mean, color=_COLOURS[name], linewidth=2.0,
                          label=note)
                axes.fill_between(probe_numbers, mean - spread, mean + spread,
                                  color=_COLOURS[name], alpha=0.2, linewidth=0)
            if "proximal-distal" in ran:
                axes.axvline(switch_probe + 0.5, color="0.3", linestyle=":",
                             linewidth=1.0)
            axes.set_xlabel("probe")
            axes.set_ylabel(_AXIS_LABELS[field])
            axes.set_xlim(1, max(probes, 2))
            axes.set_ylim(bottom=0.0)
            axes.legend(fontsize=8)
        panels[0].set_title("Net force, mean ± std over trials", fontsize=10)
        panels[1].set_title("Net moment, mean ± std over trials (dotted: switch)",
                            fontsize=10)
        _save_figure(figure, out_dir / "compare.png")
        written.append("compare.png")
    return written


# --- Summary and report. ---------------------------------------------------------


def build_summary(
    *,
    claims: Sequence[Mapping],
    rows: Iterable[Mapping],
    trial_rows: Iterable[Mapping],
    physics_keys: Sequence[str],
    experiments: Sequence[str],
    scenario: Mapping,
    figures: Sequence[str],
    wall_s: float | None = None,
    physics_limits: Mapping[str, str] | None = None,
) -> dict:
    """Gathers every number that report.md shows.

    Args:
        claims: from compute_claims.
        rows: probe rows of successful trials.
        trial_rows: rows of trials.csv (all trials).
        physics_keys: the physics columns of trials.csv.
        experiments: the experiments that ran.
        scenario: the run's headline settings: seed, trials, probes,
            switch_probe, cylinder_radius_m.
        figures: figure file names written.
        wall_s: the run's wall-clock time, s.
        physics_limits: words on the bound each physics check enforces, by key
            (see physics_summary).

    Returns:
        A dict of plain values (NaN kept; write_summary turns it into null).
    """
    rows = list(rows)
    trial_rows = list(trial_rows)
    probes = int(scenario["probes"])
    per_experiment = {}
    for name in EXPERIMENTS:
        if name not in experiments:
            continue
        of_experiment = [row for row in trial_rows if row["experiment"] == name]
        per_experiment[name] = {
            "trials_ok": sum(row["status"] == "ok" for row in of_experiment),
            "trials_failed": sum(row["status"] != "ok" for row in of_experiment),
            "per_probe": per_probe_stats(rows, name, probes=probes),
        }
    failed_trials = [
        {"experiment": row["experiment"], "trial": int(row["trial"]),
         "message": str(row.get("message") or "")}
        for row in trial_rows if row["status"] != "ok"
    ]
    trial_wall = [_float(row.get("wall_s")) for row in trial_rows]
    return {
        "paper": "Platt, Fagg & Grupen, Extending Fingertip Grasping to Whole Body "
                 "Grasping, ICRA 2003, section 5",
        "scenario": dict(scenario),
        "experiments_run": [name for name in EXPERIMENTS if name in experiments],
        "trials_total": len(trial_rows),
        "trials_failed": len(failed_trials),
        "failed_trials": failed_trials,
        "wall_s": wall_s,
        "trial_wall_s_total": float(np.nansum(trial_wall)) if trial_wall else 0.0,
        "claims": [dict(claim) for claim in claims],
        "physics": physics_summary(trial_rows, physics_keys, physics_limits),
        "experiments": per_experiment,
        "figures": list(figures),
    }


def _plain(value):
    """JSON-ready copy: numpy scalars to Python, NaN and infinities to null."""
    if isinstance(value, Mapping):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(item) for item in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def write_summary(path: str | os.PathLike, summary: Mapping) -> None:
    """Writes summary.json (strict JSON: NaN becomes null)."""
    text = json.dumps(_plain(summary), indent=2, allow_nan=False) + "\n"
    atomic_write_text(path, text)


_UNITS_NOTE = (
    "All values are SI: each contact applies a unit force along its sensed "
    "normal, so net force is in N and net moment in N·m. The paper's figures "
    "label the moment N·m and report an average of about 4 for the palmar "
    "controller, which is impossible with unit forces and lever arms under "
    "0.1 m (a moment of at most a few tenths of a N·m). The Robonaut models are "
    "in inches, so the label is probably N·in (4 N·in is about 0.1 N·m). We "
    "therefore compare shapes and ratios (thumb-fingers' moment about half "
    "palmar's), not absolute moments."
)


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _holds_text(holds: bool | None) -> str:
    return {True: "yes", False: "**no**", None: "not run"}[holds]


def render_report(summary: Mapping, *, scenario_yaml: str) -> str:
    """Renders report.md from a summary (see build_summary).

    Args:
        summary: from build_summary.
        scenario_yaml: the scenario that ran, as YAML.

    Returns:
        The markdown text.
    """
    scenario = summary["scenario"]
    lines = [
        "# Whole-body grasping experiments: results",
        "",
        f"Reproduces {summary['paper']} on Drake.",
        "",
        f"- experiments: {', '.join(summary['experiments_run']) or 'none'}",
        f"- {scenario.get('trials')} trials x {scenario.get('probes')} probes per "
        f"experiment; proximal-distal switches after probe "
        f"{scenario.get('switch_probe')}",
        f"- seed {scenario.get('seed')}; cylinder radius "
        f"{_num(scenario.get('cylinder_radius_m'))} m",
        f"- trials: {summary['trials_total']}, failed: {summary['trials_failed']}",
    ]
    if summary.get("wall_s") is not None:
        lines.append(f"- wall time {summary['wall_s']:.1f} s (trials' own: "
                     f"{summary['trial_wall_s_total']:.1f} s)")
    lines += [
        "",
        "## The paper's claims against this run",
        "",
        "| claim | paper's words | paper reports | measured | holds |",
        "|---|---|---|---|---|",
    ]
    for claim in summary["claims"]:
        lines.append(
            f"| {claim['id']} ({claim['experiment']}) | {_cell(claim['statement'])} | "
            f"{_cell(claim['paper'])} | {_cell(claim['measured'])} | "
            f"{_holds_text(claim['holds'])} |"
        )
    lines += ["", "How each claim is tested:", ""]
    for claim in summary["claims"]:
        lines.append(f"- {claim['id']}: {claim['rule']}.")
    lines += [
        "",
        "Only successful trials enter the claims and figures.",
        "",
        "## Units",
        "",
        _UNITS_NOTE,
        "",
        "## Failed trials",
        "",
    ]
    if summary["failed_trials"]:
        lines += [
            f"{summary['trials_failed']} of {summary['trials_total']} trials failed "
            "(left out of claims and figures):",
            "",
            "| experiment | trial | message |",
            "|---|---|---|",
        ]
        for entry in summary["failed_trials"]:
            lines.append(f"| {entry['experiment']} | {entry['trial']} | "
                         f"{_cell(entry['message'])} |")
    else:
        lines.append("None.")
    lines += ["", "## Physics sanity", ""]
    if summary["physics"]:
        lines += [
            "Each trial records these checks (per trial in trials.csv); the table "
            "aggregates them over all trials that report each (max_* by maximum, "
            "min_* by minimum, counts summed; failed trials included).",
            "",
            "| check | what it measures | limit | aggregate | value | trials | "
            "trials non-zero | worst trial |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for entry in summary["physics"]:
            lines.append(
                f"| {entry['key']} | {_cell(entry.get('description') or '-')} | "
                f"{_cell(entry.get('limit') or '-')} | {entry['aggregate']} | "
                f"{_num(entry['value'], 4)} | {entry['n_trials']} | "
                f"{entry.get('n_nonzero', '-')} | {entry['worst_trial'] or '-'} |"
            )
    else:
        lines.append("No physics checks were reported.")
    lines += ["", "## A thumb-fingers trial that never gets net force below 2 N (C4)", ""]
    stuck = next((claim for claim in summary["claims"] if claim["id"] == "C4"), None)
    if stuck is None or stuck["holds"] is None:
        lines.append("thumb-fingers did not run.")
    elif "example_trial" in stuck:
        lines.append(
            f"Trial {stuck['example_trial']}, probe {stuck['example_probe']}: net force "
            f"{_num(stuck['example_final_net_force'])} N, net moment "
            f"{_num(stuck['example_final_net_moment'])} N·m, contacts: "
            f"`{stuck['example_final_contacts'] or '(none)'}`."
        )
    else:
        lines.append("No thumb-fingers trial stayed at or above 2 N.")
    lines += ["", "## Figures", ""]
    captions = {
        "fig3a.png": "Fig. 3a: net force vs probe, palmar",
        "fig3b.png": "Fig. 3b: net moment vs probe, palmar then thumb-fingers",
        "fig4a.png": "Fig. 4a: net force vs probe, thumb-fingers",
        "fig4b.png": "Fig. 4b: net moment vs probe, thumb-fingers",
        "compare.png": "The three experiments, mean ± std",
    }
    if summary["figures"]:
        for file_name in summary["figures"]:
            lines.append(f"- [{captions.get(file_name, file_name)}]({file_name})")
        lines.append("")
        for file_name in summary["figures"]:
            lines.append(f"![{captions.get(file_name, file_name)}]({file_name})")
    else:
        lines.append("None.")
    lines += [
        "",
        "## Scenario",
        "",
        "The scenario that ran (also in scenario.yaml):",
        "",
        "```yaml",
        scenario_yaml.rstrip("\n"),
        "```",
        "",
    ]
    return "\n".join(lines)


def write_report(path: str | os.PathLike, *, summary: Mapping, scenario_yaml: str) -> None:
    """Writes report.md (see render_report) atomically."""
    atomic_write_text(path, render_report(summary, scenario_yaml=scenario_yaml))
