"""The landscape's heat maps: one PNG a quantity, one panel a tilt, yaw
across and roll up (matplotlib's Agg canvas; no drake)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from drake_wbgrasp.experiments.analysis import to_float
from drake_wbgrasp.experiments.figures import new_figure, save_figure

#: The quantities drawn: column, title, colour map.
QUANTITIES = (
    ("palmar_error", "palmar error f'f + m'm/L^2 (N^2; both pads in touch)", "viridis"),
    ("thumb_fingers_error", "thumb-fingers error (N^2)", "viridis"),
    ("net_force", "net force over the Fig. 2 contacts (N)", "magma"),
    ("net_moment", "net moment over the Fig. 2 contacts (N·m)", "magma"),
    ("net_force_all", "net force over every touching region (N)", "magma"),
    ("net_moment_all", "net moment over every touching region (N·m)", "magma"),
    ("fig2_contacts", "Fig. 2 contacts in touch (of 7)", "cividis"),
    ("n_contacts", "regions in touch", "cividis"),
)


def _grid(rows: Sequence[Mapping], key: str, tilt: float, yaws, rolls) -> np.ndarray:
    values = np.full((len(rolls), len(yaws)), np.nan)
    where = {(to_float(r["yaw_deg"]), to_float(r["roll_deg"])): r for r in rows
             if to_float(r["tilt_deg"]) == tilt}
    for i, roll in enumerate(rolls):
        for j, yaw in enumerate(yaws):
            row = where.get((yaw, roll))
            if row is None:
                continue
            value = to_float(row.get(key))
            if key == "palmar_error" and to_float(row.get("palmar_complete")) != 1.0:
                value = math.nan  # one pad alone is no palmar grasp
            values[i, j] = value
    return values


def write_heat_maps(rows: Sequence[Mapping], out_dir: Path, title: str) -> list[str]:
    """landscape_<quantity>.png for each of QUANTITIES; returns their names."""
    yaws = sorted({to_float(r["yaw_deg"]) for r in rows})
    rolls = sorted({to_float(r["roll_deg"]) for r in rows})
    tilts = sorted({to_float(r["tilt_deg"]) for r in rows})
    names = []
    for key, label, cmap in QUANTITIES:
        grids = [_grid(rows, key, tilt, yaws, rolls) for tilt in tilts]
        finite = np.concatenate([g[np.isfinite(g)] for g in grids]) if grids else []
        if not len(finite):
            continue
        low, high = float(np.min(finite)), float(np.max(finite))
        figure = new_figure(2.6 * len(tilts) + 1.2, 3.2)
        axes = figure.subplots(1, len(tilts), squeeze=False)[0]
        image = None
        for ax, tilt, values in zip(axes, tilts, grids, strict=True):
            image = ax.imshow(values, origin="lower", aspect="auto", cmap=cmap, vmin=low,
                              vmax=high, extent=_extent(yaws, rolls))
            ax.set_title(f"tilt {tilt:g}°", fontsize=9)
            ax.set_xlabel("yaw against the axis (°)", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0].set_ylabel("roll about the axis (°)", fontsize=8)
        figure.colorbar(image, ax=list(axes), shrink=0.9)
        figure.suptitle(f"{label}\n{title}", fontsize=9)
        name = f"landscape_{key}.png"
        save_figure(figure, out_dir / name)
        names.append(name)
    return names


def _extent(yaws, rolls) -> tuple[float, float, float, float]:
    def half(values):
        return (values[1] - values[0]) / 2 if len(values) > 1 else 0.5
    return (yaws[0] - half(yaws), yaws[-1] + half(yaws),
            rolls[0] - half(rolls), rolls[-1] + half(rolls))
