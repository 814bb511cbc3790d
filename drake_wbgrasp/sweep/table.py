"""sweep.csv and sweep.json: one row per point, from the point's results folder.

A row holds the point's grid values; for each claim its verdict as
`compute_claims` reports it (summary.json's claims) and the number(s) its
rule compares with a threshold (`MEASURES`); the share of complete probes of
each experiment (probes.csv's `complete`, over the successful trials, as the
claims use them); the physics of the point's trials (trials.csv, failed ones
included); and its wall time. No drake is needed.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from drake_wbgrasp.experiments import claims, columns
from drake_wbgrasp.experiments.files import atomic_write_text
from drake_wbgrasp.experiments.report import write_summary
from drake_wbgrasp.scenario.names import EXPERIMENTS


def _field(name: str) -> Callable[[Mapping], float]:
    return lambda claim: _number(claim.get(name))


def _ratio(numerator: str, denominator: str) -> Callable[[Mapping], float]:
    def ratio(claim: Mapping) -> float:
        top, bottom = _number(claim.get(numerator)), _number(claim.get(denominator))
        return top / bottom if bottom > 0.0 else math.nan

    return ratio


@dataclasses.dataclass(frozen=True)
class Measure:
    """A number that states a claim's rule.

    Attributes:
        claim: the claim's id.
        name: the column is `<claim>_<name>`.
        value: the claim's dict (compute_claims) -> the number.
        threshold: what the rule compares it with.
        rule: how, in words ("<= 0.5").
        in_figure: drawn in sweep.png (C2's t statistic is not: another scale).
    """

    claim: str
    name: str
    value: Callable[[Mapping], float]
    threshold: float
    rule: str
    in_figure: bool = True

    @property
    def column(self) -> str:
        return f"{self.claim}_{self.name}"


_LOW_FORCE = claims.FORCE_CONVERGED_N
#: Each claim's numbers, in the claims' order. C6's two ratios are worked out
#: from the final means compute_claims reports (its rule compares them: <= 1).
MEASURES = (
    Measure("C1", "fraction", _field("fraction"), claims.FORCE_CONVERGED_FRACTION,
            f">= {claims.FORCE_CONVERGED_FRACTION:.4g}: the share of palmar trials "
            f"below {_LOW_FORCE:g} N at the switch probe"),
    Measure("C2", "relative_reduction", _field("relative_reduction"),
            claims.MOMENT_REDUCTION_NOT_SIGNIFICANT,
            f"< {claims.MOMENT_REDUCTION_NOT_SIGNIFICANT:g} (or |t| < "
            f"{claims.PAIRED_T_SIGNIFICANT:g}): palmar's mean moment reduction, "
            "probe 1 to the switch probe"),
    Measure("C2", "paired_t", _field("paired_t"), claims.PAIRED_T_SIGNIFICANT,
            f"|t| < {claims.PAIRED_T_SIGNIFICANT:g} (or reduction < "
            f"{claims.MOMENT_REDUCTION_NOT_SIGNIFICANT:g}): its paired t statistic",
            in_figure=False),
    Measure("C3", "ratio", _field("ratio"), claims.DISTAL_TO_PALMAR_MOMENT_RATIO,
            f"<= {claims.DISTAL_TO_PALMAR_MOMENT_RATIO:g}: thumb-fingers' final mean "
            "moment over palmar's"),
    Measure("C4", "n_stuck", _field("n_stuck"), claims.STUCK_TRIALS_SEVERAL,
            f">= {claims.STUCK_TRIALS_SEVERAL}: thumb-fingers trials never below "
            f"{claims.STUCK_FORCE_N:g} N"),
    Measure("C5", "force_ratio", _field("force_ratio"), 1 + claims.SIMILAR_FORCE_TOLERANCE,
            f"<= {1 + claims.SIMILAR_FORCE_TOLERANCE:g}: proximal-distal's final mean "
            "force over palmar's"),
    Measure("C5", "moment_ratio", _field("moment_ratio"),
            claims.MOMENT_DROP_AFTER_SWITCH_RATIO,
            f"< {claims.MOMENT_DROP_AFTER_SWITCH_RATIO:g}: proximal-distal's final mean "
            "moment over its mean at the switch probe"),
    Measure("C6", "force_ratio", _ratio("final_force_mean", "thumb_fingers_final_force_mean"),
            1.0, "<= 1: proximal-distal's final mean force over thumb-fingers'"),
    Measure("C6", "moment_ratio", _ratio("final_moment_mean", "palmar_final_moment_mean"),
            1.0, "<= 1: proximal-distal's final mean moment over palmar's"),
)
CLAIM_IDS = tuple(dict.fromkeys(measure.claim for measure in MEASURES))

LEADING_COLUMNS = ("point", "folder")
COMPLETE_COLUMNS = tuple(f"complete_{name}" for name in EXPERIMENTS)
PHYSICS_COLUMNS = ("trials", "trials_failed", "max_penetration_m",
                   "min_joint_limit_margin_rad")
#: Wall-clock times, s: the only cells that differ between two sweeps of one grid.
TIMING_COLUMNS = ("wall_s", "trial_wall_s")


def claim_columns() -> list[str]:
    """Each claim's verdict column, then its numbers' columns."""
    names = []
    for claim_id in CLAIM_IDS:
        names.append(f"{claim_id}_verdict")
        names += [measure.column for measure in MEASURES if measure.claim == claim_id]
    return names


def sweep_columns(fields: Sequence[str]) -> list[str]:
    """sweep.csv's columns for a grid of these fields."""
    return [*LEADING_COLUMNS, *fields, *claim_columns(), *COMPLETE_COLUMNS,
            *PHYSICS_COLUMNS, *TIMING_COLUMNS]


def _number(value) -> float:
    if value is None or isinstance(value, bool):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _physics_value(summary: Mapping, key: str) -> float:
    entry = next((item for item in summary.get("physics") or [] if item["key"] == key), {})
    return _number(entry.get("value"))


def point_row(point, point_dir: Path) -> dict:
    """The point's row (typed values: NaN for a number not measured, None
    for a claim not tested), from its results folder."""
    summary = json.loads((point_dir / "summary.json").read_text(encoding="utf-8"))
    by_id = {claim["id"]: claim for claim in summary.get("claims") or []}
    row = {"point": point.index, "folder": point_dir.name, **dict(point.settings)}
    for claim_id in CLAIM_IDS:
        claim = by_id.get(claim_id, {})
        row[f"{claim_id}_verdict"] = claim.get("holds")
        for measure in MEASURES:
            if measure.claim == claim_id:
                row[measure.column] = measure.value(claim) if claim else math.nan
    search = summary.get("search") or {}
    row.update({column: _number((search.get(name) or {}).get("complete_share"))
                for name, column in zip(EXPERIMENTS, COMPLETE_COLUMNS)})
    row.update(trials=int(summary.get("trials_total") or 0),
               trials_failed=int(summary.get("trials_failed") or 0),
               max_penetration_m=_physics_value(summary, "max_penetration_m"),
               min_joint_limit_margin_rad=_physics_value(summary,
                                                         "min_joint_limit_margin_rad"),
               wall_s=_number(summary.get("wall_s")),
               trial_wall_s=_number(summary.get("trial_wall_s_total")))
    return row


verdict_word = claims.verdict_word


def _csv_cell(column: str, value, texts: Mapping[str, str]):
    if column in texts:
        return texts[column]
    if column.endswith("_verdict"):
        return verdict_word(value)
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def sweep_csv_text(points: Sequence, rows: Mapping[int, dict]) -> str:
    """sweep.csv: the header, then the rows of the points that have one, in
    the grid's order; grid values as the YAML the grid gave."""
    fields = [field for field, _ in points[0].settings] if points else []
    header = sweep_columns(fields)
    body = []
    for point in points:
        if point.index in rows:
            texts = dict(zip(fields, point.texts))
            body.append([_csv_cell(column, rows[point.index].get(column), texts)
                         for column in header])
    return columns.csv_text(header, body)


def write_tables(out_dir: Path, *, points: Sequence, rows: Mapping[int, dict],
                 grid: Sequence[dict], experiments: Sequence[str]) -> None:
    """Writes sweep.csv and sweep.json (strict JSON: NaN as null) atomically."""
    atomic_write_text(out_dir / "sweep.csv", sweep_csv_text(points, rows))
    fields = [field for field, _ in points[0].settings] if points else []
    write_summary(out_dir / "sweep.json", {
        "grid": list(grid), "experiments": list(experiments),
        "points_total": len(points), "points_done": len(rows),
        "columns": sweep_columns(fields),
        "measures": {measure.column: measure.rule for measure in MEASURES},
        "points": [rows[point.index] for point in points if point.index in rows],
    })
