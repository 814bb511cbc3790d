"""The probe (regrasp) state machine of paper sections 3 and 3.3, as pure data
and pure functions, kept out of the LeafSystem so that it can be read and
tested alone.

A probe: close until light contact (the palm first, then the fingers: proximal
to distal, paper section 4.3); sense; compute the displacement of the active
opposition space's contacts; lift off; displace; and close again, which is the
next probe's re-acquisition.
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np


class Mode(enum.IntEnum):
    """Phases of a probe."""

    APPROACH_PALM = 0  # the arm brings both palm pads to light contact
    CLOSE_FINGERS = 1  # every hand joint closes until what it moves touches
    LIFT = 2  # the palm backs off along its normal, the hand opens
    DISPLACE = 3  # resolved-rate motion of the moving contacts by delta x
    DONE = 4  # all probes taken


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
    """

    probe: int
    time: float
    space_index: int
    regions: tuple[str, ...]
    positions: np.ndarray
    normals: np.ndarray
    forces: np.ndarray
    displacements: np.ndarray


@dataclasses.dataclass(frozen=True)
class MotionTarget:
    """A point fixed on a body that a resolved-rate motion drives to a target.

    Attributes:
        region: tactile region name (for logs).
        body_index: index of the body carrying the point.
        p_BQ: the point in the body's frame, m.
        p_WQ_target: where the point should go, world, m.
    """

    region: str
    body_index: int
    p_BQ: np.ndarray
    p_WQ_target: np.ndarray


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
        lift_opening: how far each hand joint opened in this probe's LIFT
            (signed, sensed command less lift goal), rad.
        return_goal: where the hand joints return to fast before closing
            (None: no fast return, as at the first probe), rad.
        approach_fast: how far the palm may approach fast before slowing
            down (0 at the first probe and after a displacement that ended
            touching), m.
        pads_sensed: (2, 3) where the palm pads' points were at sensing,
            world, m.
        corners_sensed: (R, 8, 3) every tactile region's corners at
            sensing, world, m.
        approach_travel: how far the palm has approached so far, m.
        best_error: the smallest largest-point error of this DISPLACE so
            far, m, and best_time when it was reached, s (stall detection).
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
    return_goal: np.ndarray | None = None
    approach_fast: float = 0.0
    approach_travel: float = 0.0
    pads_sensed: np.ndarray | None = None
    corners_sensed: np.ndarray | None = None
    best_error: float = float("inf")
    best_time: float = 0.0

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


def proximal_joints(joint_region_mask: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(J, J) bool: entry [b, a] when closing joint a is proximal to closing
    joint b in the same chain (a moves every region b moves, and more)."""
    J = joint_region_mask.shape[0]
    result = np.zeros((J, J), dtype=bool)
    for a in range(J):
        for b in range(J):
            if a == b or direction[a] == 0 or direction[b] == 0:
                continue
            ra, rb = joint_region_mask[a], joint_region_mask[b]
            result[b, a] = rb.any() and bool(np.all(ra >= rb)) and ra.sum() > rb.sum()
    return result


def closing_step(qa_command: np.ndarray, stopped: np.ndarray, direction: np.ndarray,
                 limit: np.ndarray, rate, dt: float,
                 proximal: np.ndarray | None = None, *,
                 return_goal: np.ndarray | None = None,
                 return_rate=0.0) -> tuple[np.ndarray, np.ndarray]:
    """One step of the closing law [ours].

    Every joint with a closing direction advances at `rate` toward `limit`
    unless it has stopped, and (when `proximal` is given) only once every
    joint proximal to it in its chain has stopped: each finger closes from
    its base outward, so that a straight finger first lays its proximal
    phalanx on the object and then wraps (the paper's proximal-to-distal
    order, section 4.3, inside one finger). A joint stops for good when it
    reaches its limit.

    `rate` and `return_rate` are per joint (rad/s; an array, or one number
    for all).

    Re-acquisition [ours]: with `return_goal` given, a joint short of its
    goal (back through its lift's opening, less a slow zone: see
    `reacquire_goal`) first returns to it at `return_rate`, and only then
    closes at `rate`; all joints together and still guarded. Returning
    through space the same joint just opened through is what makes the
    faster rate safe; the slow zone is where the object is. The base-outward
    order is not needed then: it made the wrap at the first probe, and the
    return brings the finger back into that shape.

    Returns:
        (new command, new stopped flags).
    """
    active = (direction != 0) & ~stopped
    returning = np.zeros_like(active)
    if return_goal is not None:
        returning = active & (direction * (return_goal - qa_command) > 0)
    moving = active & ~returning
    if proximal is not None:
        moving &= ~(proximal & ~stopped[None, :]).any(axis=1)
    step = np.where(moving, direction * rate * dt, 0.0)
    new = qa_command + step
    if returning.any():
        new = np.where(returning, return_step(qa_command, direction, return_goal,
                                              return_rate, dt, stopped), new)
    at_limit = moving & (direction * (new - limit) >= 0)
    new = np.where(at_limit, limit, new)
    return new, stopped | at_limit


def reacquire_goal(qa_now: np.ndarray, lift_opening: np.ndarray, direction: np.ndarray,
                   slow_zone) -> np.ndarray:
    """Where each closing joint returns fast to on the next probe [ours]:
    from where the displacement left it, back through the opening of the
    lift, less `slow_zone` (rad, per joint or one for all). Joints that
    opened less than the slow zone get a goal behind them, so they close
    slowly from where they are."""
    return qa_now + lift_opening - direction * slow_zone


def ramped_return_rate(qa_command: np.ndarray, return_goal: np.ndarray, base_rate,
                       max_rate, ramp_time: float) -> np.ndarray:
    """The fast return's per-joint rate [ours], rad/s: `base_rate` plus
    the angle still to go over `ramp_time`, at most `max_rate`. Far from its
    goal a joint returns at `max_rate`; over its last ticks it slows down
    to `base_rate` (the rate whose tick travel the slow zone is sized for),
    so the return arrives slowly however far it came. `ramp_time` 0: the
    base rate throughout."""
    base_rate = np.asarray(base_rate, dtype=float)
    if base_rate.shape != qa_command.shape:
        base_rate = np.broadcast_to(base_rate, qa_command.shape)
    if ramp_time <= 0.0:
        return base_rate
    remaining = np.abs(return_goal - qa_command)
    return np.minimum(max_rate, base_rate + remaining / ramp_time)


def return_step(qa_command: np.ndarray, direction: np.ndarray, return_goal: np.ndarray,
                return_rate, dt: float, blocked: np.ndarray) -> np.ndarray:
    """One step of the fast return [ours]: every closing joint that is not
    blocked and is short of `return_goal` moves toward it at `return_rate`
    (rad/s, per joint or one for all),
    never past it; the others keep their command."""
    returning = (direction != 0) & ~blocked & (direction * (return_goal - qa_command) > 0)
    remaining = np.abs(return_goal - qa_command)
    step = direction * np.minimum(return_rate * dt, remaining)
    return np.where(returning, qa_command + step, qa_command)


def joints_blocked(touching_regions: np.ndarray, joint_region_mask: np.ndarray) -> np.ndarray:
    """A joint is blocked when any tactile region it moves is touching.

    [ours] The closing law: a proximal phalanx that touches stops its joint
    while the more distal joints go on closing, so fingers wrap (as an
    under-actuated hand's breakaway clutch would); a fingertip that touches
    first stops the whole finger.

    Args:
        touching_regions: (R,) bool.
        joint_region_mask: (J, R) bool, joint j moves region r.
    """
    return (joint_region_mask & touching_regions[None, :]).any(axis=1)


def palm_approach_done(time_now: float, phase_start: float, touching_pads: int,
                       first_touch: float, *, settle_time: float,
                       max_time: float) -> bool:
    """The palm's guarded approach ends when both pads touch, when the second
    pad has not come after `settle_time` of pivoting about the first, or after
    `max_time` [ours]."""
    if touching_pads >= 2:
        return True
    if first_touch >= 0 and time_now - first_touch >= settle_time:
        return True
    return time_now - phase_start >= max_time


def next_mode(mode: Mode, *, probes_done: int, probes_total: int) -> Mode:
    """The order of the phases; DONE once every probe is taken."""
    if mode == Mode.APPROACH_PALM:
        return Mode.CLOSE_FINGERS
    if mode == Mode.CLOSE_FINGERS:
        return Mode.DONE if probes_done >= probes_total else Mode.LIFT
    if mode == Mode.LIFT:
        return Mode.DISPLACE
    if mode == Mode.DISPLACE:
        return Mode.APPROACH_PALM
    return Mode.DONE
