"""Diagram-level: a probe missing a virtual finger is re-acquired, then logged incomplete;
a rising error sends the search back to the best grasp with a smaller step.

docs/method.md, "Complete probes" and "Steps that converge". Each test runs one short real
trial with a monitor that records the controller's state and the measured palm pose at every
simulator step.
"""

import itertools

import numpy as np
import pytest
from guarantees import assert_search
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import EventStatus

import drake_wbgrasp.trial.runner as trial_module
from drake_wbgrasp.controller.probe import Mode
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial.runner import TrialRunner

pytestmark = pytest.mark.slow

# Palmar-like, arm only, with a virtual finger whose only member, the little finger's
# middle phalanx, never touches the cylinder in this trial (its tip does, first).
MISSING_FINGER = """
experiment: {trials: 1, probes: 3, switch_probe: 3}
opposition_spaces:
  - name: palmar
    virtual_fingers:
      - {name: thumb_base, regions: [palm_thumb_base]}
      - {name: little_middle, regions: [little_middle]}
    move_arm: true
    move_hand: false
    regrasp_noise: 0.033
"""

# The paper's thumb-fingers space, with its measured re-grasp noise or none at all (every
# rise is then a rise: backtracks are common and the step shrinks to its floor, at probe 8
# of trial 0).
THUMB_FINGERS = """
experiment: {{trials: 1, probes: {probes}, switch_probe: 1}}
opposition_spaces:
  - name: thumb_fingers
    virtual_fingers:
      - {{name: thumb, regions: [thumb_distal, palm_thumb_base]}}
      - name: fingers
        regions: [palm_finger_base, index_distal, middle_distal, ring_distal, little_distal]
    regrasp_noise: {noise}
"""


def _run_recording(monkeypatch, scenario_text: str, experiment: str, trial: int = 0):
    """Runs one trial; returns (runner, result, controller, records), records being
    (ControllerState, measured palm pose X_WP) at every simulator step."""
    records = []

    class Recording(trial_module.Simulator):
        def __init__(self, diagram, context):
            super().__init__(diagram, context)
            controller = diagram.GetSubsystemByName("grasp_controller")
            plant = diagram.GetSubsystemByName("station").GetSubsystemByName("plant")
            controller_context = controller.GetMyContextFromRoot(context)
            plant_context = plant.GetMyContextFromRoot(context)
            palm = plant.get_body(BodyIndex(controller.hk.hand.palm_body_index))
            self.controller = controller

            def record(root):
                records.append((controller.state(controller_context),
                                plant.EvalBodyPoseInWorld(plant_context, palm)))
                return EventStatus.Succeeded()

            self.set_monitor(record)

    made = []
    monkeypatch.setattr(trial_module, "Simulator",
                        lambda diagram, context: made.append(Recording(diagram, context))
                        or made[-1])
    runner = TrialRunner(load_scenario(text=scenario_text))
    result = runner.run(experiment, trial)
    return runner, result, made[-1].controller, records


def _transitions(records):
    """The records at which the controller's mode changes: (before, after) pairs."""
    return [(before, after) for before, after in itertools.pairwise(records)
            if before[0].mode != after[0].mode]


def test_a_probe_missing_a_virtual_finger_is_reacquired_then_logged_incomplete(monkeypatch):
    """A virtual finger whose only member never touches: every probe lets go and closes again
    max_reacquire times (LIFT, DISPLACE with no targets, APPROACH_PALM, with no probe counted
    between attempts), then is logged incomplete naming the region, and holds (no step)."""
    runner, result, _, records = _run_recording(monkeypatch, MISSING_FINGER, "palmar")
    assert result.status == "ok", result.message
    assert assert_search(result.probes, runner.scenario)["hold"] == len(result.probes)
    attempts = runner.scenario.controller.max_reacquire
    probes = runner.scenario.experiment.probes
    assert attempts == 2
    assert [row["probe"] for row in result.probes] == list(range(1, probes + 1))
    for row in result.probes:
        assert "little_middle" not in row["contacts"].split(";")
        assert "palm_thumb_base" in row["contacts"].split(";")
        assert row["complete"] == 0 and row["missing"] == "little_middle"
        assert row["attempts"] == attempts
        # No best grasp to go back to: the search holds.
        assert row["decision"] == "hold" and row["best_probe"] == 0
        assert row["step_length"] == 0.0
    # The phases, with the probe count and the attempt at each change of phase.
    seen = [(after.mode, after.probes_done, after.attempts)
            for (_, _), (after, _) in _transitions(records)]
    expected = [(Mode.CLOSE_FINGERS, 0, 0)]
    for probe in range(probes):
        for attempt in range(1, attempts + 1):
            expected += [(Mode.LIFT, probe, attempt), (Mode.DISPLACE, probe, attempt),
                         (Mode.APPROACH_PALM, probe, attempt), (Mode.CLOSE_FINGERS, probe, attempt)]
        if probe + 1 < probes:
            expected += [(Mode.LIFT, probe + 1, 0), (Mode.DISPLACE, probe + 1, 0),
                         (Mode.APPROACH_PALM, probe + 1, 0), (Mode.CLOSE_FINGERS, probe + 1, 0)]
    expected.append((Mode.DONE, probes, 0))
    assert records[0][0].mode == Mode.APPROACH_PALM
    assert seen == expected
    # Every lift of a re-acquisition lets go to close again, and nothing is displaced.
    for state, _ in records:
        if state.mode == Mode.LIFT:
            assert state.reacquiring == (state.attempts > 0)
        if state.mode == Mode.DISPLACE:
            assert state.targets == ()


def _lift_end(records, probe):
    """The (state, palm pose) where the lift after sensing `probe` ends."""
    for (before, _), (after, X_WP) in _transitions(records):
        if before.mode == Mode.LIFT and before.probes_done == probe and not before.reacquiring:
            return after, X_WP
    raise AssertionError(f"no lift of probe {probe}")


@pytest.mark.parametrize("noise, probes", [(0.0, 8), (0.38, 6)])
def test_a_rising_error_goes_back_to_the_best_grasp_with_a_smaller_step(monkeypatch, noise,
                                                                         probes):
    """Every complete probe whose error exceeds the best before it by more than the noise
    backtracks with the step halved (down to min_step_scale); the others step. After such a
    probe's lift the controller returns to the best grasp: the palm's points within 2 mm (and
    its turn within 3 deg) of the best probe's lift-end pose, the hand at its command there,
    and the displacement that follows is the best grasp's, from there, times the shrunk
    scale."""
    runner, result, controller, records = _run_recording(
        monkeypatch, THUMB_FINGERS.format(noise=noise, probes=probes), "thumb-fingers")
    assert result.status == "ok", result.message
    config = runner.scenario.controller
    rows = result.probes
    assert_search(rows, runner.scenario)
    assert all(row["complete"] == 1 for row in rows)
    backtracks = []
    for before, row in itertools.pairwise(rows):
        best, scale = before["best_error"], before["step_scale"]
        if row["error"] > best + noise:
            assert row["decision"] == "backtrack", row
            assert row["step_scale"] == max(config.min_step_scale,
                                            scale * config.backtrack_shrink)
            assert row["best_probe"] == before["best_probe"]
            backtracks.append(row["probe"])
        else:
            assert row["decision"] == "step", row
            new_best = row["error"] < best
            assert row["step_scale"] == (1.0 if new_best else scale)
            assert row["best_probe"] == (row["probe"] if new_best else before["best_probe"])
    assert backtracks, "no rise in this trial: the test would check nothing"
    if noise == 0.0:
        assert min(row["step_scale"] for row in rows) == config.min_step_scale

    hand = ~controller.hk.hand.arm_mask
    for probe in backtracks:
        if probe == rows[-1]["probe"]:
            continue  # the last probe ends the trial
        after_lift, _ = _lift_end(records, probe)
        assert after_lift.mode == Mode.RETURN_TO_BEST
        best = after_lift.search.best
        assert best.probe == rows[probe - 1]["best_probe"]
        _, X_WP_best = _lift_end(records, best.probe)
        returned = next(
            (after, X_WP) for (before, _), (after, X_WP) in _transitions(records)
            if before.mode == Mode.RETURN_TO_BEST and before.probes_done == probe)
        state, X_WP = returned
        assert state.mode == Mode.DISPLACE
        # The return ends within motion_tolerance (1 mm) of the palm's three points there;
        # measured, with the PD's lag: 0.9-1.1 mm and 0.6-1.6 deg on this trial.
        gaps = [np.linalg.norm(X_WP.multiply(p) - X_WP_best.multiply(p))
                for p in controller.hk.palm_points()]
        assert max(gaps) < 2 * config.motion_tolerance, gaps
        turn = X_WP.rotation().InvertAndCompose(X_WP_best.rotation()).ToAngleAxis().angle()
        assert np.degrees(turn) < 3.0
        np.testing.assert_allclose(state.qa_command[hand], best.q_lift[hand], atol=1e-6)
        # The displacement: the best grasp's targets, from its lift, at the shrunk scale.
        assert [t.region for t in state.targets] == [name for name, *_ in best.pending]
        assert len(state.targets) > 0
        controller.hk.set_configuration(best.q_lift)
        for target, (_, body, p_BQ, delta) in zip(state.targets, best.pending, strict=True):
            start = controller.hk.point_world(body, p_BQ)
            np.testing.assert_allclose(target.p_WQ_target - start,
                                       rows[probe - 1]["step_scale"] * delta, atol=1e-12)


def test_the_best_grasps_lifted_configuration_is_its_own_lifts_end(monkeypatch):
    """The best grasp's q_lift (where RETURN_TO_BEST goes back to) is the command at the end
    of the best probe's own lift, at every step after it, also when the next probe lets go to
    close again (trial 1: probe 4 is the best and probe 5 is re-acquired)."""
    runner, result, _, records = _run_recording(
        monkeypatch, "experiment: {trials: 2, probes: 5, switch_probe: 3}", "palmar", 1)
    assert result.status == "ok", result.message
    assert_search(result.probes, runner.scenario)
    rows = result.probes
    assert rows[3]["best_probe"] == 4 and rows[4]["attempts"] >= 1  # the case in question
    lift_end = {}  # scored probe -> the command at the end of its lift
    for (before, _), (after, _) in _transitions(records):
        if before.mode == Mode.LIFT and not before.reacquiring:
            lift_end[before.probes_done] = after.qa_command
    checked = 0
    for state, _ in records:
        best = state.search.best if state.search is not None else None
        if best is not None and best.q_lift is not None:
            np.testing.assert_array_equal(best.q_lift, lift_end[best.probe],
                                          err_msg=f"t = {state.phase_start:.2f} s")
            checked += 1
    assert checked > 100
