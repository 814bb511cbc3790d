"""The probe state machine's and the sequencer's pure functions."""

import math

import numpy as np
import pytest

from drake_wbgrasp.controller.probe import ControllerState, Mode, next_mode, palm_approach_done
from drake_wbgrasp.controller.sequencer import convergence_step, fixed_stage
from drake_wbgrasp.grasp.closing import (
    closing_step,
    joints_blocked,
    proximal_joints,
    ramped_return_rate,
    reacquire_goal,
    return_step,
)
from drake_wbgrasp.scenario.controller_config import ControllerConfig


def test_phases_cycle_and_end_after_the_last_probe():
    """APPROACH -> CLOSE -> LIFT -> DISPLACE -> APPROACH, and CLOSE -> DONE at the last probe."""
    assert next_mode(Mode.APPROACH_PALM, probes_done=0, probes_total=3) == Mode.CLOSE_FINGERS
    assert next_mode(Mode.CLOSE_FINGERS, probes_done=1, probes_total=3) == Mode.LIFT
    assert next_mode(Mode.LIFT, probes_done=1, probes_total=3) == Mode.DISPLACE
    assert next_mode(Mode.DISPLACE, probes_done=1, probes_total=3) == Mode.APPROACH_PALM
    assert next_mode(Mode.CLOSE_FINGERS, probes_done=3, probes_total=3) == Mode.DONE


def test_closing_moves_only_free_joints_and_stops_at_limits():
    """Joints close at the rate toward their limit; stopped or non-closing joints stay put."""
    q = np.array([0.0, 0.0, 0.5, 1.0])
    stopped = np.array([False, True, False, False])
    direction = np.array([1.0, 1.0, -1.0, 0.0])
    limit = np.array([1.0, 1.0, 0.49, 1.0])
    new, new_stopped = closing_step(q, stopped, direction, limit, rate=2.0, dt=0.01)
    np.testing.assert_allclose(new, [0.02, 0.0, 0.49, 1.0])
    assert new_stopped.tolist() == [False, True, True, False]


def test_distal_joint_waits_for_its_proximal_joint():
    """With the proximal order, a finger's middle joint closes only once its base has stopped."""
    # joint 0 moves regions {0, 1}; joint 1 moves region {1}: 0 is proximal to 1.
    mask = np.array([[True, True], [False, True]])
    direction = np.array([1.0, 1.0])
    proximal = proximal_joints(mask, direction)
    assert proximal.tolist() == [[False, False], [True, False]]
    q = np.zeros(2)
    limit = np.ones(2)
    new, _ = closing_step(q, np.array([False, False]), direction, limit, 1.0, 0.1, proximal)
    np.testing.assert_allclose(new, [0.1, 0.0])
    new, _ = closing_step(q, np.array([True, False]), direction, limit, 1.0, 0.1, proximal)
    np.testing.assert_allclose(new, [0.0, 0.1])


def test_a_touching_region_blocks_every_joint_that_moves_it():
    """A proximal phalanx touching stops its joint but not the distal ones."""
    mask = np.array([[True, True, True], [False, True, True], [False, False, True]])
    touching = np.array([True, False, False])
    assert joints_blocked(touching, mask).tolist() == [True, False, False]
    touching = np.array([False, False, True])
    assert joints_blocked(touching, mask).tolist() == [True, True, True]


def test_palm_approach_ends_on_two_pads_settle_or_timeout():
    """Two pads end it at once; one pad after the settle time; none after the time limit."""
    kw = dict(settle_time=0.15, max_time=0.6)
    assert palm_approach_done(0.1, 0.0, 2, 0.05, **kw)
    assert not palm_approach_done(0.1, 0.0, 1, 0.05, **kw)
    assert palm_approach_done(0.21, 0.0, 1, 0.05, **kw)
    assert not palm_approach_done(0.5, 0.0, 0, -1.0, **kw)
    assert palm_approach_done(0.6, 0.0, 0, -1.0, **kw)


def test_fixed_schedule_is_the_papers_switch():
    """Probes 1-20 in stage 0, 21 on in stage 1 (paper section 5.3)."""
    assert [fixed_stage(p, [20]) for p in (1, 20, 21, 40)] == [0, 0, 1, 1]
    assert fixed_stage(5, []) == 0


def test_convergence_schedule_hands_over_after_patience_probes():
    """The stage advances once the error has not improved for `patience` probes."""
    stage, best, stale = 0, math.inf, 0
    kw = dict(num_stages=2, relative_improvement=0.05, patience=2)
    for error in (4.0, 3.0, 2.99, 2.98):
        stage, best, stale = convergence_step(stage, best, stale, error, **kw)
    assert stage == 1 and math.isinf(best)
    # The last stage never hands over.
    for error in (1.0, 1.0, 1.0, 1.0):
        stage, best, stale = convergence_step(stage, best, stale, error, **kw)
    assert stage == 1


def test_closing_rates_may_differ_per_joint():
    """A per-joint rate array moves each joint at its own rate."""
    q = np.zeros(3)
    direction = np.array([1.0, 1.0, -1.0])
    new, _ = closing_step(q, np.zeros(3, dtype=bool), direction, np.array([1.0, 1.0, -1.0]),
                          rate=np.array([1.0, 2.0, 3.0]), dt=0.01)
    np.testing.assert_allclose(new, [0.01, 0.02, -0.03])


def test_fast_return_then_slow_close_without_the_proximal_wait():
    """Short of its return goal a joint moves at the return rate, never past the goal, and
    ignores the base-outward order; past it, the base-outward closing law applies."""
    mask = np.array([[True, True], [False, True]])
    direction = np.array([1.0, 1.0])
    proximal = proximal_joints(mask, direction)
    limit = np.ones(2)
    goal = np.array([0.5, 0.03])
    q = np.zeros(2)
    stopped = np.zeros(2, dtype=bool)
    new, _ = closing_step(q, stopped, direction, limit, 1.0, 0.01, proximal,
                          return_goal=goal, return_rate=5.0)
    # Both return together (the distal does not wait), the distal stops at its goal.
    np.testing.assert_allclose(new, [0.05, 0.03])
    new, _ = closing_step(new, stopped, direction, limit, 1.0, 0.01, proximal,
                          return_goal=goal, return_rate=5.0)
    # The distal joint is at its goal: it now waits for its base, which still returns.
    np.testing.assert_allclose(new, [0.10, 0.03])
    at_goal = np.array([0.5, 0.03])
    new, _ = closing_step(at_goal, stopped, direction, limit, 1.0, 0.01, proximal,
                          return_goal=goal, return_rate=5.0)
    np.testing.assert_allclose(new, [0.51, 0.03])


def test_return_step_is_guarded_and_never_overshoots():
    """A blocked joint does not return; the others move at most rate*dt, at most to the goal."""
    q = np.array([0.0, 0.0, 0.0, 0.2])
    direction = np.array([1.0, 1.0, -1.0, 0.0])
    goal = np.array([0.02, 1.0, -1.0, 1.0])
    blocked = np.array([False, True, False, False])
    new = return_step(q, direction, goal, 5.0, 0.01, blocked)
    np.testing.assert_allclose(new, [0.02, 0.0, -0.05, 0.2])


def test_ramped_return_is_fast_far_away_and_arrives_at_the_base_rate():
    """The rate is base + remaining / ramp time, capped at the maximum; 0 ramp time gives the
    base rate; a return driven by it reaches its goal without overshoot, its last steps at
    no more than twice the base rate, and in fewer ticks than at the base rate alone."""
    base, fastest, ramp, dt = np.array([4.0, 2.0]), 12.0, 0.03, 0.01
    q, goal = np.array([0.0, 0.0]), np.array([1.4, 0.01])
    rate = ramped_return_rate(q, goal, base, fastest, ramp)
    np.testing.assert_allclose(rate, [12.0, 2.0 + 0.01 / 0.03])
    np.testing.assert_allclose(ramped_return_rate(q, goal, base, fastest, 0.0), base)
    direction, blocked = np.array([1.0, 1.0]), np.zeros(2, dtype=bool)
    ticks, last = 0, None
    while np.any(q < goal - 1e-12):
        rates = ramped_return_rate(q, goal, base, fastest, ramp)
        new = return_step(q, direction, goal, rates, dt, blocked)
        assert np.all(new <= goal + 1e-12)
        last, q = (new - q) / dt, new
        ticks += 1
        assert ticks < 100
    assert last[0] <= 2 * base[0]
    assert ticks < int(np.ceil(1.4 / (base[0] * dt)))


def test_reacquire_goal_undoes_the_lift_less_the_slow_zone():
    """Goal = where the joint is + its lift opening - slow zone, in the closing direction."""
    qa_now = np.array([0.2, 1.0, 0.3])
    opening = np.array([0.5, -0.4, 0.0])  # signed: sensed command less lift goal
    direction = np.array([1.0, -1.0, 0.0])
    goal = reacquire_goal(qa_now, opening, direction, np.array([0.1, 0.2, 0.0]))
    np.testing.assert_allclose(goal, [0.6, 0.8, 0.3])


def test_controller_state_evolve_copies_and_rejects_unknown_fields():
    """evolve is a replace: a new object, the old one untouched, unknown fields refused."""
    s = ControllerState(mode=Mode.LIFT, phase_start=1.0, qa_command=np.zeros(2))
    t = s.evolve(probes_done=3, phase_start=2.0)
    assert (s.probes_done, s.phase_start) == (0, 1.0)
    assert (t.probes_done, t.phase_start, t.mode) == (3, 2.0, Mode.LIFT)
    with pytest.raises(TypeError, match="no_such_field"):
        s.evolve(no_such_field=1)


def test_a_motion_stalls_only_once_it_has_stopped_progressing():
    """motion_end.stalled: at once when the realisable error is within the
    tolerance; never on the joints in the first two ticks; when the command
    barely moves (STALL_JOINT_SPEED); when, over STALL_TIME, the measured
    joints carried out less than stall_share of the command of
    COMMAND_LAG_TICKS earlier (and not before the window is full), however
    small that command; never on that at share 0."""
    from drake_wbgrasp.controller import motion_end

    period = 0.01
    ticks = round(motion_end.STALL_TIME / period)
    lag = motion_end.COMMAND_LAG_TICKS

    def run(measured_share, *, share=0.1, speed=1e-3, ticks_run=ticks + lag + 1):
        """The window after a motion commanded at `speed` rad a tick whose
        joints carried out `measured_share` of it, `lag` ticks late."""
        progress = ()
        for k in range(ticks_run):
            command = np.array([speed * k])
            measured = np.array([measured_share * speed * max(k - lag, 0)])
            progress = motion_end.window(progress, 0.0, command, measured, period)
        return motion_end.stalled(progress, step=np.array([speed]), realisable=0.005,
                                  tolerance=0.001, elapsed=ticks_run * period,
                                  period=period, share=share)

    assert motion_end.stalled((0.0, ()), step=np.ones(1), realisable=0.0005,
                              tolerance=0.001, elapsed=0.0, period=period, share=0.1)
    assert not motion_end.stalled((0.0, ()), step=np.zeros(1), realisable=0.005,
                                  tolerance=0.001, elapsed=2 * period, period=period, share=0.1)
    assert motion_end.stalled((0.0, ()), step=np.zeros(1), realisable=0.005,
                              tolerance=0.001, elapsed=3 * period, period=period, share=0.1)
    # Following, however slowly the bounds let the command go (0.3 mrad a
    # tick is 0.03 rad/s, just above STALL_JOINT_SPEED).
    assert not run(1.0) and not run(0.5) and not run(1.0, speed=3e-4)
    assert run(0.05) and run(0.0)
    assert not run(0.0, ticks_run=ticks + lag)  # the window is not full yet
    assert not run(0.0, share=0.0)
    # A window of another phase is dropped.
    stale = motion_end.window((1.0, ((np.zeros(1), np.zeros(1)),) * 9), 2.0, np.zeros(1),
                              np.zeros(1), period)
    assert stale[0] == 2.0 and len(stale[1]) == 1


def test_a_shrunk_step_is_carried_out_to_the_same_share_of_its_length():
    """motion_end.displacement_tolerance: motion_tolerance at the full step,
    in proportion below it, never above it; without starts, the full one."""
    from drake_wbgrasp.controller import motion_end
    from drake_wbgrasp.controller.probe import MotionTarget

    config = ControllerConfig()
    start = np.zeros(3)

    def target(length):
        return MotionTarget("r", 0, start, np.array([length, 0.0, 0.0]), start)

    full = config.step_size
    assert motion_end.displacement_tolerance([target(full)], config) == config.motion_tolerance
    assert motion_end.displacement_tolerance([target(full / 8), target(full / 4)], config) \
        == pytest.approx(config.motion_tolerance / 4)
    assert motion_end.displacement_tolerance([target(3 * full)], config) \
        == config.motion_tolerance
    no_start = MotionTarget("r", 0, start, np.ones(3))
    assert motion_end.displacement_tolerance([no_start], config) == config.motion_tolerance
