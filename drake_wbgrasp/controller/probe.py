"""The probe (regrasp) state machine of paper sections 3 and 3.3, as pure data
and pure functions, kept out of the LeafSystem so that it can be read and
tested alone.

A probe: close until light contact (the palm first, then the fingers: proximal
to distal, paper section 4.3); sense; if a virtual finger of the active space
has no member in touch, let go and close again (a bounded number of times);
judge the grasp against the best one so far (`search`); compute the
displacement of the active opposition space's contacts; lift off; go back to
the best grasp if the search says so; displace; and close again, which is the
next probe's re-acquisition.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable

import numpy as np


class Mode(enum.IntEnum):
    """Phases of a probe."""

    APPROACH_PALM = 0  # the arm brings both palm pads to light contact
    CLOSE_FINGERS = 1  # every hand joint closes until what it moves touches
    LIFT = 2  # the palm backs off along its normal, the hand opens
    DISPLACE = 3  # resolved-rate motion of the moving contacts by delta x
    DONE = 4  # all probes taken
    RETURN_TO_BEST = 5  # the palm and hand go back to the best grasp's lift
    HUG = 6  # a two-armed robot's arm closes its forearm toward its midline


@dataclasses.dataclass(frozen=True)
class ProbeSnapshot:
    """What the controller sensed and decided at one probe.

    Attributes:
        probe: probe number, from 1.
        time: sim time of sensing, s.
        space_index: index of the active opposition space.
        regions: names of the regions in contact (force above threshold).
        positions: (k, 3) their contact positions, world, m.
        normals: (k, 3) their unit normals (robot into object), world.
        forces: (k,) their contact force magnitudes, N.
        displacements: (k, 3) the displacement each region was asked to make
            (zero for regions outside the active space), m.
        complete: every virtual finger of the active space had a member in
            touch.
        missing: the active space's member regions not in touch.
        attempts: how many times the hand let go and closed again before
            this sensing because a virtual finger was missing.
        space_error: the active space's error eps = f'f + m'm / L^2.
        decision: what the search did next ("step", "backtrack", "hold").
        step_scale: the step's fraction of its full size.
        step_length: the longest displacement asked of a virtual finger, m.
        executed_before: how far the displacement that followed the
            previous probe carried its point asked to move most, along that
            point's commanded displacement, m (0 at the first probe and
            after a probe that did not step: `executed_length`).
        moment_share: the moment law's share of the step (see
            `grasp_math.RegraspStep.moment_share`; 0 when the decision is
            not a step from here).
        best_probe, best_error: the search's best grasp after this probe
            (0 and 0.0 while there is none).
    """

    probe: int
    time: float
    space_index: int
    regions: tuple[str, ...]
    positions: np.ndarray
    normals: np.ndarray
    forces: np.ndarray
    displacements: np.ndarray
    complete: bool = True
    missing: tuple[str, ...] = ()
    attempts: int = 0
    space_error: float = float("nan")
    decision: str = "step"
    step_scale: float = 1.0
    step_length: float = 0.0
    executed_before: float = 0.0
    moment_share: float = 0.0
    best_probe: int = 0
    best_error: float = 0.0


@dataclasses.dataclass(frozen=True)
class MotionTarget:
    """A point fixed on a body that a resolved-rate motion drives to a target.

    Attributes:
        region: tactile region name (for logs).
        body_index: index of the body carrying the point.
        p_BQ: the point in the body's frame, m.
        p_WQ_target: where the point should go, world, m.
        p_WQ_start: where it was when the motion was asked for, world, m
            (None where the motion's length is not measured).
    """

    region: str
    body_index: int
    p_BQ: np.ndarray
    p_WQ_target: np.ndarray
    p_WQ_start: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class ControllerState:
    """The whole mutable state of the grasp controller (kept in the Context).

    Immutable: every update builds a new one, so copying it is free.

    Attributes:
        mode: the phase.
        phase_start: sim time the phase began, s.
        qa_command: commanded actuated joint positions, rad.
        probes_done: probes sensed so far.
        stopped: per actuated joint, whether it has stopped closing this
            probe (only hand joints close).
        first_palm_touch: sim time a palm pad first touched in this approach,
            or -1.
        targets: resolved-rate targets of the current LIFT or DISPLACE.
        pending: displacement targets to apply after LIFT, as (region,
            body_index, p_BQ, delta) tuples.
        last_probe: the last probe's snapshot, or None.
        space_error: the active space's error at the last probe.
        lift_goal: where the hand joints open to during LIFT, rad.
        return_opening: how far each hand joint returns on the next
            re-acquisition (this lift's opening; the best grasp's after a
            backtrack), rad.
        lift_opening: how far each hand joint opened in this probe's LIFT
            (signed, sensed command less lift goal), rad.
        return_goal: where the hand joints return to fast before closing
            (None: no fast return, as at the first probe), rad.
        approach_fast: how far the palm may approach fast before slowing
            down (0 at the first probe and after a displacement that ended
            touching), m; (S,) one per hand on a two-handed robot.
        pads_sensed: (2, 3) where the palm pads' points were at sensing,
            world, m; (S, 2, 3) on a two-handed robot.
        corners_sensed: (R, 8, 3) every tactile region's corners at
            sensing, world, m.
        approach_travel: how far the palm has approached so far, m.
        best_error: the smallest largest-point error of this DISPLACE (or
            RETURN_TO_BEST) so far, m, and best_time when it was reached, s.
        progress: (phase_start, ((best_error, allowed), ...)) over the
            motion's last ticks, `allowed` how far its bounds let its worst
            point move that tick, m (`phases.Phases._stalled`); a window of
            another phase is ignored.
        attempts: re-acquisitions of this probe so far (a virtual finger
            was missing at sensing).
        search: the line search's state (`search.SearchState`).
        touch_points: regions felt in this closing, as (region index,
            body index, p_BQ, n_W) at first touch (for the wrap).
        wrapping: per digit, whether it wraps on after a segment touched.
        after_return: the displacement targets to take once RETURN_TO_BEST
            has brought the hand back.
        decision: the search's decision at the last probe ("step",
            "backtrack", "hold").
        reacquiring: this lift lets go to close again (a virtual finger was
            missing): no displacement follows.
        space_index: the opposition space of the last sensing (the
            sequencer may have moved on to the next probe's).
        executed_length: how far the last displacement since sensing
            carried its point asked to move most (`executed_length`), m.
        sides: a two-handed robot's re-acquisition: each hand's own state
            (`twoarm_phases.TwoArmPhases`; empty otherwise).
    """

    mode: Mode
    phase_start: float
    qa_command: np.ndarray
    probes_done: int = 0
    stopped: np.ndarray | None = None
    first_palm_touch: float = -1.0
    targets: tuple[MotionTarget, ...] = ()
    pending: tuple = ()
    last_probe: ProbeSnapshot | None = None
    space_error: float = float("nan")
    lift_goal: np.ndarray | None = None
    lift_opening: np.ndarray | None = None
    return_opening: np.ndarray | None = None
    return_goal: np.ndarray | None = None
    approach_fast: float = 0.0
    approach_travel: float = 0.0
    pads_sensed: np.ndarray | None = None
    corners_sensed: np.ndarray | None = None
    best_error: float = float("inf")
    best_time: float = 0.0
    progress: tuple = ()
    attempts: int = 0
    search: object = None
    touch_points: tuple = ()
    wrapping: tuple = ()
    after_return: tuple = ()
    decision: str = "step"
    reacquiring: bool = False
    space_index: int = 0
    executed_length: float = 0.0
    sides: tuple = ()

    def __deepcopy__(self, memo):
        # Immutable by construction (arrays are never written in place), so
        # Drake's state copies need not copy anything.
        return self

    def evolve(self, **changes) -> ControllerState:
        """A copy with `changes`: dataclasses.replace without its field-by-
        field checks (it runs several times per controller tick, 100 Hz)."""
        unknown = changes.keys() - self.__dict__.keys()
        if unknown:
            raise TypeError(f"ControllerState has no field {sorted(unknown)[0]!r}")
        new = object.__new__(ControllerState)
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new


def palm_approach_done(time_now: float, phase_start: float, touching_pads: int,
                       first_touch: float, *, settle_time: float,
                       max_time: float, pressed: bool = False) -> bool:
    """The palm's guarded approach ends when both pads touch, when a region
    presses harder than the guard (`pressed`), when the second pad has not
    come after `settle_time` of pivoting about the first, or after
    `max_time` [ours]."""
    if touching_pads >= 2 or pressed:
        return True
    if first_touch >= 0 and time_now - first_touch >= settle_time:
        return True
    return time_now - phase_start >= max_time


def next_mode(mode: Mode, *, probes_done: int, probes_total: int,
              backtrack: bool = False) -> Mode:
    """The order of the phases; DONE once every probe is taken; a lift that
    backtracks goes back to the best grasp before it displaces."""
    if mode == Mode.APPROACH_PALM:
        return Mode.CLOSE_FINGERS
    if mode == Mode.CLOSE_FINGERS:
        return Mode.DONE if probes_done >= probes_total else Mode.LIFT
    if mode == Mode.LIFT:
        return Mode.RETURN_TO_BEST if backtrack else Mode.DISPLACE
    if mode in (Mode.RETURN_TO_BEST, Mode.DISPLACE):
        return Mode.DISPLACE if mode == Mode.RETURN_TO_BEST else Mode.APPROACH_PALM
    return Mode.DONE


def executed_length(targets, p_WQ_end) -> float:
    """How far a displacement carried the point asked to move most: its
    actual displacement projected on its commanded one, m [ours: the measure
    of issue 24, "the displacement actually carried out by the point that
    was asked to move most"]. 0 when no target has a start.

    Args:
        targets: the motion's `MotionTarget`s.
        p_WQ_end: (k, 3) where each target's point ended, world, m.
    """
    best, length = -1.0, 0.0
    for target, end in zip(targets, p_WQ_end, strict=True):
        if target.p_WQ_start is None:
            continue
        commanded = np.asarray(target.p_WQ_target) - target.p_WQ_start
        size = float(np.linalg.norm(commanded))
        if size > best:
            best = size
            length = float((np.asarray(end) - target.p_WQ_start) @ commanded / size) \
                if size > 0.0 else 0.0
    return length


@dataclasses.dataclass
class Tick:
    """One controller tick's inputs.

    Attributes:
        time: sim time, s.
        q: the robot's measured generalized positions (plant order), rad.
        measured: the measured actuated positions, rad.
        force: (R,) contact force on each tactile region, N.
        touching: (R,) force above the light-contact threshold.
        space_index: the sequencer's active opposition space.
        contacts: returns ((R, 3) positions, (R, 3) normals) of the tactile
            regions (evaluated only when a phase needs them; the normals
            visit the contact surfaces' faces).
        positions_only: returns (R, 3) positions alone (cheap).
    """

    time: float
    q: np.ndarray
    measured: np.ndarray
    force: np.ndarray
    touching: np.ndarray
    space_index: int
    contacts: Callable[[], tuple[np.ndarray, np.ndarray]]
    positions_only: Callable[[], np.ndarray] | None = None

    def positions(self) -> tuple[np.ndarray, None]:
        """The regions' contact positions, (R, 3), m, without the normals."""
        if self.positions_only is None:
            return self.contacts()[0], None
        return self.positions_only(), None

    @property
    def felt(self) -> np.ndarray:
        """(R,) regions with any contact force: the closing guard trips on
        these, not only on light contact (a phalanx's box corner 1.4 mm into
        the object can bear less than the light-contact threshold)."""
        return self.force > 0.0
