"""The two-armed run's figures, stage table, comparison and report.md.

From the probe rows: for each experiment a figure of net force and net
moment per probe over all contacts (the scenario's metric regions; every
trial thin and grey, the mean bold, the stages' switches marked); a
comparison of the experiments' means; at the last probe of every stage the
mean and spread over trials of net force, net moment and the stage's own
error eps; and the comparison rule fixed before the runs (docs/twoarm.md):
a run beats another when, at the last probe, both its mean net force and
its mean net moment are lower, over the same starts (paired t of the
per-trial differences beside it).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from drake_wbgrasp.experiments.analysis import (
    format_number,
    nan_mean,
    nan_std,
    paired_t,
    to_float,
    trajectories,
)
from drake_wbgrasp.experiments.figures import new_figure, save_figure
from drake_wbgrasp.experiments.files import atomic_write_text
from drake_wbgrasp.scenario.schema import Scenario

_LABELS = {"net_force": "net force (N)", "net_moment": "net moment (N·m)"}


def stage_spans(rows: Sequence[Mapping], experiment: str) -> list[tuple[str, int, int]]:
    """(stage name, first probe, last probe) of an experiment's stages, read
    from its rows' opposition_space column (trial 0's, the schedule being
    fixed)."""
    mine = sorted((int(r["probe"]), str(r["opposition_space"])) for r in rows
                  if r["experiment"] == experiment and int(r["trial"]) == min(
                      int(q["trial"]) for q in rows if q["experiment"] == experiment))
    spans: list[list] = []
    for probe, name in mine:
        if spans and spans[-1][0] == name:
            spans[-1][2] = probe
        else:
            spans.append([name, probe, probe])
    return [tuple(span) for span in spans]


def _values(rows, experiment: str, field: str, probes: int) -> np.ndarray:
    """(trials, probes) of a column, NaN where missing."""
    by_trial: dict[int, dict[int, float]] = {}
    for row in rows:
        if row["experiment"] == experiment:
            by_trial.setdefault(int(row["trial"]), {})[int(row["probe"])] = to_float(row[field])
    trials = sorted(by_trial)
    values = np.full((len(trials), probes), np.nan)
    for i, trial in enumerate(trials):
        for probe, value in by_trial[trial].items():
            if 1 <= probe <= probes:
                values[i, probe - 1] = value
    return values


def _experiment_figure(path: Path, rows, experiment: str, probes: int, spans) -> None:
    data = trajectories(rows, experiment, probes=probes)
    figure = new_figure(11.0, 4.2)
    numbers = np.arange(1, probes + 1)
    for axes, field in zip(figure.subplots(1, 2), ("net_force", "net_moment"), strict=True):
        values = getattr(data, field)
        for row in values:
            axes.plot(numbers, row, color="0.65", linewidth=0.6)
        if data.trials:
            axes.plot(numbers, [nan_mean(values[:, k]) for k in range(probes)],
                      color="black", linewidth=2.2, label="mean over trials")
        for _, first, _ in spans[1:]:
            axes.axvline(first - 0.5, color="tab:red", linestyle=":", linewidth=1.2)
        top = np.nanmax(values) if np.isfinite(values).any() else 1.0
        for name, first, last in spans:
            axes.text(0.5 * (first + last), top * 1.02, name.replace("+", "\n+"),
                      ha="center", va="bottom", fontsize=6, color="tab:red")
        axes.set_xlabel("probe")
        axes.set_ylabel(_LABELS[field])
        axes.set_xlim(1, max(probes, 2))
        axes.set_ylim(0.0, top * 1.18 if top > 0 else 1.0)
        axes.legend(fontsize=7, loc="lower left")
    figure.suptitle(f"{experiment}: all contacts, {len(data.trials)} trials "
                    "(dotted: stage switches)", fontsize=10)
    save_figure(figure, path)


def _comparison_figure(path: Path, rows, experiments: Sequence[str], probes: int) -> None:
    figure = new_figure(11.0, 4.2)
    numbers = np.arange(1, probes + 1)
    for axes, field in zip(figure.subplots(1, 2), ("net_force", "net_moment"), strict=True):
        for name in experiments:
            values = getattr(trajectories(rows, name, probes=probes), field)
            axes.plot(numbers, [nan_mean(values[:, k]) for k in range(probes)],
                      linewidth=1.8, label=name)
        axes.set_xlabel("probe")
        axes.set_ylabel(_LABELS[field] + ", mean over trials")
        axes.set_xlim(1, max(probes, 2))
        axes.set_ylim(bottom=0.0)
        axes.legend(fontsize=7)
    save_figure(figure, path)


def stage_table(rows, experiment: str, probes: int) -> list[dict]:
    """At the last probe of each stage: mean, std over trials of net force,
    net moment (all contacts) and the stage's error eps; and the share of
    the stage's probes that were complete (every virtual finger touching)."""
    table = []
    for name, first, last in stage_spans(rows, experiment):
        entry = {"experiment": experiment, "stage": name, "probes": f"{first}-{last}"}
        for field in ("net_force", "net_moment", "error"):
            values = _values(rows, experiment, field, probes)[:, last - 1]
            entry[field] = (nan_mean(values), nan_std(values))
        complete = _values(rows, experiment, "complete", probes)[:, first - 1:last]
        entry["complete"] = nan_mean(complete.reshape(-1))
        table.append(entry)
    return table


def comparisons(rows, reference: str, others: Sequence[str], probes: int) -> list[dict]:
    """`reference` against each of `others` at the last probe (the rule in
    the module's docstring)."""
    result = []
    for other in others:
        entry = {"reference": reference, "other": other}
        wins = []
        for field in ("net_force", "net_moment"):
            mine = _values(rows, reference, field, probes)[:, -1]
            theirs = _values(rows, other, field, probes)[:, -1]
            t, n = paired_t(theirs, mine)
            entry[field] = (nan_mean(mine), nan_mean(theirs), t, n)
            wins.append(nan_mean(mine) < nan_mean(theirs))
        entry["beats"] = all(wins)
        result.append(entry)
    return result


def _pm(pair) -> str:
    return f"{format_number(pair[0])} ± {format_number(pair[1])}"


def write_report(out: Path, *, scenario: Scenario, experiments: Sequence[str], trials,
                 probes, timing, wall_s: float, workers: int) -> dict:
    """Writes the figures, summary.json and report.md; returns the summary."""
    n_probes = scenario.experiment.probes
    figures = []
    for name in experiments:
        file_name = f"{name}.png"
        _experiment_figure(out / file_name, probes, name, n_probes, stage_spans(probes, name))
        figures.append(file_name)
    _comparison_figure(out / "compare.png", probes, experiments, n_probes)
    tables = [entry for name in experiments for entry in stage_table(probes, name, n_probes)]
    sequences = [name for name in experiments if name.endswith("-sequence")]
    others = [name for name in experiments if name not in sequences]
    answers = [c for name in sequences for c in comparisons(probes, name, others, n_probes)]
    failed = {name: sum(1 for t in trials if t["experiment"] == name and t["status"] != "ok")
              for name in experiments}
    cpu = {name: float(sum(t["cpu_s"] for t in timing if t["experiment"] == name))
           for name in experiments}
    worst = {key: (max if key != "min_joint_limit_margin_rad" else min)(
        (float(t[key]) for t in trials if t[key] is not None), default=float("nan"))
        for key in ("max_penetration_m", "min_joint_limit_margin_rad", "untracked_contacts")}
    summary = {"experiments": list(experiments), "failed": failed, "cpu_s": cpu,
               "wall_s": wall_s, "workers": workers, "physics": worst, "stages": tables,
               "comparisons": answers, "figures": figures}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, default=str) + "\n")
    atomic_write_text(out / "report.md", _markdown(summary, scenario))
    return summary


def _markdown(summary: dict, scenario: Scenario) -> str:
    e = scenario.experiment
    lines = [f"# Two arms and a chest: {', '.join(summary['experiments'])}", "",
             f"{e.trials} trials x {e.probes} probes each, seed {scenario.seed}, world "
             f"{type(scenario.world).__name__}; {summary['wall_s']:.0f} s wall on "
             f"{summary['workers']} worker(s) (noisy, shared machine); CPU per run: "
             + ", ".join(f"{n} {s:.0f} s" for n, s in summary["cpu_s"].items()) + ".", "",
             "Failed trials: " + ", ".join(f"{n} {k}" for n, k in summary["failed"].items())
             + f". Deepest penetration {summary['physics']['max_penetration_m']} m, least "
             f"joint-limit margin {summary['physics']['min_joint_limit_margin_rad']} rad, "
             f"contacts on non-tactile geometry {summary['physics']['untracked_contacts']}.", "",
             "## At the last probe of each stage (mean ± std over trials)", "",
             "| experiment | stage | probes | net force (N) | net moment (N·m) | stage ε "
             "| complete probes |", "|---|---|---|---|---|---|---|"]
    for row in summary["stages"]:
        lines.append(f"| {row['experiment']} | {row['stage']} | {row['probes']} | "
                     f"{_pm(row['net_force'])} | {_pm(row['net_moment'])} | "
                     f"{_pm(row['error'])} | {100 * row['complete']:.0f} % |")
    if summary["comparisons"]:
        lines += ["", "## Does the sequence beat the others? (last probe, all contacts)", "",
                  "| sequence | other | force: seq / other (paired t, n) | "
                  "moment: seq / other (paired t, n) | beats |", "|---|---|---|---|---|"]
        for c in summary["comparisons"]:
            cells = [f"{format_number(c[f][0])} / {format_number(c[f][1])} "
                     f"(t {format_number(c[f][2])}, {c[f][3]})"
                     for f in ("net_force", "net_moment")]
            lines.append(f"| {c['reference']} | {c['other']} | {cells[0]} | {cells[1]} | "
                         f"{'yes' if c['beats'] else 'no'} |")
    lines += ["", "Figures: " + ", ".join(f"[{f}]({f})" for f in summary["figures"])
              + ", [compare.png](compare.png).", ""]
    return "\n".join(lines)
