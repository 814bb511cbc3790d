"""How the search behaved and whether its grasps hold: report.md's sections
"How the search behaved" and "Does the grasp hold?", and their figure.

Pure functions over probes.csv and trials.csv rows (no drake). The search's
numbers come from the probe columns the controller logs (complete, attempts,
decision, step_scale, step_length, moment_share; docs/method.md),
the grasps' from trials.csv's outcome columns (drake_wbgrasp.trial.outcome).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from drake_wbgrasp.experiments.analysis import format_number, to_float
from drake_wbgrasp.scenario.names import EXPERIMENTS

#: The sawtooth measure skips the first probes, which descend from the start.
SAWTOOTH_FROM_PROBE = 10
#: The designated contacts of thumb-fingers whose touch the report counts.
FINGERTIPS = ("index_distal", "middle_distal", "ring_distal", "little_distal",
              "thumb_distal")
#: A direction holds all six directions of the hold test.
ALL_DIRECTIONS = 6


def _median(values) -> float:
    values = [v for v in values if math.isfinite(v)]
    return float(np.median(values)) if values else math.nan


def _mean(values) -> float:
    values = [v for v in values if math.isfinite(v)]
    return float(np.mean(values)) if values else math.nan


def _share(flags) -> float:
    flags = list(flags)
    return float(np.mean(flags)) if flags else math.nan


def _by_trial(rows: Iterable[Mapping], experiment: str) -> list[list[Mapping]]:
    trials: dict[int, list[Mapping]] = {}
    for row in rows:
        if row["experiment"] == experiment:
            trials.setdefault(int(row["trial"]), []).append(row)
    return [sorted(v, key=lambda r: int(r["probe"])) for _, v in sorted(trials.items())]


def _touching(row: Mapping, regions: frozenset | None) -> frozenset:
    """The probe's regions in touch (its `contacts`), within `regions` if given."""
    touching = frozenset(str(row.get("contacts", "")).split(";")) - {""}
    return touching if regions is None else touching & regions


def search_summary(rows: Iterable[Mapping], experiment: str,
                   metric_regions: Sequence[str] | None = None) -> dict:
    """The search's behaviour in one experiment, over its successful trials'
    probes: share of complete probes, re-acquisitions, decisions, the moment
    law's share of the step (steps from the probe only), the mean change of
    net force between successive probes after SAWTOOTH_FROM_PROBE (the jump)
    and how much of it comes from pairs whose set of touching regions of the
    net force (`metric_regions`; all regions if None) changed, and how often
    each fingertip touched in the thumb-fingers space's probes."""
    trials = _by_trial(rows, experiment)
    probes = [row for trial in trials for row in trial]
    steps = [row for row in probes if row.get("decision") == "step"
             and to_float(row.get("step_length")) > 0.0]
    regions = None if metric_regions is None else frozenset(metric_regions)
    pairs = [(abs(to_float(b["net_force"]) - to_float(a["net_force"])),
              _touching(a, regions) != _touching(b, regions))
             for trial in trials for a, b in itertools.pairwise(trial)
             if int(b["probe"]) > SAWTOOTH_FROM_PROBE]
    pairs = [(jump, differs) for jump, differs in pairs if math.isfinite(jump)]
    jumps = [jump for jump, _ in pairs]
    changed = [jump for jump, differs in pairs if differs]
    distal = [row for row in probes if row.get("opposition_space") == "thumb_fingers"]
    return {
        "probes": len(probes),
        "complete_share": _share(to_float(r.get("complete", 1)) != 0.0 for r in probes),
        "reacquisitions_per_probe": _mean(to_float(r.get("attempts", 0)) for r in probes),
        "backtrack_share": _share(r.get("decision") == "backtrack" for r in probes),
        "moment_share_median": _median(to_float(r.get("moment_share")) for r in steps),
        "step_length_median_m": _median(to_float(r.get("step_length")) for r in steps),
        "net_force_jump_mean": _mean(jumps),
        # A unit force that comes or goes changes the net force's magnitude
        # by up to 1 N; with the same regions in touch only the contacts'
        # normals and places change it (docs/method.md, "The jump and its
        # floor").
        "contact_set_changed_share": len(changed) / len(pairs) if pairs else math.nan,
        "jump_share_from_changed_sets": (
            sum(changed) / sum(jumps) if sum(jumps) > 0 else math.nan),
        "jump_mean_same_set": _mean(jump for jump, differs in pairs if not differs),
        "fingertip_touch_share": {
            tip: _share(tip in _touching(r, None) for r in distal)
            for tip in FINGERTIPS} if distal else {},
    }


def _segments(trial: Sequence[Mapping]) -> list[tuple[str, list[Mapping]]]:
    """A trial's probes cut where the active opposition space changes:
    (space, probes) in order (proximal-distal has two)."""
    return [(space, list(group)) for space, group in
            itertools.groupby(trial, key=lambda row: row.get("opposition_space", ""))]


def error_summary(rows: Iterable[Mapping], experiment: str) -> dict:
    """Whether the search lowers its own error, per active space of one
    experiment (proximal-distal: its palmar stage, then its thumb-fingers
    stage), over its successful trials: the active space's error (probes.csv
    `error`, eps = f'f + m'm / L^2) of each trial's first, best (least) and
    last complete probe in that space, their medians over the trials, the
    median relative reduction first -> best and first -> last, and the share
    of trials whose last error is below their first. Incomplete probes are
    left out: with a virtual finger missing, the error is not a grasp's."""
    per_space: dict[str, list[tuple[float, float, float]]] = {}
    for trial in _by_trial(rows, experiment):
        for space, probes in _segments(trial):
            errors = [to_float(r.get("error")) for r in probes
                      if to_float(r.get("complete", 1)) != 0.0]
            errors = [e for e in errors if math.isfinite(e)]
            if errors:
                per_space.setdefault(space, []).append((errors[0], min(errors), errors[-1]))
    summary = {}
    for space, triples in per_space.items():
        first, best, last = (np.array(v) for v in zip(*triples, strict=True))
        with np.errstate(divide="ignore", invalid="ignore"):
            to_best, to_last = (first - best) / first, (first - last) / first
        summary[space] = {
            "trials": len(triples),
            "error_first_median": _median(first), "error_best_median": _median(best),
            "error_last_median": _median(last),
            "reduction_to_best_median": _median(to_best),
            "reduction_to_last_median": _median(to_last),
            "fell_share": _share(last < first),
        }
    return summary


def outcome_summary(trial_rows: Iterable[Mapping], experiment: str) -> dict:
    """The successful trials' best and last grasps, their quality, and the
    hold test's results when it ran (trials.csv's outcome columns)."""
    ok = [row for row in trial_rows if row["experiment"] == experiment
          and row["status"] == "ok"]

    def col(key):
        return [to_float(row.get(key)) for row in ok]

    summary = {
        "trials": len(ok),
        "best_net_force_mean": _mean(col("best_net_force")),
        "last_net_force_mean": _mean(col("last_net_force")),
        "best_net_moment_mean": _mean(col("best_net_moment")),
        "last_net_moment_mean": _mean(col("last_net_moment")),
        "force_closure_share": _share(v == 1 for v in col("force_closure") if math.isfinite(v)),
        "force_closure_true_share": _share(
            v == 1 for v in col("force_closure_true") if math.isfinite(v)),
        "epsilon_l1_median": _median(col("epsilon_l1")),
        "epsilon_linf_median": _median(col("epsilon_linf")),
        "epsilon_l1_true_median": _median(col("epsilon_l1_true")),
        "epsilon_linf_true_median": _median(col("epsilon_linf_true")),
        "sensing_position_error_median_m": _median(col("sensing_position_error_m")),
        "sensing_normal_error_median_deg": _median(col("sensing_normal_error_deg")),
    }
    held = [v for v in col("hold_directions") if math.isfinite(v)]
    summary["hold_test_trials"] = len(held)
    if held:
        summary.update(
            holds_all_share=_share(v >= ALL_DIRECTIONS for v in held),
            hold_directions_median=_median(held),
            slip_force_min_median_n=_median(col("max_hold_force_min_n")),
            slip_force_median_median_n=_median(col("max_hold_force_median_n")),
            hold_failed=sum(row.get("hold_status") not in ("", "ok", None) for row in ok))
    return summary


#: The final grasp's measures whose rank correlation with the hold test's
#: least slip force the report gives: the paper's (net force and moment of
#: the last probe) and the grasp-quality ones (sensed).
HOLD_PREDICTORS = (("last_net_force", "final net force"),
                   ("last_net_moment", "final net moment"),
                   ("epsilon_l1", "eps L1 (sensed)"),
                   ("epsilon_linf", "eps Linf (sensed)"))


#: The key of `hold_predictors` for all experiments together.
POOLED = "all"


def _rank_correlations(rows: Sequence[Mapping]) -> dict:
    """{column: {"rho", "n"}} of HOLD_PREDICTORS against the least slip force
    over `rows`; rho is NaN with fewer than 3 trials or a constant column."""
    from scipy.stats import spearmanr

    result = {}
    for key, _ in HOLD_PREDICTORS:
        pairs = [(to_float(row.get(key)), to_float(row.get("max_hold_force_min_n")))
                 for row in rows]
        pairs = [(x, y) for x, y in pairs if math.isfinite(x) and math.isfinite(y)]
        rho = math.nan
        if len(pairs) >= 3 and len({x for x, _ in pairs}) > 1 and len({y for _, y in pairs}) > 1:
            rho = float(spearmanr(*zip(*pairs, strict=True)).statistic)
        result[key] = {"rho": rho, "n": len(pairs)}
    return result


def hold_predictors(trial_rows: Iterable[Mapping], experiments: Sequence[str]) -> dict:
    """How well each measure of HOLD_PREDICTORS predicts holding: Spearman's
    rank correlation with the least slip force (`max_hold_force_min_n`) over
    the successful trials whose hold test succeeded, for all the experiments
    that ran together (POOLED) and for each. {POOLED or experiment: {column:
    {"rho", "n"}}}; {} if no hold test ran."""
    ok = [row for row in trial_rows if row["experiment"] in experiments
          and row["status"] == "ok" and row.get("hold_status") == "ok"]
    if not ok:
        return {}
    groups = {POOLED: ok}
    groups.update({name: [row for row in ok if row["experiment"] == name]
                   for name in experiments})
    return {name: _rank_correlations(rows) for name, rows in groups.items()}


def summaries(rows: Sequence[Mapping], trial_rows: Sequence[Mapping],
              experiments: Sequence[str], metric_regions: Sequence[str] | None = None) -> dict:
    """{"search": {experiment: search_summary}, "errors": {experiment:
    error_summary}, "grasps": {experiment: outcome_summary},
    "hold_predictors": hold_predictors} for the experiments that ran."""
    ran = [name for name in EXPERIMENTS if name in experiments]
    return {"search": {name: search_summary(rows, name, metric_regions) for name in ran},
            "errors": {name: error_summary(rows, name) for name in ran},
            "grasps": {name: outcome_summary(trial_rows, name) for name in ran},
            "hold_predictors": hold_predictors(trial_rows, ran)}


def _n(value, digits: int = 3) -> str:
    return format_number(value, digits)


def _times(value, factor: float):
    """value * factor, None (a NaN read back from summary.json) kept."""
    return None if value is None else value * factor


def search_lines(summary: Mapping) -> list[str]:
    """report.md's "How the search behaved"."""
    lines = ["", "## How the search behaved", "",
             "Per experiment, over the successful trials' probes (docs/method.md). A "
             "probe is complete when every virtual finger of the active space had a "
             "member in touch; an incomplete one is let go and closed again, up to "
             "`controller.max_reacquire` times, then logged with `complete` 0. The "
             "claims and figures use every logged probe as sensed, incomplete ones "
             "included. The step is normalised on purpose (its longest displacement "
             "is `controller.step_size` times the search's step scale: no cap). "
             "The moment share is over the steps taken from a probe (not "
             "backtracks). The jump is the mean |change of net force| between "
             f"successive probes after probe {SAWTOOTH_FROM_PROBE}; \"set changed\" is "
             "the share of those pairs whose set of touching regions of the net force "
             "changed, and the share of the jump they carry (a unit force that comes "
             "or goes; docs/method.md, \"The jump and its floor\").", "",
             "| experiment | probes | complete | re-acquisitions / probe | backtracks | "
             "moment share (median) | step (median, mm) | jump (N) | set changed: pairs "
             "/ jump | jump, same set (N) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, s in summary.get("search", {}).items():
        lines.append(
            f"| {name} | {s['probes']} | {_n(s['complete_share'])} | "
            f"{_n(s['reacquisitions_per_probe'])} | {_n(s['backtrack_share'])} | "
            f"{_n(s['moment_share_median'])} | "
            f"{_n(_times(s['step_length_median_m'], 1000))} | {_n(s['net_force_jump_mean'])} | "
            f"{_n(s.get('contact_set_changed_share'))} / "
            f"{_n(s.get('jump_share_from_changed_sets'))} | "
            f"{_n(s.get('jump_mean_same_set'))} |")
    lines += error_lines(summary)
    tips = {name: s["fingertip_touch_share"] for name, s in summary.get("search", {}).items()
            if s["fingertip_touch_share"]}
    if tips:
        lines += ["", "Fingertips in touch in the thumb-fingers space's probes:", "",
                  "| experiment | " + " | ".join(FINGERTIPS) + " |",
                  "|---" * (len(FINGERTIPS) + 1) + "|"]
        for name, share in tips.items():
            lines.append(f"| {name} | " + " | ".join(_n(share[t]) for t in FINGERTIPS) + " |")
    lines += ["", "Best and last grasp (the search keeps its best complete grasp):", "",
              "| experiment | best net force (N) | last net force (N) | best net moment "
              "(N·m) | last net moment (N·m) |", "|---|---|---|---|---|"]
    for name, g in summary.get("grasps", {}).items():
        lines.append(f"| {name} | {_n(g['best_net_force_mean'])} | "
                     f"{_n(g['last_net_force_mean'])} | {_n(g['best_net_moment_mean'])} | "
                     f"{_n(g['last_net_moment_mean'])} |")
    return lines


def error_lines(summary: Mapping) -> list[str]:
    """report.md's table of whether the search lowers its own error
    (`error_summary`; nothing if the summary has none)."""
    errors = summary.get("errors") or {}
    if not errors:
        return []
    lines = ["", "Does the search lower its own error? The active space's error "
             "(eps = f'f + m'm / L², N²) at each trial's first, best and last complete "
             "probe in that space (medians over the trials), the median relative "
             "reduction, and the share of trials whose last error is below their first:",
             "", "| experiment | space | trials | first | best | last | reduction "
             "first → best | first → last | fell |", "|---|---|---|---|---|---|---|---|---|"]
    for name, spaces in errors.items():
        for space, e in spaces.items():
            lines.append(
                f"| {name} | {space} | {e['trials']} | {_n(e['error_first_median'])} | "
                f"{_n(e['error_best_median'])} | {_n(e['error_last_median'])} | "
                f"{_n(e['reduction_to_best_median'])} | {_n(e['reduction_to_last_median'])} | "
                f"{_n(e['fell_share'])} |")
    return lines


def hold_lines(summary: Mapping) -> list[str]:
    """report.md's "Does the grasp hold?"."""
    lines = ["", "## Does the grasp hold?", "",
             "The final grasp's quality from its contacts (drake_wbgrasp.grasp.grasp_quality: "
             "force closure with Coulomb friction, 8-edge cones, the Ferrari-Canny "
             "epsilon, torques about the object's centroid over its length scale), as sensed "
             "and on the true contacts (the object's surface nearest each sensed "
             "contact).", "",
             "| experiment | trials | force closure (sensed / true) | eps L1 median "
             "(sensed / true) | eps Linf median (sensed / true) | sensing error "
             "(mm, deg) |", "|---|---|---|---|---|---|"]
    grasps = summary.get("grasps", {})
    for name, g in grasps.items():
        lines.append(
            f"| {name} | {g['trials']} | {_n(g['force_closure_share'])} / "
            f"{_n(g['force_closure_true_share'])} | {_n(g['epsilon_l1_median'])} / "
            f"{_n(g['epsilon_l1_true_median'])} | {_n(g['epsilon_linf_median'])} / "
            f"{_n(g['epsilon_linf_true_median'])} | "
            f"{_n(g['sensing_position_error_median_m'] * 1000)}, "
            f"{_n(g['sensing_normal_error_median_deg'])} |")
    if not any(g["hold_test_trials"] for g in grasps.values()):
        return [*lines, "", "The physical hold test did not run (`--hold-test`, or "
                "`hold_test: {enabled: true}` in the scenario)."]
    lines += ["", "The physical hold test (drake_wbgrasp.trial.hold_test): the object set free, "
              "its weight applied along each of its frame's six axes in turn, then a "
              "ramped load until it slips.", "",
              "| experiment | tested | holds all 6 | directions held (median) | slip force, "
              "least direction (median, N) | slip force, median direction (median, N) | "
              "tests failed |", "|---|---|---|---|---|---|---|"]
    for name, g in grasps.items():
        if not g["hold_test_trials"]:
            continue
        lines.append(f"| {name} | {g['hold_test_trials']} | {_n(g['holds_all_share'])} | "
                     f"{_n(g['hold_directions_median'])} | "
                     f"{_n(g['slip_force_min_median_n'])} | "
                     f"{_n(g['slip_force_median_median_n'])} | {g['hold_failed']} |")
    return [*lines, *predictor_lines(summary.get("hold_predictors", {}))]


def predictor_lines(predictors: Mapping) -> list[str]:
    """The table of `hold_predictors` in report.md (none if it is empty)."""
    if not predictors:
        return []
    groups = list(predictors)
    lines = ["", "How well each measure of the final grasp predicts holding: Spearman's rank "
             "correlation with the least slip force (trials whose hold test succeeded), "
             "all experiments together and each alone; a smaller net force or moment "
             "should mean a larger slip force (a negative rho), a larger eps a positive "
             "one.", "",
             "| measure | " + " | ".join(f"rho, {name} (trials)" for name in groups) + " |",
             "|---" * (len(groups) + 1) + "|"]
    for key, label in HOLD_PREDICTORS:
        cells = [f"{_n(predictors[g][key]['rho'])} ({predictors[g][key]['n']})"
                 for g in groups]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def write_outcome_figure(trial_rows: Sequence[Mapping], *, out_dir, experiments) -> str | None:
    """grasps.png: epsilon (and the slip force, if the hold test ran) per
    experiment, and epsilon against the final net force, to show how well
    the paper's measure predicts the grasp's quality. None if no trial
    reported a quality."""
    from drake_wbgrasp.experiments.figures import new_figure, save_figure

    ran = [name for name in EXPERIMENTS if name in experiments]
    ok = [row for row in trial_rows if row["status"] == "ok" and row["experiment"] in ran]
    if not ok or not any(math.isfinite(to_float(r.get("epsilon_l1"))) for r in ok):
        return None
    held = any(math.isfinite(to_float(r.get("max_hold_force_min_n"))) for r in ok)
    figure = new_figure(5.0 * (3 if held else 2), 4.0)
    axes = figure.subplots(1, 3 if held else 2)
    for k, name in enumerate(ran):
        rows = [r for r in ok if r["experiment"] == name]
        eps = [to_float(r.get("epsilon_l1")) for r in rows]
        axes[0].scatter(np.full(len(eps), k) + np.linspace(-0.15, 0.15, len(eps)), eps, s=10)
        axes[-1].scatter([to_float(r.get("last_net_force")) for r in rows], eps, s=10,
                         label=name)
        if held:
            slip = [to_float(r.get("max_hold_force_min_n")) for r in rows]
            axes[1].scatter(np.full(len(slip), k) + np.linspace(-0.15, 0.15, len(slip)),
                            slip, s=10)
    for ax in axes[:-1]:
        ax.set_xticks(range(len(ran)), ran)
    axes[0].set_ylabel("Ferrari-Canny eps L1 (sensed)")
    if held:
        axes[1].set_ylabel("slip force, least direction (N)")
    axes[-1].set_xlabel("final net force (N)")
    axes[-1].set_ylabel("eps L1 (sensed)")
    axes[-1].legend(fontsize=7)
    path = Path(out_dir) / "grasps.png"
    save_figure(figure, path)
    return path.name
