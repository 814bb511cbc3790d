"""The grasp search across probes: keep the best grasp, backtrack on a rise.

[paper section 3] Each probe displaces the contacts "by a small amount in the
direction of the negative error gradient". Measured on a real simulation the
error a probe senses is noisy (the hand never lands twice on the same
contacts), and a step can overshoot. [ours] The search therefore works as a
backtracking line search on the measured error (docs/method.md, "Steps that
converge"):

* the best complete grasp seen so far is kept (its error, the probe, and
  what is needed to go back to it);
* a probe whose error exceeds the best by more than the re-grasp noise (the
  spread of the error when a grasp is probed again without moving) sends the
  search back to the best grasp with the step halved;
* a probe that beats the best becomes the best, and the step is restored to
  its full size (a new iterate of the line search);
* a probe within the noise of the best steps on from where it is;
* an incomplete probe (a virtual finger missing) is treated as a rise: it is
  no grasp of the space.

Pure functions over frozen dataclasses, so that the rule can be tested alone.
"""

from __future__ import annotations

import dataclasses
import enum
import math


class Decision(enum.Enum):
    """What the controller does after a probe."""

    STEP = "step"  # displace from this probe's contacts
    BACKTRACK = "backtrack"  # go back to the best grasp, then a smaller step
    HOLD = "hold"  # no step (incomplete, and no best grasp to go back to)


@dataclasses.dataclass(frozen=True)
class BestGrasp:
    """What the controller needs to go back to its best grasp.

    Attributes:
        probe: the probe number of the best grasp.
        error: its measured error (the active space's ε).
        space_index: the opposition space it was measured in.
        q_lift: actuated joint command at the end of its lift (None until
            that lift has ended), rad.
        pending: its displacement targets (region, body index, p_BQ, δ) at
            full step, as the controller computed them at sensing.
        lift_opening, pads_sensed, corners_sensed: its lift's opening and
            where the palm pads and tactile corners were at its sensing (for
            the re-acquisition's fast return).
    """

    probe: int
    error: float
    space_index: int
    q_lift: object = None
    pending: tuple = ()
    lift_opening: object = None
    pads_sensed: object = None
    corners_sensed: object = None


@dataclasses.dataclass(frozen=True)
class SearchState:
    """The line search's memory across probes.

    Attributes:
        best: the best complete grasp of the active space, or None.
        scale: the step's current fraction of its full size, (0, 1].
        space_index: the space the search is in (-1 before the first probe).
        backtracks: how many times the search went back to the best grasp.
    """

    best: BestGrasp | None = None
    scale: float = 1.0
    space_index: int = -1
    backtracks: int = 0


def judge_probe(search: SearchState, *, probe: int, error: float, complete: bool,
                space_index: int, noise: float, shrink: float,
                min_scale: float) -> tuple[Decision, SearchState]:
    """The line search's decision after one probe.

    Args:
        search: the state before this probe.
        probe: this probe's number.
        error: the active space's error this probe measured.
        complete: whether every virtual finger of the space was in touch.
        space_index: the active space; a new space starts a new search.
        noise: the re-grasp noise of the error (a rise up to this is not
            taken as a rise), squared force units, >= 0.
        shrink: the step's factor at each backtrack, in (0, 1).
        min_scale: the smallest step fraction, in (0, 1].

    Returns:
        (decision, the state after this probe). On BACKTRACK the state's best
        grasp is the one to go back to and its scale the step to take from it.
    """
    if space_index != search.space_index:
        search = SearchState(space_index=space_index)
    best = search.best
    if not complete or not math.isfinite(error):
        if best is None:
            return Decision.HOLD, search
        return Decision.BACKTRACK, _shrunk(search, shrink, min_scale)
    if best is None or error < best.error:
        new_best = BestGrasp(probe=probe, error=float(error), space_index=space_index)
        return Decision.STEP, dataclasses.replace(search, best=new_best, scale=1.0)
    if error <= best.error + noise:
        return Decision.STEP, search
    return Decision.BACKTRACK, _shrunk(search, shrink, min_scale)


def _shrunk(search: SearchState, shrink: float, min_scale: float) -> SearchState:
    return dataclasses.replace(search, scale=max(min_scale, search.scale * shrink),
                               backtracks=search.backtracks + 1)


def remember(search: SearchState, probe: int, **what) -> SearchState:
    """Fills in what the best grasp needs (its targets at sensing, its lift's
    end), if `probe` is the best one; otherwise returns `search` unchanged."""
    best = search.best
    if best is None or best.probe != probe:
        return search
    return dataclasses.replace(search, best=dataclasses.replace(best, **what))
