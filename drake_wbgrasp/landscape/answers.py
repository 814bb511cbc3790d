"""What the landscape says: its least errors and forces, and the searches'
optimality gaps. Pure functions over landscape.csv's rows (numbers or the
strings csv reads back) and the experiments' trials.csv; no drake.

The questions (docs/kinematic.md, "The error landscape"):
- the least Fig. 2 net force this hand reaches on the object, over every
  pose, over the poses where all the Fig. 2 contacts touch, and over those
  where both palm pads touch (a complete palmar probe);
- the net force at the palmar error's minimum;
- where the thumb-fingers error's minimum lies, and its net force and
  moment;
- so whether the claims C1 (net force < 1.5 N at palmar's probe 20 in 39
  of 40 trials: the share of palmar's valley, its poses within VALLEY of
  its least error, under 1.5 N) and C3 (thumb-fingers' final moment at most
  half palmar's: the median moment of thumb-fingers' valley against the
  median moment of palmar's grasps, the poses with both pads in touch,
  whose moment palmar does not steer) can hold at all;
- per trial of an experiment, the optimality gap: the best error the search
  found less the landscape's least error of the same space.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from drake_wbgrasp.experiments.analysis import nan_median, to_float
from drake_wbgrasp.experiments.claims import FORCE_CONVERGED_N

#: The paper's Fig. 2 contacts, all of which touch in a "full" pose.
FIG2_CONTACTS = 7
#: [ours] A space's valley: its complete poses whose error is within this of
#: its least, N^2 (a tenth of a unit force squared: less than the searches'
#: steps change the error probe to probe).
VALLEY = 0.1
#: The experiment -> the opposition space whose error its best grasp has (the
#: last space it searched).
SPACE_OF_EXPERIMENT = {"palmar": "palmar", "thumb-fingers": "thumb_fingers",
                       "proximal-distal": "thumb_fingers"}


def _value(row: Mapping, key: str) -> float:
    return to_float(row.get(key))


def _pose(row: Mapping) -> dict:
    return {key: _value(row, f"{key}_deg") for key in ("yaw", "roll", "tilt")}


def _least(rows: Sequence[Mapping], key: str, where=lambda row: True) -> Mapping | None:
    """The row of least finite `key` among those `where` accepts."""
    chosen = [row for row in rows if where(row) and math.isfinite(_value(row, key))]
    return min(chosen, key=lambda row: _value(row, key)) if chosen else None


def _point(row: Mapping | None, *keys: str) -> dict | None:
    if row is None:
        return None
    return {**_pose(row), **{key: _value(row, key) for key in keys},
            "contacts": str(row.get("contacts", ""))}


def _valley(rows: Sequence[Mapping], space: str) -> list[Mapping]:
    """The poses where `space` is complete and its error lies within VALLEY
    of its least."""
    chosen = [row for row in rows if complete(space)(row)
              and math.isfinite(_value(row, f"{space}_error"))]
    if not chosen:
        return []
    least = min(_value(row, f"{space}_error") for row in chosen)
    return [row for row in chosen if _value(row, f"{space}_error") <= least + VALLEY]


def complete(space: str):
    """The rows where every virtual finger of `space` touches."""
    return lambda row: _value(row, f"{space}_complete") == 1.0


def answers(rows: Iterable[Mapping]) -> dict:
    """The landscape's answers (module docstring) as plain values."""
    rows = [row for row in rows if _value(row, "reachable") == 1.0]
    keys = ("net_force", "net_moment", "palmar_error", "thumb_fingers_error")
    full = _least(rows, "net_force", lambda row: _value(row, "fig2_contacts") == FIG2_CONTACTS)
    palmar = _least(rows, "palmar_error", complete("palmar"))
    thumb = _least(rows, "thumb_fingers_error", complete("thumb_fingers"))
    below = [row for row in rows if _value(row, "net_force") < FORCE_CONVERGED_N]
    below_both_pads = [row for row in below if complete("palmar")(row)]
    palmar_valley = _valley(rows, "palmar")
    forces = np.array([_value(row, "net_force") for row in palmar_valley])
    valley_below = float(np.mean(forces < FORCE_CONVERGED_N)) if len(forces) else math.nan
    # C3 compares thumb-fingers' final moment with palmar's, which palmar
    # does not steer (C2): the moments of thumb-fingers' valley against the
    # median moment of palmar's grasps (the poses with both pads in touch).
    palmar_moments = [_value(row, "net_moment") for row in rows if complete("palmar")(row)]
    palmar_median = nan_median(np.array(palmar_moments)) if palmar_moments else math.nan
    thumb_valley = np.array([_value(row, "net_moment") for row in _valley(rows, "thumb_fingers")])
    thumb_median = nan_median(thumb_valley) if len(thumb_valley) else math.nan
    moment_ratio = (thumb_median / palmar_median if palmar_median > 0 else math.nan)
    return {
        "poses": len(rows),
        "least_net_force": _point(_least(rows, "net_force"), *keys),
        "least_net_force_all_fig2": _point(full, *keys),
        "least_net_force_both_pads": _point(_least(rows, "net_force", complete("palmar")),
                                            *keys),
        "palmar_minimum": _point(palmar, *keys),
        "thumb_fingers_minimum": _point(thumb, *keys),
        "poses_below_c1": len(below),
        "poses_below_c1_both_pads": len(below_both_pads),
        "palmar_valley_poses": len(palmar_valley),
        "palmar_valley_net_force_median": nan_median(forces) if len(forces) else math.nan,
        "palmar_valley_below_c1": valley_below,
        "palmar_median_moment": palmar_median,
        "thumb_fingers_valley_poses": int(len(thumb_valley)),
        "thumb_fingers_valley_moment_median": thumb_median,
        "moment_ratio": moment_ratio,
        # C1 asks 39 of 40 trials under 1.5 N: a search that ends in
        # palmar's valley could hold it only if as many of its poses do.
        "c1_reachable": bool(math.isfinite(valley_below) and valley_below >= 0.975),
        "c3_reachable": bool(math.isfinite(moment_ratio) and moment_ratio <= 0.5),
    }


def best_errors(probe_rows: Iterable[Mapping]) -> dict[tuple[str, str], float]:
    """(experiment, trial) -> the least error of a complete probe of the
    space its experiment searches last (`SPACE_OF_EXPERIMENT`): the best
    grasp its search found (a probe missing a virtual finger is no grasp of
    the space)."""
    best: dict[tuple[str, str], float] = {}
    for row in probe_rows:
        experiment = str(row.get("experiment"))
        if row.get("opposition_space") != SPACE_OF_EXPERIMENT.get(experiment) \
                or _value(row, "complete") != 1.0:
            continue
        key = (experiment, str(row.get("trial")))
        error = _value(row, "error")
        if math.isfinite(error):
            best[key] = min(best.get(key, math.inf), error)
    return best


def optimality_gaps(probe_rows: Iterable[Mapping], least_error: Mapping[str, float]) -> dict:
    """Per experiment: the best error each trial's search found
    (`best_errors`, probes.csv's rows of successful trials) less the
    landscape's least error of that space; median, least and largest, and
    the share of trials within 0.1 N^2 of the least."""
    best = best_errors(probe_rows)
    result = {}
    for experiment, space in SPACE_OF_EXPERIMENT.items():
        floor = least_error.get(space, math.nan)
        gaps = np.array([error - floor for (name, _), error in best.items()
                         if name == experiment])
        if not len(gaps) or not math.isfinite(floor):
            continue
        result[experiment] = {
            "space": space, "landscape_least": floor, "trials": len(gaps),
            "gap_median": nan_median(gaps), "gap_min": float(gaps.min()),
            "gap_max": float(gaps.max()), "within_0.1": float(np.mean(gaps <= 0.1)),
        }
    return result
