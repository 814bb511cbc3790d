"""The paper's Figures 3a, 3b, 4a and 4b, and a comparison of the three
experiments, drawn from probe rows (matplotlib's Agg canvas; no drake)."""

from __future__ import annotations

import io
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from drake_wbgrasp.experiments.analysis import Trajectories, nan_mean, nan_std, trajectories
from drake_wbgrasp.experiments.claims import FORCE_CONVERGED_N, STUCK_FORCE_N
from drake_wbgrasp.experiments.files import atomic_write_bytes
from drake_wbgrasp.scenario.names import EXPERIMENTS

# (file name, experiment, field, title) of each figure after the paper's.
PAPER_FIGURES = (
    ("fig3a.png", "palmar", "net_force",
     "Fig. 3a: net force, palmar (proximal) controller"),
    ("fig3b.png", "proximal-distal", "net_moment",
     "Fig. 3b: net moment, palmar (proximal) then thumb-fingers (distal)"),
    ("fig4a.png", "thumb-fingers", "net_force",
     "Fig. 4a: net force, thumb-fingers (distal) controller"),
    ("fig4b.png", "thumb-fingers", "net_moment",
     "Fig. 4b: net moment, thumb-fingers (distal) controller"),
)
#: The comparison figure's file.
COMPARISON_FIGURE = "compare.png"
# The threshold line drawn on a figure, N.
_THRESHOLDS = {"fig3a.png": FORCE_CONVERGED_N, "fig4a.png": STUCK_FORCE_N}
_AXIS_LABELS = {"net_force": "net force (N)", "net_moment": "net moment (N·m)"}
_COLOURS = {"palmar": "tab:blue", "thumb-fingers": "tab:orange",
            "proximal-distal": "tab:green"}


def new_figure(width: float, height: float):
    # The Agg canvas directly, without pyplot: no global state, no display.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def save_figure(figure, path: Path, dpi: int = 110) -> None:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    atomic_write_bytes(path, buffer.getvalue())


def _trials_note(n_ok: int, n_failed: int, object_description: str | None) -> str:
    note = f"{n_ok} trials"
    if object_description:
        note += f", {object_description}"
    if n_failed:
        note += f"; {n_failed} failed trial{'s' if n_failed > 1 else ''} left out"
    return note


def _paper_figure(path: Path, trajectory: Trajectories, field: str, title: str, *,
                  probes: int, switch_probe: int, n_failed: int,
                  object_description: str | None) -> None:
    """One of the paper's figures: every trial thin and grey, the mean bold."""
    values = getattr(trajectory, field)
    probe_numbers = np.arange(1, probes + 1)
    figure = new_figure(6.4, 4.2)
    axes = figure.subplots()
    for row in values:
        axes.plot(probe_numbers, row, color="0.6", linewidth=0.6)
    if trajectory.trials:
        mean = [nan_mean(values[:, k]) for k in range(probes)]
        axes.plot(probe_numbers, mean, color="black", linewidth=2.4,
                  label="mean over trials")
    if path.name in _THRESHOLDS:
        axes.axhline(_THRESHOLDS[path.name], color="tab:red", linestyle="--",
                     linewidth=1.0, label=f"{_THRESHOLDS[path.name]} N")
    if trajectory.experiment == "proximal-distal":
        axes.axvline(switch_probe + 0.5, color="tab:red", linestyle=":",
                     linewidth=1.2, label=f"switch after probe {switch_probe}")
    axes.set_xlabel("probe")
    axes.set_ylabel(_AXIS_LABELS[field])
    axes.set_xlim(1, max(probes, 2))
    axes.set_ylim(bottom=0.0)
    note = _trials_note(len(trajectory.trials), n_failed, object_description)
    axes.set_title(f"{title}\n{note}", fontsize=10)
    if axes.get_legend_handles_labels()[0]:
        axes.legend(fontsize=8)
    save_figure(figure, path)


def _comparison_figure(path: Path, data: Mapping[str, Trajectories], ran: Sequence[str], *,
                       probes: int, switch_probe: int, failed: Mapping[str, int]) -> None:
    """The experiments' means and spreads, net force beside net moment."""
    probe_numbers = np.arange(1, probes + 1)
    figure = new_figure(11.0, 4.2)
    panels = figure.subplots(1, 2)
    for axes, field in zip(panels, ("net_force", "net_moment")):
        for name in ran:
            values = getattr(data[name], field)
            mean = np.array([nan_mean(values[:, k]) for k in range(probes)])
            spread = np.array([nan_std(values[:, k]) for k in range(probes)])
            note = f"{name} ({len(data[name].trials)} trials"
            note += f", {failed[name]} failed)" if failed.get(name) else ")"
            axes.plot(probe_numbers, mean, color=_COLOURS[name], linewidth=2.0, label=note)
            axes.fill_between(probe_numbers, mean - spread, mean + spread,
                              color=_COLOURS[name], alpha=0.2, linewidth=0)
        if "proximal-distal" in ran:
            axes.axvline(switch_probe + 0.5, color="0.3", linestyle=":", linewidth=1.0)
        axes.set_xlabel("probe")
        axes.set_ylabel(_AXIS_LABELS[field])
        axes.set_xlim(1, max(probes, 2))
        axes.set_ylim(bottom=0.0)
        axes.legend(fontsize=8)
    panels[0].set_title("Net force, mean ± std over trials", fontsize=10)
    panels[1].set_title("Net moment, mean ± std over trials (dotted: switch)", fontsize=10)
    save_figure(figure, path)


def write_figures(
    rows: Iterable[Mapping],
    *,
    out_dir: str | os.PathLike,
    experiments: Sequence[str],
    probes: int,
    switch_probe: int,
    failed: Mapping[str, int] | None = None,
    object_description: str | None = None,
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
        object_description: the object in a few words (`objects.describe`),
            shown in the titles.

    Returns:
        The file names written, in order.
    """
    rows = list(rows)
    failed = dict(failed or {})
    out_dir = Path(out_dir)
    data = {name: trajectories(rows, name, probes=probes) for name in EXPERIMENTS}
    written = []
    for file_name, experiment, field, title in PAPER_FIGURES:
        if experiment not in experiments:
            continue
        _paper_figure(out_dir / file_name, data[experiment], field, title, probes=probes,
                      switch_probe=switch_probe, n_failed=failed.get(experiment, 0),
                      object_description=object_description)
        written.append(file_name)
    ran = [name for name in EXPERIMENTS if name in experiments]
    if ran:
        _comparison_figure(out_dir / COMPARISON_FIGURE, data, ran, probes=probes,
                           switch_probe=switch_probe, failed=failed)
        written.append(COMPARISON_FIGURE)
    return written
