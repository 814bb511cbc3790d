"""sweep.png: each claim's number(s) against the points, coloured by verdict,
beside the share of complete probes and the deepest penetration. No drake."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from drake_wbgrasp.experiments.claims import CLAIMS
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.sweep.table import CLAIM_IDS, COMPLETE_COLUMNS, MEASURES

VERDICT_COLOURS = {True: "tab:green", False: "tab:red", None: "tab:gray"}
MARKERS = ("o", "s", "^", "D")
#: Up to this many points the x axis names each point's values; beyond, its index.
LABELLED_POINTS = 16
#: The longest value shown in a tick label, characters.
TICK_CHARS = 14


def _tick_text(value, text: str) -> str:
    """A value, short enough for a tick label (a path: its last name)."""
    if isinstance(value, str) and "/" in value.rstrip("/"):
        text = value.rstrip("/").rsplit("/", 1)[1]
    return text if len(text) <= TICK_CHARS else text[:TICK_CHARS - 1] + "…"


def _x_labels(points: Sequence) -> tuple[list[int], list[str]]:
    """Tick positions and labels: each point's values, or every k-th index."""
    if len(points) <= LABELLED_POINTS:
        return ([point.index for point in points],
                ["\n".join(_tick_text(value, text) for (_, value), text
                           in zip(point.settings, point.texts))
                 if len(point.texts) <= 3 else str(point.index) for point in points])
    step = math.ceil(len(points) / 25)
    shown = [point.index for point in points[::step]]
    return shown, [str(index) for index in shown]


def _claim_panel(axes, claim_id: str, points: Sequence, rows: Mapping[int, dict]) -> None:
    done = [point.index for point in points if point.index in rows]
    verdicts = [rows[index].get(f"{claim_id}_verdict") for index in done]
    colours = [VERDICT_COLOURS[verdict] for verdict in verdicts]
    tested = [verdict for verdict in verdicts if verdict is not None]
    experiment = CLAIMS[claim_id].experiment if claim_id in CLAIMS else ""
    axes.set_title(f"{claim_id} ({experiment}): holds at {sum(tested)} of {len(tested)} "
                   f"points tested", fontsize=9)
    if not tested:
        axes.text(0.5, 0.5, "not tested\n(an experiment it needs did not run)",
                  transform=axes.transAxes, ha="center", va="center", fontsize=8,
                  color="0.4")
        axes.set_yticks([])
        return
    measures = [m for m in MEASURES if m.claim == claim_id and m.in_figure]
    for number, measure in enumerate(measures):
        values = [rows[index].get(measure.column, math.nan) for index in done]
        axes.plot(done, values, color="0.75", linewidth=0.8, zorder=1)
        axes.scatter(done, values, c=colours, marker=MARKERS[number % len(MARKERS)], s=28,
                     zorder=2, label=f"{measure.name} ({measure.rule.split(':')[0]})")
        axes.axhline(measure.threshold, color="0.3", linestyle="--", linewidth=0.8)
    axes.legend(fontsize=7, loc="best")


def _complete_panel(axes, points: Sequence, rows: Mapping[int, dict]) -> None:
    done = [point.index for point in points if point.index in rows]
    for number, (name, column) in enumerate(zip(EXPERIMENTS, COMPLETE_COLUMNS)):
        values = [rows[index].get(column, math.nan) for index in done]
        if all(value is None or math.isnan(value) for value in values):
            continue
        axes.plot(done, values, marker=MARKERS[number], markersize=4, linewidth=0.8,
                  label=name)
    axes.set_ylim(-0.05, 1.05)
    axes.set_title("share of complete probes", fontsize=8)
    axes.legend(fontsize=7, loc="best")


def _physics_panel(axes, points: Sequence, rows: Mapping[int, dict],
                   max_penetration_m: float | None) -> None:
    done = [point.index for point in points if point.index in rows]
    depth_mm = [1000 * rows[index].get("max_penetration_m", math.nan) for index in done]
    failed = [rows[index].get("trials_failed", 0) for index in done]
    axes.scatter(done, depth_mm, c=["tab:red" if n else "tab:blue" for n in failed], s=28)
    if max_penetration_m is not None:
        axes.axhline(1000 * max_penetration_m, color="0.3", linestyle="--", linewidth=0.8)
    axes.set_title("deepest penetration, mm (red: a point with failed trials)", fontsize=8)


def write_figure(path: Path, *, points: Sequence, rows: Mapping[int, dict],
                 max_penetration_m: float | None = None) -> None:
    """Draws sweep.png: a panel per claim, complete probes, penetration.

    Args:
        path: the PNG file to write.
        points: the grid's points (grid.Point).
        rows: point index -> its row (table.point_row), for the points done.
        max_penetration_m: the penetration bound, drawn as a line (if one).
    """
    from drake_wbgrasp.experiments.figures import new_figure, save_figure

    figure = new_figure(17, 8.5)
    grid = figure.subplots(2, 4, sharex=True, squeeze=False)
    panels = list(grid.flat)
    for claim_id, axes in zip(CLAIM_IDS, panels):
        _claim_panel(axes, claim_id, points, rows)
    _complete_panel(panels[len(CLAIM_IDS)], points, rows)
    _physics_panel(panels[len(CLAIM_IDS) + 1], points, rows, max_penetration_m)
    ticks, labels = _x_labels(points)
    fields = ", ".join(field for field, _ in points[0].settings) if points else ""
    for axes in panels:
        axes.grid(alpha=0.3)
        axes.set_xlim(-0.5, len(points) - 0.5)
    for axes in grid[-1]:
        axes.set_xticks(ticks)
        axes.set_xticklabels(labels, fontsize=7, rotation=0 if len(points) <= 6 else 60)
        axes.set_xlabel(f"point ({fields})" if len(points) <= LABELLED_POINTS else
                        "point (see sweep.csv)", fontsize=8)
    figure.suptitle(f"Sweep over {fields}: green holds, red fails, grey not tested; "
                    "dashed: the rule's threshold", fontsize=10)
    save_figure(figure, path, dpi=100)
