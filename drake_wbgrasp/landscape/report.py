"""landscape.md and landscape.json: the grid, the answers and the gaps, in
words and numbers (no drake)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from drake_wbgrasp.experiments.analysis import format_number
from drake_wbgrasp.experiments.files import atomic_write_text


def _where(point: Mapping | None) -> str:
    if point is None:
        return "no pose"
    return (f"yaw {point['yaw']:g}°, roll {point['roll']:g}°, tilt {point['tilt']:g}°: "
            f"net force {format_number(point['net_force'])} N, net moment "
            f"{format_number(point['net_moment'])} N·m, palmar error "
            f"{format_number(point['palmar_error'])}, thumb-fingers error "
            f"{format_number(point['thumb_fingers_error'])} N² "
            f"(in touch: {point['contacts'].replace(';', ', ') or 'nothing'})")


def answer_lines(answers: Mapping) -> list[str]:
    """The answers as report lines (Markdown bullets)."""
    c1 = "yes" if answers["c1_reachable"] else "no"
    c3 = "yes" if answers["c3_reachable"] else "no"
    return [
        f"- poses the arm reaches and the hand closes at: {answers['poses']}",
        f"- least Fig. 2 net force, any pose: {_where(answers['least_net_force'])}",
        "- least Fig. 2 net force where all seven Fig. 2 contacts touch: "
        f"{_where(answers['least_net_force_all_fig2'])}",
        "- least Fig. 2 net force where both palm pads touch: "
        f"{_where(answers['least_net_force_both_pads'])}",
        f"- the palmar error's minimum (both pads in touch): {_where(answers['palmar_minimum'])}",
        "- the thumb-fingers error's minimum (both virtual fingers in touch): "
        f"{_where(answers['thumb_fingers_minimum'])}",
        f"- poses with a Fig. 2 net force under 1.5 N: {answers['poses_below_c1']} "
        f"({answers['poses_below_c1_both_pads']} with both palm pads in touch)",
        f"- palmar's valley (error within 0.1 N² of its least, both pads in touch): "
        f"{answers['palmar_valley_poses']} poses, Fig. 2 net force a median "
        f"{format_number(answers['palmar_valley_net_force_median'])} N, under 1.5 N at "
        f"{format_number(answers['palmar_valley_below_c1'])} of them (C1 asks 0.975): can C1 "
        f"hold? {c1}",
        f"- thumb-fingers' valley: {answers['thumb_fingers_valley_poses']} poses, net moment "
        f"a median {format_number(answers['thumb_fingers_valley_moment_median'])} N·m, over "
        f"the median moment of palmar's grasps ({format_number(answers['palmar_median_moment'])}"
        f" N·m): {format_number(answers['moment_ratio'])} (C3 asks at most 0.5): can C3 "
        f"hold? {c3}",
    ]


def gap_lines(gaps: Mapping[str, Mapping], label: str) -> list[str]:
    """The optimality gaps of one results folder as a Markdown table."""
    if not gaps:
        return []
    lines = [f"Optimality gap, {label}: the least error of a complete probe of each trial "
             "(the space its experiment searches last) less the landscape's least error of "
             "that space (N²):",
             "", "| experiment | space | landscape's least | trials | gap median | gap "
             "least | gap largest | trials within 0.1 |", "|---|---|---|---|---|---|---|---|"]
    for experiment, gap in gaps.items():
        lines.append(
            f"| {experiment} | {gap['space']} | {format_number(gap['landscape_least'])} | "
            f"{gap['trials']} | {format_number(gap['gap_median'])} | "
            f"{format_number(gap['gap_min'])} | {format_number(gap['gap_max'])} | "
            f"{format_number(gap['within_0.1'])} |")
    return [*lines, ""]


def write_report(out_dir: Path, *, settings: Mapping, answers: Mapping,
                 gaps: Mapping[str, Mapping], figures: Sequence[str],
                 wall_s: float) -> None:
    """landscape.md and landscape.json in out_dir."""
    lines = ["# The error landscape", "",
             f"- {settings['description']}",
             f"- grid: yaw {settings['yaws']}, roll {settings['rolls']}, tilt "
             f"{settings['tilts']} (degrees; {settings['poses']} poses)",
             f"- world: kinematic, closing {settings['closing']}; model {settings['model']}",
             f"- wall time {wall_s:.1f} s", "", "## Answers", "", *answer_lines(answers), ""]
    for label, folder_gaps in gaps.items():
        lines += gap_lines(folder_gaps, label)
    lines += ["## Heat maps", ""] + [f"![{name}]({name})" for name in figures]
    atomic_write_text(out_dir / "landscape.md", "\n".join(lines) + "\n")
    payload = {"settings": dict(settings), "answers": dict(answers), "gaps": dict(gaps),
               "figures": list(figures), "wall_s": wall_s}
    atomic_write_text(out_dir / "landscape.json",
                      json.dumps(_finite(payload), indent=2, sort_keys=True) + "\n")


def _finite(value):
    """NaN as null (JSON)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    return value
