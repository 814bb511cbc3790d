"""Two arms and a chest on physics (issue 26): the two-armed phases through
the hydroelastic plant, the chest's contact with an object held against it,
and short trials of both experiments with the physics bounds asserted."""

import numpy as np
import pytest
from test_twoarm import _scenario  # a named scenario with one text layer

from drake_wbgrasp.controller.phases import Tick
from drake_wbgrasp.controller.probe import Mode
from drake_wbgrasp.scenario import schema
from drake_wbgrasp.twoarm.cli import main


def _chest(station):
    """(force, position, normal) of the chest region at the default context."""
    context = station.diagram.CreateDefaultContext()
    names = station.scene.spec.tactile_regions
    r = names.index("chest")
    force = station.diagram.GetOutputPort("tactile_force").Eval(context)
    position = station.diagram.GetOutputPort("tactile_position").Eval(context).reshape(-1, 3)
    normal = station.diagram.GetOutputPort("tactile_normal").Eval(context).reshape(-1, 3)
    return force[r], position[r], normal[r], force


def test_the_chest_feels_the_drum_held_against_it_on_physics():
    """The drum welded 92.5 um into the chest pad: the solver reports no force
    between two bodies that cannot move, the sensor reads the contact surface
    at rest: 1 N (the scenario's rule), pushing from the chest into the drum
    (+x), at the pad's face; nothing else touches. At the kinematic world's
    placement (0.1 mm in front of the pad) the chest feels nothing."""
    from drake_wbgrasp.station.hydroelastic import make_hydroelastic_station

    station = make_hydroelastic_station(_scenario("twoarm_drum_hydroelastic"))
    force, position, normal, every = _chest(station)
    assert force == pytest.approx(1.0, abs=0.01)
    assert normal == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)
    drum = _scenario("twoarm_drum_hydroelastic").object
    assert position[0] == pytest.approx(drum.position[0] - drum.radius, abs=1e-4)
    assert abs(position[1]) < 0.01 and abs(position[2] - drum.position[2]) < 0.01
    assert np.count_nonzero(every) == 1  # only the chest
    gap = make_hydroelastic_station(_scenario("twoarm_drum", "world: !Hydroelastic {}"))
    assert _chest(gap)[0] == 0.0


def test_a_hand_arms_station_has_no_static_contact():
    """On the one-hand robot (every region on a moving body) the sensor adds
    nothing: its readings are the plant's alone."""
    from drake_wbgrasp.station.hydroelastic import make_hydroelastic_station

    station = make_hydroelastic_station(schema.validate_scenario(
        schema.scenario_from_layers([schema.named_scenario("paper")]), experiments=()))
    assert station.sensor._static == ()


def _phases(name: str):
    from drake_wbgrasp.trial.diagram import build_grasp_diagram

    grasp = build_grasp_diagram(_scenario(name), "box-sequence")
    return grasp, grasp.controller.phases


def test_each_hand_reacquires_on_its_own_touch_and_joints():
    """One re-acquisition tick with only the left hand's palm pad touching,
    and one with nothing touching: the left hand's approach sees the touch
    (its first touch is now), the right's does not; the right arm's command
    is the same either way (a hand's phases read only its own regions); the
    tick moves arm joints only (both palms approach or pivot; no finger
    closes before its palm is down)."""
    from drake_wbgrasp.controller.grasp_controller import GraspController
    from drake_wbgrasp.controller.twoarm_phases import TwoArmPhases

    grasp, phases = _phases("twoarm_box_hydroelastic")
    assert isinstance(grasp.controller, GraspController) and isinstance(phases, TwoArmPhases)
    names = grasp.hand.region_names
    context = grasp.diagram.CreateDefaultContext()
    s = grasp.controller.state(grasp.controller.GetMyContextFromRoot(context))
    kin = grasp.kinematics
    q = kin.full_positions(s.qa_command)
    positions = np.tile([0.3, 0.1, 0.25], (len(names), 1))

    def tick(touched):
        force = np.zeros(len(names))
        for name in touched:
            force[names.index(name)] = 1.0
        phases.hk.measure(q)
        return Tick(time=0.01, q=q, measured=s.qa_command.copy(), force=force,
                    touching=force > 0.05, space_index=0,
                    contacts=lambda: (positions, positions), positions_only=lambda: positions)

    touched = phases.handler(s.mode)(tick(["left_palm_thumb_base"]), s)
    free = phases.handler(s.mode)(tick([]), s)
    right, left = touched.sides
    assert right.mode == left.mode == Mode.APPROACH_PALM
    assert right.first_palm_touch == -1.0 and left.first_palm_touch == 0.01
    assert free.sides[1].first_palm_touch == -1.0
    right_arm = phases.sides[0].hand.arm_mask
    assert np.array_equal(touched.qa_command[right_arm], free.qa_command[right_arm])
    for new in (touched, free):
        moved = np.flatnonzero(new.qa_command != s.qa_command)
        assert len(moved) > 0 and grasp.hand.arm_mask[moved].all()
    assert np.any(touched.qa_command[~right_arm] != free.qa_command[~right_arm])


def _tick(names, q, measured, forces: dict, time=0.01):
    force = np.zeros(len(names))
    for name, value in forces.items():
        force[names.index(name)] = value
    positions = np.tile([0.3, 0.1, 0.25], (len(names), 1))
    return Tick(time=time, q=q, measured=measured, force=force, touching=force > 0.05,
                space_index=0, contacts=lambda: (positions, positions),
                positions_only=lambda: positions)


def test_a_sleeve_pressing_ends_its_hands_approach():
    """The arm's guard: the left forearm's sleeve pressing harder than the
    displacement's guard ends the left hand's approach at once (its arm's
    command where the arm is measured, its fingers closing next, no rate
    fed forward on its joints); the right hand approaches on. A sleeve is an
    arm region; a palm pad and a fingertip are not (the pad is felt by the
    hand's own approach, which pivots about it)."""
    from drake_wbgrasp.controller.phases import GUARD_FORCE

    grasp, phases = _phases("twoarm_box_hydroelastic")
    names = grasp.hand.region_names
    right_arm_regions, left_arm_regions = phases.arm_regions
    assert [names[r] for r in np.flatnonzero(left_arm_regions)] == [
        "left_upper_arm_sleeve", "left_forearm_sleeve"]
    assert not right_arm_regions[names.index("left_forearm_sleeve")]
    assert phases.hand_regions[1][names.index("left_palm_thumb_base")]
    s = grasp.controller.state(grasp.controller.GetMyContextFromRoot(
        grasp.diagram.CreateDefaultContext()))
    q = grasp.kinematics.full_positions(s.qa_command)
    measured = s.qa_command + 0.01 * phases.hand.arm_mask  # the arm lags its command
    phases.hk.measure(q)
    first = phases.handler(s.mode)(_tick(names, q, measured, {}), s)  # the hands start
    tick = _tick(names, q, measured, {"left_forearm_sleeve": 2 * GUARD_FORCE}, time=0.02)
    new = phases.handler(first.mode)(tick, first)
    right, left = new.sides
    assert right.mode == Mode.APPROACH_PALM and left.mode == Mode.CLOSE_FINGERS
    left_joints = phases.own_joints[1]
    left_arm = phases.sides[1].hand.arm_mask
    assert np.allclose(new.qa_command[left_arm], measured[left_arm])
    assert np.array_equal(phases.switched_joints(first, new), left_joints)
    pad = _tick(names, q, measured, {"left_palm_thumb_base": 2 * GUARD_FORCE}, time=0.02)
    assert phases.handler(first.mode)(pad, first).sides[1].mode == Mode.APPROACH_PALM


def test_the_chest_is_no_part_of_a_motions_guard(monkeypatch):
    """The whole robot's lift, displacement and return feel every region
    but those no joint moves (the chest's constant contact): it would make
    "nothing touches" false for good."""
    grasp, phases = _phases("twoarm_box_hydroelastic")
    names = grasp.hand.region_names
    assert [names[r] for r in np.flatnonzero(phases.fixed_regions)] == ["chest"]
    s = grasp.controller.state(grasp.controller.GetMyContextFromRoot(
        grasp.diagram.CreateDefaultContext()))
    q = grasp.kinematics.full_positions(s.qa_command)
    seen = {}
    monkeypatch.setattr(phases, "lift", lambda tick, s: seen.setdefault("tick", tick))
    phases.handler(Mode.LIFT)(
        _tick(names, q, s.qa_command, {"chest": 1.0, "left_index_distal": 1.0}), s)
    felt = seen["tick"]
    assert felt.force[names.index("chest")] == 0.0 and not felt.touching[names.index("chest")]
    assert felt.force[names.index("left_index_distal")] == 1.0


def test_the_two_armed_lift_keeps_corners_off_what_it_sensed(monkeypatch):
    """The one-hand lift has no corner bounds; the two-armed lift passes
    the displacement's, from the last probe's contacts (none before any),
    to its resolved-rate step."""
    from drake_wbgrasp.controller.probe import ProbeSnapshot

    grasp, phases = _phases("twoarm_box_hydroelastic")
    names = grasp.hand.region_names
    s = grasp.controller.state(grasp.controller.GetMyContextFromRoot(
        grasp.diagram.CreateDefaultContext()))
    q = grasp.kinematics.full_positions(s.qa_command)
    phases.hk.set_configuration(s.qa_command)
    assert phases.lift_clearance(s) is None  # nothing sensed yet
    probe = ProbeSnapshot(probe=1, time=0.0, space_index=0, regions=("left_forearm_sleeve",),
                          positions=np.array([[0.3, 0.1, 0.25]]),
                          normals=np.array([[0.0, -1.0, 0.0]]), forces=np.array([1.0]),
                          displacements=np.zeros((1, 3)))
    lifting = s.evolve(mode=Mode.LIFT, last_probe=probe, **phases.sensing._lift_plan(s))
    assert len(lifting.targets) == 6 and lifting.pads_sensed.shape == (2, 2, 3)
    passed = []
    step = phases.hk.resolved_rate

    def spy(*args, **kwargs):
        passed.append(args[6] if len(args) > 6 else kwargs.get("clearance"))
        return step(*args, **kwargs)

    monkeypatch.setattr(phases.hk, "resolved_rate", spy)
    phases.hk.measure(q)
    phases.handler(Mode.LIFT)(_tick(names, q, s.qa_command, {}), lifting)
    assert passed and passed[0] is not None
    assert passed[0].corners_W.shape[0] == len(names)
    assert super(type(phases), phases).lift_clearance(lifting) is None


@pytest.mark.slow
@pytest.mark.parametrize("name, experiment, stages", [
    ("twoarm_box_hydroelastic", "box-sequence", ["palms", "thumb_fingers_right+thumb_fingers_left",
                                                 "fingers_right+fingers_left"]),
    # The drum's first probe is its longest (the hug, then a re-acquisition
    # or two until both sleeves touch): one probe, of its first stage alone.
    ("twoarm_drum_hydroelastic", "drum-hug", ["arms_chest"])])
def test_a_short_two_armed_trial_on_physics_keeps_the_bounds(name, experiment, stages):
    """A trial through the plant, one probe a stage: ok, each probe in its
    stage, every probe a sensing of both hands (each hand's palm or fingers
    in touch; on the drum the chest too, and after the hug a sleeve), the physics bounds kept
    (penetration, joint limits), every contact on non-tactile geometry
    counted (none here)."""
    from drake_wbgrasp.trial.logger import JOINT_LIMIT_TOLERANCE
    from drake_wbgrasp.trial.twoarm_runner import TwoArmTrialRunner

    text = f"experiment: {{trials: 1, probes: {len(stages)}}}"
    if experiment == "drum-hug":
        text += "\nschedules: [{name: drum-hug, spaces: [arms_chest]}]"

    scenario = _scenario(name, text)
    dut = TwoArmTrialRunner(scenario).run(experiment, 0)
    assert dut.status == "ok", dut.message
    assert [row["opposition_space"] for row in dut.probes] == stages
    for row in dut.probes:
        contacts = row["contacts"].split(";")
        assert any(c.startswith("right_") for c in contacts)
        assert any(c.startswith("left_") for c in contacts)
        assert ("chest" in contacts) == (name == "twoarm_drum_hydroelastic")
        # The hug brings a forearm's sleeve onto the drum.
        assert any(c.endswith("_forearm_sleeve") for c in contacts) or experiment != "drum-hug"
    assert 0.0 < dut.physics["max_penetration_m"] <= scenario.max_penetration
    assert dut.physics["min_joint_limit_margin_rad"] >= -JOINT_LIMIT_TOLERANCE
    assert dut.physics["untracked_contacts"] == 0
    # The budget: the one-hand probe's for each of a probe's closings.
    assert TwoArmTrialRunner(scenario).sim_time_per_probe() == 4.0 * (
        1 + scenario.controller.max_reacquire)


def test_an_unknown_world_exits_2_with_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--world", "rigid", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --world: rigid:"), err
    assert not out.exists()
