"""The displacement's stall rule and the held fingers' release, driven tick by tick.

`controller.phases.Phases` is fed hand-made `Tick`s: the measured joints follow the
command COMMAND_LAG_TICKS late (as the plant does), or not at all (blocked). No
simulation: the phases only need the hand's kinematics (docs/method.md, "Step" and
"A probe, phase by phase").
"""

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix

from drake_wbgrasp.controller.motion_end import COMMAND_LAG_TICKS, STALL_TIME
from drake_wbgrasp.controller.phases import FINGER_PRESS, Phases, Tick
from drake_wbgrasp.controller.probe import ControllerState, Mode, MotionTarget, ProbeSnapshot
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial import starts
from drake_wbgrasp.trial.runner import TrialRunner

STEP = 0.01  # the default step_size: the longest displacement of a full step, m


@pytest.fixture(scope="module")
def palmar():
    """(phases, the start configuration) of the palmar experiment's trial 0."""
    scenario = load_scenario(text="")
    runner = TrialRunner(scenario)
    grasp = runner.diagram("palmar")
    context = grasp.diagram.CreateDefaultContext()
    initial = starts.sample_initial_condition(scenario, 0)
    qa, _ = runner.start_configuration(grasp, initial, context)
    return grasp.controller.phases, qa


def _tick(phases: Phases, time: float, measured: np.ndarray, force=None) -> Tick:
    hand = phases.hand
    regions = len(hand.region_names)
    force = np.zeros(regions) if force is None else force
    q = phases.hk.kin.full_positions(measured)
    phases.hk.measure(q)
    zeros = np.zeros((regions, 3))
    return Tick(time=time, q=q, measured=measured.copy(), force=force,
                touching=force > phases.config.contact_force_threshold, space_index=0,
                contacts=lambda: (zeros, zeros), positions_only=lambda: zeros)


def _pads(phases: Phases, qa: np.ndarray) -> np.ndarray:
    """(2, 3) the palm pads' centres in the world at configuration qa."""
    hk = phases.hk
    hk.set_configuration(qa)
    X_WP = hk.palm_pose()
    return np.array([X_WP.multiply(p) for p in phases.hand.palm_pad_points])


def _displacement(phases: Phases, qa: np.ndarray, goals: np.ndarray,
                  clear: float | None = None) -> ControllerState:
    """A palmar DISPLACE at qa that asks the two pads' centres to go to
    `goals`; with `clear`, the last probe sensed one contact that far beyond
    the pads along the palm's normal, its tangent plane square to it (so every
    corner is about that far from the object, as sensed)."""
    hk, hand = phases.hk, phases.hand
    starts_W = _pads(phases, qa)
    targets = tuple(MotionTarget(hand.region_names[i], hand.palm_body_index, p, goal, start)
                    for i, p, goal, start in zip(hand.palm_pads, hand.palm_pad_points,
                                                 goals, starts_W, strict=True))
    hk.set_configuration(qa)
    probe = None
    if clear is not None:
        z_W = hk.palm_normal_world()
        probe = ProbeSnapshot(probe=1, time=0.0, space_index=0, regions=("palm_thumb_base",),
                              positions=np.array([starts_W.mean(axis=0) + clear * z_W]),
                              normals=np.array([z_W]), forces=np.ones(1),
                              displacements=np.zeros((1, 3)))
    return ControllerState(
        mode=Mode.DISPLACE, phase_start=0.0, qa_command=qa.copy(), targets=targets,
        last_probe=probe,
        stopped=np.zeros(len(qa), dtype=bool), lift_goal=qa.copy(),
        lift_opening=np.zeros_like(qa), return_opening=np.zeros_like(qa),
        pads_sensed=starts_W, corners_sensed=hk.corners_world())


def _run(phases: Phases, s: ControllerState, *, follow: bool) -> tuple[ControllerState, float]:
    """Ticks DISPLACE until it ends; the measured joints follow the command
    COMMAND_LAG_TICKS late (`follow`) or stay where they were. Returns the
    state after the phase and the time it ended, s."""
    period = phases.config.period
    commands = [s.qa_command] * (COMMAND_LAG_TICKS + 1)
    for k in range(1000):
        measured = commands[-1 - COMMAND_LAG_TICKS] if follow else commands[0]
        time = k * period
        s = phases.displace(_tick(phases, time, measured), s)
        if s.mode != Mode.DISPLACE:
            return s, time
        commands.append(s.qa_command)
    raise AssertionError("the displacement never ended")


def _turn_goals(phases: Phases, qa: np.ndarray, length: float) -> np.ndarray:
    """Goals that turn the palm about its normal through the pads' midpoint,
    the farther pad by `length`: a motion a rigid palm can make."""
    pads = _pads(phases, qa)
    mid = pads.mean(axis=0)
    angle = length / float(np.linalg.norm(pads - mid, axis=1).max())
    turn = RotationMatrix(AngleAxis(angle, phases.hk.palm_normal_world()))
    return np.array([mid + turn.multiply(p - mid) for p in pads])


def test_a_displacement_progressing_at_its_speed_bound_is_not_ended_early(palmar):
    """A 1 cm turn of the palm with every corner held to MAX_POINT_SPEED
    (nothing sensed: no clearance) creeps at a few mm/s, far slower than the
    20 mm/s the release's stall rule asked, yet it goes on while the plant
    follows it, until max_phase_time. Clear of the object (its sensed plane
    10 cm away), the same turn is let go faster and is carried out: at least
    80 % of it along its command, within a tenth of the step of its goals."""
    phases, qa = palmar
    config = phases.config
    goals = _turn_goals(phases, qa, STEP)
    slow, ended = _run(phases, _displacement(phases, qa, goals), follow=True)
    assert ended >= config.max_phase_time - 1e-9, ended
    assert 0.0 < slow.executed_length < 0.8 * STEP
    s = _displacement(phases, qa, goals, clear=0.1)
    after, ended = _run(phases, s, follow=True)
    assert ended < config.max_phase_time, ended
    assert after.executed_length >= 0.8 * STEP, after.executed_length
    pads = _pads(phases, after.qa_command)
    assert np.linalg.norm(pads - goals, axis=1).max() < 0.2 * STEP


def test_a_displacement_that_has_stopped_progressing_is_ended(palmar):
    """Blocked (the measured joints never follow the command), the same turn
    ends within a stall window and the command's lag, having carried out
    nothing; and targets no rigid palm can meet (the pads pulled apart along
    the line that joins them) end at once, at the compromise."""
    phases, qa = palmar
    period = phases.config.period
    s = _displacement(phases, qa, _turn_goals(phases, qa, STEP))
    after, ended = _run(phases, s, follow=False)
    assert ended <= STALL_TIME + (COMMAND_LAG_TICKS + 2) * period + 1e-9, ended
    assert abs(after.executed_length) < 1e-9
    pads = _pads(phases, qa)
    apart = (pads[1] - pads[0]) / np.linalg.norm(pads[1] - pads[0])
    s = _displacement(phases, qa, pads + 0.5 * STEP * np.array([-apart, apart]))
    after, ended = _run(phases, s, follow=True)
    assert ended <= 2 * period + 1e-9, ended
    assert abs(after.executed_length) < 0.1 * STEP


def _held_little_finger(phases: Phases, qa: np.ndarray, mode: Mode):
    """A state in `mode` whose little finger is held at 0.8 rad, and a tick
    at which the object pushes it open to 0.75 rad, its fingertip felt (below
    the light-contact threshold, so the palm does not pivot)."""
    hand, kin = phases.hand, phases.hk.kin
    j = kin.joint_names.index("little_proximal_joint")
    command = qa.copy()
    command[j] = 0.8
    stopped = np.zeros(len(qa), dtype=bool)
    stopped[j] = mode == Mode.CLOSE_FINGERS
    s = ControllerState(mode=mode, phase_start=0.0, qa_command=command, stopped=stopped,
                        wrapping=(False,) * len(hand.digits))
    measured = command.copy()
    measured[j] = 0.75
    force = np.zeros(len(hand.region_names))
    force[hand.region_names.index("little_distal")] = 0.5 * phases.config.contact_force_threshold
    return s, measured, force, j


@pytest.mark.parametrize("mode", [Mode.APPROACH_PALM, Mode.CLOSE_FINGERS])
def test_a_finger_the_object_pushed_open_is_not_released_faster_than_the_closing_law(
        palmar, mode):
    """A held joint that the object pushes open 0.05 rad from its command
    (the palm's approach, or a closing whose guard has tripped) complies: its
    command follows it to FINGER_PRESS past where it is, so that when the
    object lets it go, the next tick asks no more of it than one tick of the
    closing law (closing_rate * period) from where it is."""
    phases, qa = palmar
    s, measured, force, j = _held_little_finger(phases, qa, mode)
    handler = phases.handler(mode)
    s = handler(_tick(phases, 0.01, measured, force), s)
    assert s.qa_command[j] <= measured[j] + FINGER_PRESS + 1e-12
    # Released: nothing felt; the joint is where the object left it.
    s = handler(_tick(phases, 0.02, measured), s)
    lead = s.qa_command[j] - measured[j]
    assert lead <= phases.laws.closing_rate[j] * phases.config.period + 1e-12, lead
    assert math.isfinite(lead)
