"""summary.json and report.md: every number a run reports, and the report
that shows them (from the claims, the probe rows and trials.csv; no drake)."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from drake_wbgrasp.experiments import outcomes
from drake_wbgrasp.experiments.analysis import format_number, per_probe_stats, to_float
from drake_wbgrasp.experiments.files import atomic_write_text
from drake_wbgrasp.scenario.names import EXPERIMENTS

# What each physics check of drake_wbgrasp.trial.runner.TrialRunner measures, for the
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
        reported = [(row, to_float(row.get(key))) for row in trial_rows]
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
    resumed_trials: int = 0,
    physics_limits: Mapping[str, str] | None = None,
    world: str = "hydroelastic",
) -> dict:
    """Gathers every number that report.md shows.

    Args:
        claims: from compute_claims.
        rows: probe rows of successful trials.
        trial_rows: rows of trials.csv (all trials).
        physics_keys: the physics columns of trials.csv.
        experiments: the experiments that ran.
        scenario: the run's headline settings: seed, trials, probes,
            switch_probe, object (its description, `objects.describe`), and
            optionally metric_regions (the regions of the net force).
        figures: figure file names written.
        wall_s: the run's wall-clock time, s (of this session, if resumed).
        resumed_trials: how many trials were already done when this session
            began (a resumed run), 0 for a run from the start.
        physics_limits: words on the bound each physics check enforces, by key
            (see physics_summary).
        world: the world the trials ran in ("hydroelastic", "kinematic").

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
    trial_wall = [to_float(row.get("wall_s")) for row in trial_rows]
    return {
        "paper": "Platt, Fagg & Grupen, Extending Fingertip Grasping to Whole Body "
                 "Grasping, ICRA 2003, section 5",
        "scenario": dict(scenario),
        "world": world,
        "experiments_run": [name for name in EXPERIMENTS if name in experiments],
        "trials_total": len(trial_rows),
        "trials_failed": len(failed_trials),
        "failed_trials": failed_trials,
        "wall_s": wall_s,
        "resumed_trials": resumed_trials,
        "trial_wall_s_total": float(np.nansum(trial_wall)) if trial_wall else 0.0,
        "claims": [dict(claim) for claim in claims],
        "physics": physics_summary(trial_rows, physics_keys, physics_limits),
        "experiments": per_experiment,
        **outcomes.summaries(rows, trial_rows, experiments, scenario.get("metric_regions")),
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


#: report.md's note on units.
UNITS_NOTE = (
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


def _heading_lines(summary: Mapping) -> list[str]:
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
        f"- seed {scenario.get('seed')}; object: {scenario.get('object')}",
        f"- world: {_world_words(summary.get('world', 'hydroelastic'))}",
        f"- trials: {summary['trials_total']}, failed: {summary['trials_failed']}",
    ]
    if summary.get("wall_s") is not None:
        resumed = summary.get("resumed_trials") or 0
        session = (f"this session, resumed with {resumed} of {summary['trials_total']} "
                   "trials done; " if resumed else "")
        lines.append(f"- wall time {summary['wall_s']:.1f} s ({session}trials' own: "
                     f"{summary['trial_wall_s_total']:.1f} s)")
    return lines


#: How the report names each world.
WORLD_WORDS = {
    "hydroelastic": "hydroelastic (Drake's physics: the controller acts only through the "
                    "simulated plant)",
    "kinematic": "kinematic (the paper's own setting, section 5: the hand-arm a mechanism "
                 "whose joints are set, by design, by guarded motions; contact within "
                 "0.2 mm by signed distance; docs/kinematic.md)",
}


def _world_words(world: str) -> str:
    return WORLD_WORDS.get(world, world)


def _claims_lines(summary: Mapping) -> list[str]:
    lines = [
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
    return [*lines, "", "Only successful trials enter the claims and figures.",
            "", "## Units", "", UNITS_NOTE]


def _failed_lines(summary: Mapping) -> list[str]:
    lines = ["", "## Failed trials", ""]
    if not summary["failed_trials"]:
        return [*lines, "None."]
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
    return lines


def _physics_lines(summary: Mapping) -> list[str]:
    lines = ["", "## Physics sanity", ""]
    if not summary["physics"]:
        return [*lines, "No physics checks were reported."]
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
            f"{format_number(entry['value'], 4)} | {entry['n_trials']} | "
            f"{entry.get('n_nonzero', '-')} | {entry['worst_trial'] or '-'} |"
        )
    return lines


def _stuck_trial_lines(summary: Mapping) -> list[str]:
    lines = ["", "## A thumb-fingers trial that never gets net force below 2 N (C4)", ""]
    stuck = next((claim for claim in summary["claims"] if claim["id"] == "C4"), None)
    if stuck is None or stuck["holds"] is None:
        return [*lines, "thumb-fingers did not run."]
    if "example_trial" not in stuck:
        return [*lines, "No thumb-fingers trial stayed at or above 2 N."]
    return [*lines,
            f"Trial {stuck['example_trial']}, probe {stuck['example_probe']}: net force "
            f"{format_number(stuck['example_final_net_force'])} N, net moment "
            f"{format_number(stuck['example_final_net_moment'])} N·m, contacts: "
            f"`{stuck['example_final_contacts'] or '(none)'}`."]


#: report.md's caption of each figure.
FIGURE_CAPTIONS = {
    "fig3a.png": "Fig. 3a: net force vs probe, palmar",
    "fig3b.png": "Fig. 3b: net moment vs probe, palmar then thumb-fingers",
    "fig4a.png": "Fig. 4a: net force vs probe, thumb-fingers",
    "fig4b.png": "Fig. 4b: net moment vs probe, thumb-fingers",
    "compare.png": "The three experiments, mean ± std",
    "grasps.png": "The final grasps: Ferrari-Canny epsilon (and slip force) per experiment, "
                  "and epsilon against the final net force",
}


def _figure_lines(summary: Mapping) -> list[str]:
    lines = ["", "## Figures", ""]
    if not summary["figures"]:
        return [*lines, "None."]
    for file_name in summary["figures"]:
        lines.append(f"- [{FIGURE_CAPTIONS.get(file_name, file_name)}]({file_name})")
    lines.append("")
    for file_name in summary["figures"]:
        lines.append(f"![{FIGURE_CAPTIONS.get(file_name, file_name)}]({file_name})")
    return lines


def render_report(summary: Mapping, *, scenario_yaml: str) -> str:
    """Renders report.md from a summary (see build_summary).

    Args:
        summary: from build_summary.
        scenario_yaml: the scenario that ran, as YAML.

    Returns:
        The markdown text.
    """
    lines = [*_heading_lines(summary), *_claims_lines(summary),
             *outcomes.search_lines(summary), *outcomes.hold_lines(summary),
             *_failed_lines(summary), *_physics_lines(summary), *_stuck_trial_lines(summary),
             *_figure_lines(summary)]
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
