"""The closing law: how the hand's joints close, return and wrap [ours].

The paper says only that "the fingers close until they lightly make contact
with the object" (section 3). This module is the project's reading of it, as
pure functions over joint arrays so that it can be tested alone:

* each finger closes from its base outward (`closing_step`), the paper's
  proximal-to-distal order inside one finger (section 4.3);
* a joint stops once a tactile region it moves touches (`joints_blocked`);
* a finger whose distal joint was stopped by a segment short of its tip keeps
  curling that joint while the touching segments roll on the object
  (`wrap_rates`), so that the designated contacts of the thumb-fingers space
  (the fingertips) are reached where the joint limits allow;
* on every probe after the first the joints first return fast through the
  space the lift just opened (`reacquire_goal`, `ramped_return_rate`,
  `return_step`).
"""

from __future__ import annotations

import itertools

import numpy as np

# [ours] A wrap that would close the distal joint slower than this fraction of
# its closing rate has run out of freedom (every joint held by a touching
# segment): the finger stops there.
WRAP_MIN_FRACTION = 0.05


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


def comply(qa_command: np.ndarray, measured: np.ndarray, direction: np.ndarray,
           blocked: np.ndarray, press: float, lower: np.ndarray, upper: np.ndarray,
           exempt: np.ndarray | None = None) -> np.ndarray:
    """The command with every held joint at most `press` (rad) past where it
    is measured [ours]: a closing joint whose guard is tripped (`blocked`,
    and not `exempt`) that the object pushes open complies, its command
    following it. When the object lets it go it then closes by `press`,
    within what the closing law allows in a tick, instead of snapping back to
    where it was held with nothing to stop it (a little fingertip closed
    0.044 rad in one 10 ms step that way, 3 mm into the object:
    docs/tuning.md, "The stall rule").

    Args:
        qa_command, measured: (J,) the command and the measured positions.
        direction: (J,) the closing directions (0: does not close).
        blocked: (J,) the joints whose guard is tripped.
        press: how far past where it is a held joint holds, rad.
        lower, upper: (J,) the command's limits.
        exempt: (J,) joints left as they are (a finger that wraps), or None.
    """
    held = (measured + direction * press).clip(lower, upper)
    pushed = blocked & (direction * (qa_command - held) > 0.0)
    if exempt is not None:
        pushed &= ~exempt
    return np.where(pushed, held, qa_command) if pushed.any() else qa_command


def end_return(return_goal: np.ndarray, qa_command: np.ndarray, direction: np.ndarray,
               blocked: np.ndarray) -> np.ndarray:
    """The fast return's goals with every closing joint whose guard is
    tripped put behind it for good [ours]: the return runs through the space
    the lift has just opened, and a joint that meets the object on its way
    back has found the object in that space. It returns no further (a
    contact that comes and goes would otherwise let it surge back at the
    return's rate each time it is let go, a ring fingertip 3.6 mm into the
    object while the palm pivoted); CLOSE_FINGERS closes it from where it
    is, at the closing law's rate."""
    behind = qa_command - direction
    return np.where(blocked & (direction != 0), behind, return_goal)


def digit_mask(on, digits, joints: int) -> np.ndarray | None:
    """(joints,) bool: the joints of the digits flagged in `on` (per digit,
    as `digits`: (its joints, its tip)), or None if none is flagged."""
    if not any(on):
        return None
    mask = np.zeros(joints, dtype=bool)
    for flagged, (members, _) in zip(on, digits, strict=True):
        if flagged:
            mask[list(members)] = True
    return mask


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


def _project_onto_halfspaces(target: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """argmin |x - target|² subject to rows @ x <= 0 (a few rows, a few
    unknowns): every set of active rows is tried, the feasible minimiser with
    the smallest objective wins (exact for these sizes; at most 2^rows)."""
    if rows.shape[0] == 0 or np.all(rows @ target <= 0.0):
        return target
    best, best_cost = np.zeros_like(target), float(target @ target)
    count = rows.shape[0]
    for size in range(1, count + 1):
        for active in itertools.combinations(range(count), size):
            block = rows[list(active)]
            # Projection of target onto the null space of the active rows.
            candidate = target - np.linalg.pinv(block) @ (block @ target)
            if np.all(rows @ candidate <= 1e-12):
                cost = float((candidate - target) @ (candidate - target))
                if cost < best_cost:
                    best, best_cost = candidate, cost
    return best


def wrap_rates(closing_rates: np.ndarray, direction: np.ndarray,
               normal_rows: np.ndarray) -> np.ndarray | None:
    """The joint rates of a finger that wraps on after a segment touched.

    [ours] The finger's joints would close at `closing_rates` (rad/s, along
    `direction`); each touching segment c gives one row n_cᵀ J_c of
    `normal_rows` (its sensed normal, into the object, times the Jacobian of
    its sensed contact point with respect to the finger's joints). The rates
    are the closest to closing that press no touching segment further in:
    minimise |q̇ - q̇_close|² subject to n_cᵀ J_c q̇ ≤ 0 (a segment may roll
    or lift off, not push in). With one segment touching a two-joint finger
    this rolls the segment on its contact: the base joint opens while the
    distal one curls on and brings the tip down.

    Args:
        closing_rates: (n,) the finger's joints' closing rates, rad/s, > 0.
        direction: (n,) +1/-1 the closing direction of each joint.
        normal_rows: (c, n) one row per touching segment, m/rad.

    Returns:
        (n,) the rates, rad/s; None when the distal (last) joint would close
        slower than WRAP_MIN_FRACTION of its rate: the finger is done.
    """
    closing = np.asarray(direction, dtype=float) * np.asarray(closing_rates, dtype=float)
    rates = _project_onto_halfspaces(closing, np.asarray(normal_rows, dtype=float))
    if direction[-1] * rates[-1] < WRAP_MIN_FRACTION * abs(closing[-1]):
        return None
    return rates
