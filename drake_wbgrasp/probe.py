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
        qa_rate: commanded actuated joint rates, rad/s (fed forward as the
            desired velocity).
        lift_goal: where the hand joints open to during LIFT, rad.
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
    qa_rate: np.ndarray | None = None
    lift_goal: np.ndarray | None = None

    def __deepcopy__(self, memo):
        # Immutable by construction (arrays are never written in place), so
        # Drake's state copies need not copy anything.
        return self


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
                 limit: np.ndarray, rate: float, dt: float,
                 proximal: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One step of the closing law [ours].

    Every joint with a closing direction advances at `rate` toward `limit`
    unless it has stopped, and (when `proximal` is given) only once every
    joint proximal to it in its chain has stopped: each finger closes from
    its base outward, so that a straight finger first lays its proximal
    phalanx on the object and then wraps (the paper's proximal-to-distal
    order, section 4.3, inside one finger). A joint stops for good when it
    reaches its limit.

    Returns:
        (new command, new stopped flags).
    """
    moving = (direction != 0) & ~stopped
    if proximal is not None:
        moving &= ~(proximal & ~stopped[None, :]).any(axis=1)
    step = np.where(moving, direction * rate * dt, 0.0)
    new = qa_command + step
    at_limit = moving & (direction * (new - limit) >= 0)
    new = np.where(at_limit, limit, new)
    return new, stopped | at_limit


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
