"""The probe's phases driven alone with hand-made ticks (`controller.phases.Phases`, no
simulation): which joints a displacement moves in each space, the displacement's
collision guard, the phases' time limits, and the return to the best grasp after a
backtrack.

Each tick is what the controller would hand its phase (`phases.Tick`), on a stub world
that tracks the command exactly: the measured configuration is the one asked for, the
contact forces are set by hand.
"""

import math

import numpy as np
import pytest

from drake_wbgrasp.controller.phases import GUARD_FORCE, Tick
from drake_wbgrasp.controller.probe import ControllerState, Mode, MotionTarget
from drake_wbgrasp.grasp.search import BestGrasp, SearchState
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial.diagram import build_grasp_diagram

# A hand over nothing, its arm bent (away from the straight arm's singularity) and its
# fingers half closed.
ARM = {"shoulder_pitch": -1.0, "elbow": 2.0, "wrist_pitch": 0.5}
HALF_CLOSED = 0.5


@pytest.fixture(scope="module")
def dut():
    """The controller's phases of a proximal-distal diagram (never simulated)."""
    return build_grasp_diagram(load_scenario(), "proximal-distal").controller.phases


def space_index(phases, name: str) -> int:
    return [space.name for space in phases.spaces].index(name)


def configuration(phases) -> np.ndarray:
    """The stub's starting actuated configuration (ARM, the fingers HALF_CLOSED)."""
    names = phases.hk.kin.joint_names
    qa = phases.lower + HALF_CLOSED * (phases.upper - phases.lower)
    qa[phases.hand.arm_mask] = 0.0
    for name, value in ARM.items():
        qa[names.index(name)] = value
    return np.clip(qa, phases.lower, phases.upper)


def tick(phases, qa: np.ndarray, time: float, *, measured=None, force=None,
         space="palmar") -> Tick:
    """A tick at `time` whose world is at `measured` (default: the command `qa`), with
    `force` (N) on each tactile region (default none); contacts at the regions' centres."""
    hk, hand = phases.hk, phases.hand
    measured = qa if measured is None else measured
    positions = hk.corners_at(measured).mean(axis=1)
    normals = np.tile(hk.palm_normal_world(), (len(hand.region_names), 1))
    force = np.zeros(len(hand.region_names)) if force is None else np.asarray(force, float)
    q = hk.kin.full_positions(measured)
    hk.measure(q)
    return Tick(time=time, q=q, measured=measured.copy(), force=force,
                touching=force > phases.config.contact_force_threshold,
                space_index=space_index(phases, space),
                contacts=lambda: (positions, normals), positions_only=lambda: positions)


def target(phases, qa: np.ndarray, region: str, offset) -> MotionTarget:
    """A resolved-rate target: the centre of `region`'s box at qa, moved by `offset` (m)."""
    hand, hk = phases.hand, phases.hk
    i = hand.region_names.index(region)
    body, p_BQ = hand.region_body_index[i], np.mean(hand.region_corners[i], axis=0)
    hk.set_configuration(qa)
    p_WQ = hk.point_world(body, p_BQ)
    return MotionTarget(region, body, p_BQ, p_WQ + np.asarray(offset), p_WQ.copy())


def state(phases, mode: Mode, qa: np.ndarray, **changes) -> ControllerState:
    """A state in `mode` at qa, begun at t = 0, whose hand is open as far as its lift asks
    (nothing left to open) and whose sensing was at qa."""
    hk, hand = phases.hk, phases.hand
    hk.set_configuration(qa)
    zeros = np.zeros_like(qa)
    base = dict(mode=mode, phase_start=0.0, qa_command=qa.copy(),
                stopped=np.zeros(len(qa), dtype=bool), lift_goal=qa.copy(),
                lift_opening=zeros, return_opening=zeros,
                pads_sensed=np.array([hk.palm_pose().multiply(p) for p in hand.palm_pad_points]),
                corners_sensed=hk.corners_world(), best_error=math.inf, best_time=0.0)
    return ControllerState(**{**base, **changes})


def step(phases, s: ControllerState, t: ControllerState | Tick) -> ControllerState:
    return phases.handler(s.mode)(t, s)


def fingertip_targets(phases, qa, offset=(0.0, 0.004, 0.003)):
    """The index and thumb tips both asked to move by `offset` (world, m)."""
    return tuple(target(phases, qa, name, offset) for name in ("index_distal", "thumb_distal"))


def worst_error(phases, qa, targets) -> float:
    phases.hk.set_configuration(qa)
    return max(float(np.linalg.norm(t.p_WQ_target - phases.hk.point_world(t.body_index, t.p_BQ)))
               for t in targets)


def test_a_palmar_displacement_moves_only_the_arm_and_thumb_fingers_the_hand_too(dut):
    """The palmar space's displacement may move the arm's joints alone, thumb-fingers'
    every joint; one displacement step toward the same fingertip targets (both tips
    moved alike) changes only arm joints in palmar and hand joints too in thumb-fingers,
    and executed as commanded brings the targets nearer in both."""
    arm = dut.hand.arm_mask
    np.testing.assert_array_equal(dut.displace_mask(dut.spaces[space_index(dut, "palmar")]),
                                  arm)
    assert dut.displace_mask(dut.spaces[space_index(dut, "thumb_fingers")]).all()
    qa = configuration(dut)
    targets = fingertip_targets(dut, qa)
    moved = {}
    for space in ("palmar", "thumb_fingers"):
        s = state(dut, Mode.DISPLACE, qa, targets=targets, space_index=space_index(dut, space))
        new = step(dut, s, tick(dut, qa, dut.config.period, space=space))
        assert new.mode == Mode.DISPLACE
        moved[space] = np.abs(new.qa_command - qa)
        assert worst_error(dut, new.qa_command, targets) < worst_error(dut, qa, targets)
    assert moved["palmar"][arm].max() > 1e-4
    np.testing.assert_array_equal(moved["palmar"][~arm], 0.0)
    assert moved["thumb_fingers"][~arm].max() > 1e-4


def test_a_displacement_that_runs_into_the_object_ends_at_once(dut):
    """Under the guard force the displacement goes on; over it (any region) it ends on
    that tick: the arm's command taken back to where the arm is measured, and the palm's
    re-approach slow from the start (no fast return after a touch)."""
    qa = configuration(dut)
    s = state(dut, Mode.DISPLACE, qa, targets=fingertip_targets(dut, qa))
    lagging = qa.copy()
    lagging[dut.hk.kin.joint_names.index("elbow")] -= 0.01
    force = np.zeros(len(dut.hand.region_names))
    force[dut.hand.region_names.index("palm_finger_base")] = 0.5 * GUARD_FORCE
    t = dut.config.period
    assert step(dut, s, tick(dut, qa, t, measured=lagging, force=force)).mode == Mode.DISPLACE
    force[dut.hand.region_names.index("palm_finger_base")] = GUARD_FORCE + 1.0
    new = step(dut, s, tick(dut, qa, t, measured=lagging, force=force))
    assert new.mode == Mode.APPROACH_PALM and new.phase_start == t
    np.testing.assert_array_equal(new.qa_command, np.clip(lagging, dut.lower, dut.upper))
    assert new.approach_fast == 0.0 and new.targets == ()


def test_a_motion_that_has_not_arrived_ends_at_max_phase_time(dut):
    """A displacement, a lift and a closing that have not reached their goals go on one
    tick before max_phase_time and end at it: the displacement re-approaches, the lift
    moves on to its displacement, and the closing senses (nothing in touch: it lets go to
    close again)."""
    qa = configuration(dut)
    config, hk = dut.config, dut.hk
    hk.set_configuration(qa)
    far = np.array([0.0, 0.0, 0.02])
    cases = {
        Mode.DISPLACE: (state(dut, Mode.DISPLACE, qa, targets=fingertip_targets(dut, qa)),
                        Mode.APPROACH_PALM),
        Mode.LIFT: (state(dut, Mode.LIFT, qa, targets=hk.palm_targets(far),
                          lift_goal=np.where(dut.hand.arm_mask, qa, dut.lower)),
                    Mode.DISPLACE),
        Mode.CLOSE_FINGERS: (state(dut, Mode.CLOSE_FINGERS, qa), Mode.LIFT),
    }
    ended = {}
    for mode, (s, after) in cases.items():
        early = step(dut, s, tick(dut, qa, config.max_phase_time - config.period))
        assert early.mode == mode, mode
        ended[mode] = step(dut, s, tick(dut, qa, config.max_phase_time))
        assert ended[mode].mode == after, mode
    # The closing sensed no virtual finger: a re-acquisition, not a probe.
    closed = ended[Mode.CLOSE_FINGERS]
    assert (closed.probes_done, closed.attempts, closed.reacquiring) == (0, 1, True)


def test_the_palm_approach_gives_up_after_palm_close_time(dut):
    """With nothing touching, the palm approaches along its normal until palm_close_time,
    then the fingers close anyway."""
    qa = configuration(dut)
    config, hk = dut.config, dut.hk
    s = state(dut, Mode.APPROACH_PALM, qa)
    early = step(dut, s, tick(dut, qa, config.palm_close_time - config.period))
    assert early.mode == Mode.APPROACH_PALM
    hk.set_configuration(qa)
    X_WP, z_W = hk.palm_pose(), hk.palm_normal_world()
    hk.set_configuration(early.qa_command)
    advance = (hk.palm_pose().translation() - X_WP.translation()) @ z_W
    assert advance == pytest.approx(config.palm_speed * config.period, rel=0.05)
    late = step(dut, s, tick(dut, qa, config.palm_close_time))
    assert late.mode == Mode.CLOSE_FINGERS and late.first_palm_touch == -1.0
    assert not late.stopped.any()


def test_after_a_backtrack_the_hand_returns_to_the_best_grasps_lift(dut):
    """A lift whose probe backtracks goes back to the best grasp: on a world that tracks
    the command, the return ends with the hand's joints at the best grasp's lifted
    command and the palm's points within motion_tolerance of their place there, before
    max_phase_time; the displacement that follows starts from there with the best grasp's
    step times the shrunk scale."""
    config, hk, hand = dut.config, dut.hk, dut.hand
    best_q = configuration(dut)
    now = best_q.copy()
    names = hk.kin.joint_names
    for name, change in (("elbow", -0.08), ("wrist_yaw", 0.1), ("shoulder_roll", 0.05)):
        now[names.index(name)] += change
    now = np.clip(np.where(hand.arm_mask, now, now + 0.2), dut.lower, dut.upper)
    tip = target(dut, best_q, "index_distal", [0.004, 0.0, 0.0])
    delta = tip.p_WQ_target - tip.p_WQ_start
    sensed = state(dut, Mode.LIFT, best_q)
    best = BestGrasp(probe=1, error=1.0, space_index=1, q_lift=best_q,
                     pending=(("index_distal", tip.body_index, tip.p_BQ, delta),),
                     lift_opening=np.zeros_like(best_q), pads_sensed=sensed.pads_sensed,
                     corners_sensed=sensed.corners_sensed)
    scale = 0.5
    s = state(dut, Mode.LIFT, now, probes_done=2, decision="backtrack",
              search=SearchState(best=best, scale=scale, space_index=1, backtracks=1),
              space_index=1)
    t = config.period
    s = step(dut, s, tick(dut, now, t, space="thumb_fingers"))
    assert s.mode == Mode.RETURN_TO_BEST
    while s.mode == Mode.RETURN_TO_BEST and t < config.max_phase_time:
        t += config.period
        s = step(dut, s, tick(dut, s.qa_command, t, space="thumb_fingers"))
    assert s.mode == Mode.DISPLACE and t < config.max_phase_time
    np.testing.assert_allclose(s.qa_command[~hand.arm_mask], best_q[~hand.arm_mask],
                               atol=1e-6)
    palm = [(hand.palm_body_index, p) for p in hk.palm_points()]
    hk.set_configuration(best_q)
    there = [hk.point_world(b, p) for b, p in palm]
    hk.set_configuration(s.qa_command)
    gaps = [np.linalg.norm(hk.point_world(b, p) - x) for (b, p), x in zip(palm, there)]
    assert max(gaps) < config.motion_tolerance, gaps
    (displacement,) = s.targets
    assert displacement.region == "index_distal"
    np.testing.assert_allclose(displacement.p_WQ_start, tip.p_WQ_start, atol=1e-12)
    np.testing.assert_allclose(displacement.p_WQ_target - displacement.p_WQ_start,
                               scale * delta, atol=1e-12)
