"""The paper's claims (section 5), one registry: each claim's words, rule,
thresholds and test.

`CLAIMS` holds C1..C6 in order; each is a `Claim` whose `test` is a function
of the run's trajectories. `compute_claims` tests them all on the probe rows
of a run's successful trials; report.md and summary.json show what it
returns, and `describe_claims` (also `python -m
drake_wbgrasp.experiments.claims`) prints the registry for the docs. No drake
is needed.

"Probe 20" of the paper is read as the run's switch probe (20 of 40 in the
paper), so that shorter runs keep the paper's proportions; "the last probe"
is the run's last. Means are over the trials that have the probe.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np

from drake_wbgrasp.experiments.analysis import (
    Trajectories,
    finite,
    nan_mean,
    nan_median,
    paired_t,
    trajectories,
)
from drake_wbgrasp.experiments.analysis import format_number as _num
from drake_wbgrasp.scenario.names import EXPERIMENTS

# The paper's probe count and switch probe (section 5: "40 trials composed of
# 40 tactile probes each"; 5.3: "the proximal controller for the first 20
# probes"). Only used to word the claims.
PAPER_PROBES = 40
PAPER_SWITCH_PROBE = 20

# --- Thresholds: each restates the paper's words as a number. ---------------

# 5.1 "By the twentieth probe, the net force for all trials but one has fallen
# below 1.5 Newtons."
FORCE_CONVERGED_N = 1.5
# 5.1 "all trials but one" (of 40): the share of trials that must converge.
FORCE_CONVERGED_FRACTION = 39 / 40
# 5.1 "the palmar opposition space does not significantly reduce net moment":
# a relative reduction of the mean moment below this is not significant...
MOMENT_REDUCTION_NOT_SIGNIFICANT = 0.25
# ... nor is one whose paired t statistic is below this in magnitude (about the
# two-sided 5 % critical value of Student's t for 40 pairs).
PAIRED_T_SIGNIFICANT = 2.0
# 5.2 "The average net moment converges to a value less than two ... the
# palmar (proximal) controller that remains at an average value of four":
# thumb-fingers' final mean moment at most 2/4 of palmar's.
DISTAL_TO_PALMAR_MOMENT_RATIO = 0.5
# 5.2 "several trajectories for which net force never falls below two Newtons".
STUCK_FORCE_N = 2.0
# 5.2 "several" such trajectories: at least two.
STUCK_TRIALS_SEVERAL = 2
# 5.3 "a similar effect on net force as that shown for the proximal controller
# alone": final mean force at most 25 % above palmar's.
SIMILAR_FORCE_TOLERANCE = 0.25
# 5.3 "the distal controller immediately drives net moment lower": final mean
# moment below 0.75 of the mean at the switch.
MOMENT_DROP_AFTER_SWITCH_RATIO = 0.75


@dataclasses.dataclass(frozen=True)
class Run:
    """What a claim's test reads: one run's trajectories.

    Attributes:
        data: experiment -> its Trajectories (no trials if it did not run).
        probes: probes per trial; the last probe.
        switch_probe: the switch probe, read as the paper's probe 20.
    """

    data: Mapping[str, Trajectories]
    probes: int
    switch_probe: int

    def ran(self, experiment: str) -> bool:
        """Whether the experiment has successful trials."""
        return bool(self.data[experiment].trials)


@dataclasses.dataclass(frozen=True)
class Claim:
    """One claim of the paper and how this project tests it.

    Attributes:
        id: "C1".."C6".
        experiment: the experiment it is about.
        statement: the paper's words, short.
        paper: what the paper reports.
        thresholds: the numbers the test uses, by name.
        needs: the experiments that must have run for it to be tested.
        names: the experiments named when it is not run.
        rule: (probes, switch probe) -> how it is tested, in words.
        test: Run -> its value fields, with "measured" (a sentence with
            numbers) and "holds" (True, False, or None when an experiment it
            uses did not run).
    """

    id: str
    experiment: str
    statement: str
    paper: str
    thresholds: Mapping[str, float]
    needs: tuple[str, ...]
    names: tuple[str, ...]
    rule: Callable[[int, int], str]
    test: Callable[[Run], dict]


#: The registry: claim id -> Claim, in the paper's order.
CLAIMS: dict[str, Claim] = {}


def claim(claim_id: str, *, experiment: str, statement: str, paper: str,
          thresholds: Mapping[str, float], rule: Callable[[int, int], str],
          needs: Sequence[str], names: Sequence[str] | None = None):
    """Registers the decorated function as the test of a claim."""

    def register(test: Callable[[Run], dict]) -> Callable[[Run], dict]:
        CLAIMS[claim_id] = Claim(
            id=claim_id, experiment=experiment, statement=statement, paper=paper,
            thresholds=dict(thresholds), needs=tuple(needs),
            names=tuple(names if names is not None else needs), rule=rule, test=test)
        return test

    return register


def verdict_word(holds: bool | None) -> str:
    """A claim's verdict as the commands print it and sweep.csv writes it."""
    return {True: "holds", False: "fails", None: "n/a"}[holds]


def _all_hold(*parts: bool | None) -> bool | None:
    """Three-valued AND: False if any part fails, else None if any is unknown."""
    if any(part is False for part in parts):
        return False
    if any(part is None for part in parts):
        return None
    return True


@claim(
    "C1", experiment="palmar",
    statement="By the twentieth probe, the net force for all trials but one has fallen "
    "below 1.5 Newtons.",
    paper="39 of 40 trials below 1.5 N by probe 20 (Fig. 3a)",
    thresholds={"FORCE_CONVERGED_N": FORCE_CONVERGED_N,
                "FORCE_CONVERGED_FRACTION": FORCE_CONVERGED_FRACTION},
    rule=lambda probes, switch_probe: (
        f"fraction of palmar trials with net force < {FORCE_CONVERGED_N} N at probe "
        f"{switch_probe} (the switch probe, the paper's probe {PAPER_SWITCH_PROBE}) "
        f">= {FORCE_CONVERGED_FRACTION:.4g} (39/40)"),
    needs=("palmar",))
def palmar_force_converges(run: Run) -> dict:
    """C1: palmar net force below 1.5 N by probe 20 in all trials but one."""
    palmar, probe = run.data["palmar"], run.switch_probe
    force = palmar.at("net_force", probe)
    n_below = int(np.count_nonzero(finite(force) < FORCE_CONVERGED_N))
    n_trials = len(palmar.trials)
    fraction = n_below / n_trials
    return {
        "probe": probe, "threshold_n": FORCE_CONVERGED_N, "n_trials": n_trials,
        "n_below": n_below, "fraction": fraction,
        "not_below_trials": [trial for trial, value in zip(palmar.trials, force)
                             if not value < FORCE_CONVERGED_N],
        "measured": f"{n_below} of {n_trials} trials ({fraction:.1%}) below "
                    f"{FORCE_CONVERGED_N} N at probe {probe}",
        "holds": bool(fraction >= FORCE_CONVERGED_FRACTION),
    }


@claim(
    "C2", experiment="palmar",
    statement="The palmar opposition space does not significantly reduce net moment.",
    paper="moment not significantly reduced over probes 1-20, average about 4 "
    "(labelled N·m) (Fig. 3b)",
    thresholds={"MOMENT_REDUCTION_NOT_SIGNIFICANT": MOMENT_REDUCTION_NOT_SIGNIFICANT,
                "PAIRED_T_SIGNIFICANT": PAIRED_T_SIGNIFICANT},
    rule=lambda probes, switch_probe: (
        f"palmar mean net moment at probe {switch_probe} vs probe 1: holds if the "
        f"relative reduction is < {MOMENT_REDUCTION_NOT_SIGNIFICANT:.0%} or the "
        f"paired t statistic of (probe 1 - probe {switch_probe}) over trials, "
        f"computed with numpy, has |t| < {PAIRED_T_SIGNIFICANT}"),
    needs=("palmar",))
def palmar_moment_not_reduced(run: Run) -> dict:
    """C2: palmar does not significantly reduce net moment."""
    palmar, probe = run.data["palmar"], run.switch_probe
    first, at_switch = palmar.at("net_moment", 1), palmar.at("net_moment", probe)
    mean_first, mean_switch = nan_mean(first), nan_mean(at_switch)
    reduction = (mean_first - mean_switch) / mean_first if mean_first > 0.0 else math.nan
    t_statistic, n_pairs = paired_t(first, at_switch)
    return {
        "probe_first": 1, "probe_switch": probe, "mean_moment_first": mean_first,
        "mean_moment_switch": mean_switch, "relative_reduction": reduction,
        "paired_t": t_statistic, "n_pairs": n_pairs,
        "measured": f"mean {_num(mean_first)} -> {_num(mean_switch)} N·m from probe 1 to "
                    f"{probe} (reduction {_num(100 * reduction, 2)} %), paired "
                    f"t = {_num(t_statistic)} (n = {n_pairs})",
        "holds": (bool(reduction < MOMENT_REDUCTION_NOT_SIGNIFICANT)
                  or bool(abs(t_statistic) < PAIRED_T_SIGNIFICANT)),
    }


@claim(
    "C3", experiment="thumb-fingers",
    statement="The average net moment converges to a value less than two Newton-Meters "
    "... the palmar controller remains at an average value of four.",
    paper="final mean moment < 2 vs about 4 for palmar (labelled N·m; ratio 0.5) "
    "(Fig. 4b)",
    thresholds={"DISTAL_TO_PALMAR_MOMENT_RATIO": DISTAL_TO_PALMAR_MOMENT_RATIO},
    rule=lambda probes, switch_probe: (
        f"thumb-fingers mean net moment at probe {probes} <= "
        f"{DISTAL_TO_PALMAR_MOMENT_RATIO} x palmar's mean at probe {probes}"),
    needs=("thumb-fingers", "palmar"))
def distal_moment_half_of_palmar(run: Run) -> dict:
    """C3: thumb-fingers ends with about half palmar's moment."""
    last = run.probes
    distal_final = nan_mean(run.data["thumb-fingers"].at("net_moment", last))
    palmar_final = nan_mean(run.data["palmar"].at("net_moment", last))
    ratio = distal_final / palmar_final if palmar_final > 0.0 else math.nan
    return {
        "probe": last, "thumb_fingers_final_moment_mean": distal_final,
        "palmar_final_moment_mean": palmar_final, "ratio": ratio,
        "measured": f"final mean moment {_num(distal_final)} N·m vs palmar "
                    f"{_num(palmar_final)} N·m (ratio {_num(ratio)})",
        "holds": bool(distal_final <= DISTAL_TO_PALMAR_MOMENT_RATIO * palmar_final),
    }


@claim(
    "C4", experiment="thumb-fingers",
    statement="There are several trajectories for which net force never falls below "
    "two Newtons.",
    paper="several of 40 trials never below 2 N (stuck in minima like Fig. 1b) "
    "(Fig. 4a)",
    thresholds={"STUCK_FORCE_N": STUCK_FORCE_N, "STUCK_TRIALS_SEVERAL": STUCK_TRIALS_SEVERAL},
    rule=lambda probes, switch_probe: (
        f"count the thumb-fingers trials whose net force stays >= {STUCK_FORCE_N} N "
        f"at every probe; holds if there are at least {STUCK_TRIALS_SEVERAL} "
        f"(\"several\")"),
    needs=("thumb-fingers",))
def distal_trials_stuck(run: Run) -> dict:
    """C4: several thumb-fingers trials never get net force below 2 N."""
    distal = run.data["thumb-fingers"]
    lowest = np.array([finite(row).min() if finite(row).size else math.nan
                       for row in distal.net_force])
    stuck = [trial for trial, value in zip(distal.trials, lowest) if value >= STUCK_FORCE_N]
    fields = {"threshold_n": STUCK_FORCE_N, "n_trials": len(distal.trials),
              "n_stuck": len(stuck), "stuck_trials": stuck}
    if stuck:
        i = distal.trials.index(stuck[0])
        known = np.flatnonzero(~np.isnan(distal.net_force[i]))
        final = int(known[-1]) if known.size else run.probes - 1
        fields.update(example_trial=stuck[0], example_probe=final + 1,
                      example_final_net_force=float(distal.net_force[i, final]),
                      example_final_net_moment=float(distal.net_moment[i, final]),
                      example_final_contacts=distal.contacts[i][final])
    named = ", ".join(str(trial) for trial in stuck) if stuck else "none"
    fields["measured"] = (f"{len(stuck)} of {len(distal.trials)} trials never below "
                          f"{STUCK_FORCE_N} N (trials: {named})")
    fields["holds"] = len(stuck) >= STUCK_TRIALS_SEVERAL
    return fields


@claim(
    "C5", experiment="proximal-distal",
    statement="The combination has a similar effect on net force as the proximal "
    "controller alone; the distal controller immediately drives net moment lower.",
    paper="force like palmar alone (not shown); clear drop of moment right after the "
    "switch at probe 20 (Fig. 3b)",
    thresholds={"SIMILAR_FORCE_TOLERANCE": SIMILAR_FORCE_TOLERANCE,
                "MOMENT_DROP_AFTER_SWITCH_RATIO": MOMENT_DROP_AFTER_SWITCH_RATIO},
    rule=lambda probes, switch_probe: (
        f"(a) proximal-distal final mean net force <= "
        f"{1 + SIMILAR_FORCE_TOLERANCE:g} x palmar's (within "
        f"{SIMILAR_FORCE_TOLERANCE:.0%} or lower) and (b) its mean net moment at "
        f"probe {probes} < {MOMENT_DROP_AFTER_SWITCH_RATIO} x its mean at probe "
        f"{switch_probe}"),
    needs=("proximal-distal",), names=("proximal-distal", "palmar"))
def combined_force_and_moment_drop(run: Run) -> dict:
    """C5: proximal-distal: force like palmar alone, moment drops after the switch."""
    combined, last, switch = run.data["proximal-distal"], run.probes, run.switch_probe
    force_final = nan_mean(combined.at("net_force", last))
    moment_switch = nan_mean(combined.at("net_moment", switch))
    moment_final = nan_mean(combined.at("net_moment", last))
    moment_after = (nan_mean(combined.at("net_moment", switch + 1))
                    if switch < last else math.nan)
    moment_ratio = moment_final / moment_switch if moment_switch > 0.0 else math.nan
    holds_moment = bool(moment_final < MOMENT_DROP_AFTER_SWITCH_RATIO * moment_switch)
    fields = {"final_force_mean": force_final, "moment_at_switch_mean": moment_switch,
              "moment_after_switch_mean": moment_after, "final_moment_mean": moment_final,
              "moment_ratio": moment_ratio, "holds_moment": holds_moment}
    if run.ran("palmar"):
        palmar_force = nan_mean(run.data["palmar"].at("net_force", last))
        force_ratio = force_final / palmar_force if palmar_force > 0.0 else math.nan
        holds_force = bool(force_final <= (1 + SIMILAR_FORCE_TOLERANCE) * palmar_force)
        force_text = (f"(a) final mean force {_num(force_final)} N vs palmar "
                      f"{_num(palmar_force)} N (ratio {_num(force_ratio)})")
    else:
        palmar_force = force_ratio = math.nan
        holds_force = None
        force_text = f"(a) final mean force {_num(force_final)} N; palmar not run"
    fields.update(palmar_final_force_mean=palmar_force, force_ratio=force_ratio,
                  holds_force=holds_force)
    fields["measured"] = (
        f"{force_text}; (b) mean moment {_num(moment_switch)} N·m at probe "
        f"{switch}, {_num(moment_after)} at probe {switch + 1}, "
        f"{_num(moment_final)} at probe {last} (ratio {_num(moment_ratio)})")
    fields["holds"] = _all_hold(holds_force, holds_moment)
    return fields


def _success_share(data: Trajectories, *, probes: int, moment_limit: float) -> float:
    """Share of trials ending with force < FORCE_CONVERGED_N and moment < limit."""
    if not data.trials or math.isnan(moment_limit):
        return math.nan
    force, moment = data.at("net_force", probes), data.at("net_moment", probes)
    succeeded = (force < FORCE_CONVERGED_N) & (moment < moment_limit)
    return float(np.count_nonzero(succeeded)) / len(data.trials)


@claim(
    "C6", experiment="proximal-distal",
    statement="Combining the proximal and distal controllers is better than using "
    "either controller on its own.",
    paper="better than either alone (§5.3)",
    thresholds={"FORCE_CONVERGED_N": FORCE_CONVERGED_N},
    rule=lambda probes, switch_probe: (
        f"proximal-distal final mean force <= thumb-fingers' and final mean moment "
        f"<= palmar's (at probe {probes}). Also reported, not tested: the share of "
        f"each experiment's trials ending with net force < {FORCE_CONVERGED_N} N "
        f"and net moment below the median final moment of palmar"),
    needs=("proximal-distal",), names=("proximal-distal", "thumb-fingers", "palmar"))
def combined_better_than_either(run: Run) -> dict:
    """C6: proximal-distal better than either alone."""
    last, data = run.probes, run.data
    force_final = nan_mean(data["proximal-distal"].at("net_force", last))
    moment_final = nan_mean(data["proximal-distal"].at("net_moment", last))
    distal_ran, palmar_ran = run.ran("thumb-fingers"), run.ran("palmar")
    distal_force = nan_mean(data["thumb-fingers"].at("net_force", last)) \
        if distal_ran else math.nan
    palmar_moment = nan_mean(data["palmar"].at("net_moment", last)) \
        if palmar_ran else math.nan
    palmar_median = nan_median(data["palmar"].at("net_moment", last)) \
        if palmar_ran else math.nan
    holds_force = bool(force_final <= distal_force) if distal_ran else None
    holds_moment = bool(moment_final <= palmar_moment) if palmar_ran else None
    shares = {name: _success_share(data[name], probes=last, moment_limit=palmar_median)
              for name in EXPERIMENTS}
    return {
        "final_force_mean": force_final, "thumb_fingers_final_force_mean": distal_force,
        "final_moment_mean": moment_final, "palmar_final_moment_mean": palmar_moment,
        "palmar_final_moment_median": palmar_median, "success_share": shares,
        "holds_force": holds_force, "holds_moment": holds_moment,
        "measured": (
            f"final mean force {_num(force_final)} N vs thumb-fingers "
            f"{_num(distal_force)} N; final mean moment {_num(moment_final)} N·m vs "
            f"palmar {_num(palmar_moment)} N·m; trials ending with force < "
            f"{FORCE_CONVERGED_N} N and moment < {_num(palmar_median)} N·m: "
            + ", ".join(f"{name} {_num(100 * shares[name], 3)} %" for name in EXPERIMENTS)),
        "holds": _all_hold(holds_force, holds_moment),
    }


def compute_claims(rows: Iterable[Mapping], *, probes: int, switch_probe: int) -> list[dict]:
    """Tests the paper's claims (every Claim of CLAIMS) on the probe rows of
    successful trials.

    Args:
        rows: probe rows of the trials to analyse (failed trials left out).
        probes: probes per trial.
        switch_probe: the last palmar probe of proximal-distal; also "probe 20".

    Returns:
        Claims C1..C6, each a dict with id, experiment, statement (the paper's
        words, short), paper (what the paper reports), rule (how it is tested),
        measured (a sentence with numbers), holds (True, False, or None when an
        experiment it needs did not run), and its test's value fields.

    Raises:
        ValueError: if probes < 1 or switch_probe is not in 1..probes.
    """
    if probes < 1 or not 1 <= switch_probe <= probes:
        raise ValueError(f"switch_probe: {switch_probe}: a whole number in 1..{probes}")
    rows = list(rows)
    run = Run(data={name: trajectories(rows, name, probes=probes) for name in EXPERIMENTS},
              probes=probes, switch_probe=switch_probe)
    results = []
    for entry in CLAIMS.values():
        result = {"id": entry.id, "experiment": entry.experiment,
                  "statement": entry.statement, "paper": entry.paper,
                  "rule": entry.rule(probes, switch_probe), "measured": "", "holds": None}
        if all(run.ran(name) for name in entry.needs):
            result.update(entry.test(run))
        else:
            missing = [name for name in entry.names if not run.ran(name)]
            result["measured"] = "not run (no successful trials): " + ", ".join(missing)
        results.append(result)
    return results


def describe_claims(probes: int = PAPER_PROBES,
                    switch_probe: int = PAPER_SWITCH_PROBE) -> str:
    """The registry as markdown: each claim's words, what the paper reports,
    the rule (worded for `probes` and `switch_probe`) and its thresholds."""
    lines = ["| claim | experiment | the paper's words | the paper reports | rule | "
             "thresholds |", "|---|---|---|---|---|---|"]
    for entry in CLAIMS.values():
        thresholds = ", ".join(f"{name} = {value:g}"
                               for name, value in entry.thresholds.items())
        lines.append(f"| {entry.id} | {entry.experiment} | {entry.statement} | "
                     f"{entry.paper} | {entry.rule(probes, switch_probe)} | {thresholds} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(describe_claims(), end="")
