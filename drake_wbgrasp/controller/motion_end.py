"""When a resolved-rate motion of the lifted hand ends [ours].

The paper's displacement is "a resolved motion rate control loop" (section
3.3) that carries the contacts "by a small amount in the direction of the
negative error gradient" (section 3). A displacement (or a return to the
best grasp) ends when it is near its targets (`displacement_tolerance`), or
once it has stopped progressing (`stalled`): never while it still follows
its command, however slowly the speed bounds let that command go
(docs/method.md, "Step"). Pure functions over the controller's numbers, so
that they can be tested alone.
"""

from __future__ import annotations

import math

import numpy as np

# A motion stops progressing when the part of its error that one damped
# least-squares solve still carries out (`RateStep.realisable`) is within
# its tolerance (the compromise of targets no motion meets together is
# reached: damped least squares would only creep on); when its joints'
# command, as the bounds let it through, moves slower than this (rad/s: the
# joints it needs at their limits) ...
STALL_JOINT_SPEED = 0.02
# ... or when, over the last STALL_TIME (s), the measured joints carried out
# less than `controller.stall_share` of the motion commanded of them (the
# object or a joint limit blocks them). The command is what the speed
# bounds allow, so a motion that follows it has not stalled.
STALL_TIME = 0.05
# A command reaches the measured positions this many ticks after it is
# written (the plant steps on the command of the controller's previous tick;
# the measurement is at that step's end): the motion measured over a window
# is set against the commands of the ticks this much earlier.
COMMAND_LAG_TICKS = 2


def window(progress: tuple, phase_start: float, command: np.ndarray, measured: np.ndarray,
           period: float) -> tuple:
    """The motion's window after this tick: `progress` (phase_start, ((command,
    measured), ...)) of this phase with this tick's moving joints' command
    and measured positions added, the oldest dropped beyond what `stalled`
    reads; a window of another phase starts afresh."""
    kept = round(STALL_TIME / period) + COMMAND_LAG_TICKS + 1
    history = progress[1] if progress and progress[0] == phase_start else ()
    return phase_start, (*history[-(kept - 1):], (command, measured))


def stalled(progress: tuple, *, step: np.ndarray, realisable: float, tolerance: float,
            elapsed: float, period: float, share: float) -> bool:
    """Whether the motion has stopped progressing (see STALL_TIME).

    Args:
        progress: the motion's `window` after this tick.
        step: this tick's command step of the moving joints, rad.
        realisable: the part of the error the step carries out, m.
        tolerance: the motion's tolerance, m.
        elapsed: time since the phase began, s (no judgement of the joints
            in its first two ticks, while the command gets going).
        period: the controller's period, s.
        share: `controller.stall_share` (0: never on being blocked).
    """
    if realisable < tolerance:
        return True
    if elapsed <= 2 * period:
        return False
    if math.sqrt(step @ step) < STALL_JOINT_SPEED * period:
        return True
    history = progress[1]
    ticks = round(STALL_TIME / period)
    if share <= 0.0 or len(history) < ticks + COMMAND_LAG_TICKS + 1:
        return False
    commanded = history[ticks][0] - history[0][0]
    measured = history[-1][1] - history[COMMAND_LAG_TICKS][1]
    return bool(measured @ commanded < share * (commanded @ commanded))


def displacement_tolerance(targets, config) -> float:
    """How near its targets a displacement ends, m: motion_tolerance at the
    full step (a tenth of it at the defaults), and the same proportion of a
    step the line search has shrunk, so that every step is carried out to
    the same share of its length (the rate law takes the same time to do so
    at any size, ln(step / tolerance) / rate_gain)."""
    if config.step_size <= 0.0:
        return config.motion_tolerance
    longest = max((math.dist(t.p_WQ_target, t.p_WQ_start) for t in targets
                   if t.p_WQ_start is not None), default=config.step_size)
    return config.motion_tolerance * min(1.0, longest / config.step_size)
