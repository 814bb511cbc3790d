"""Two arms and a chest (issue 26): the robot as a scenario choice, the
spaces and their stages from the kinematic tree, bad input, and short trials
of the two-armed experiments in the kinematic world."""

import math

import numpy as np
import pytest

from drake_wbgrasp.grasp.opposition import OppositionSpace, VirtualFinger, evaluate_space
from drake_wbgrasp.grasp.stages import SpaceStage, evaluate_stage
from drake_wbgrasp.scenario import schema
from drake_wbgrasp.station.robots import robot_spec
from drake_wbgrasp.twoarm.cli import main


def _scenario(name: str, text: str | None = None):
    layers = [schema.named_scenario(name)]
    if text:
        layers.append(schema.YamlLayer(label="--scenario-text", option="--scenario-text",
                                       text=text))
    return schema.validate_scenario(schema.scenario_from_layers(layers), experiments=())


def _depths(scenario):
    from pydrake.geometry import SceneGraph
    from pydrake.multibody.plant import ApplyMultibodyPlantConfig, MultibodyPlant

    from drake_wbgrasp.grasp.opposition import region_depths_from_plant
    from drake_wbgrasp.station.robots import scene_kwargs
    from drake_wbgrasp.station.scene import populate_scene

    scene_graph = SceneGraph()
    plant = MultibodyPlant(scenario.plant_config.time_step)
    ApplyMultibodyPlantConfig(scenario.plant_config, plant)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    scene = populate_scene(plant, scene_graph, scenario, **scene_kwargs(scenario))
    return region_depths_from_plant(plant, scene.region_body, scene.robot)


def test_upper_body_spec_names_both_sides_and_the_chest():
    """The upper body's description: two hands whose names are the hand-arm's
    prefixed by side, their sleeves, and the chest; every name is the model's."""
    from drake_wbgrasp.scenario.robot import HandArm, UpperBody

    one, dut = robot_spec(HandArm()), robot_spec(UpperBody())
    assert [h.name for h in dut.hands] == ["right", "left"]
    for hand in dut.hands:
        assert hand.regions[:len(one.tactile_regions)] == tuple(
            f"{hand.name}_{r}" for r in one.tactile_regions)
        assert hand.wrist_joints == tuple(f"{hand.name}_{j}" for j in ("wrist_pitch",
                                                                       "wrist_yaw"))
    assert "chest" in dut.tactile_regions and len(set(dut.tactile_regions)) == len(
        dut.tactile_regions) == 2 * (len(one.tactile_regions) + 2) + 1
    _depths(_scenario("twoarm_box"))  # populate_scene finds every region in the model


def test_stage_order_comes_from_the_kinematic_tree():
    """The schedules' spaces, given in any order, are staged proximal first by
    their joints to the root, the two hands' spaces of one depth together."""
    from drake_wbgrasp.trial.diagram import schedule_stages

    box = _scenario("twoarm_box", "schedules: [{name: shuffled, spaces: [fingers_left, "
                    "thumb_fingers_right, palms, fingers_right, thumb_fingers_left]}]")
    depth = _depths(box)
    assert depth["chest"] == 0 and depth["right_forearm_sleeve"] == 5
    assert depth["right_palm_thumb_base"] == depth["left_palm_thumb_base"] == 7
    names = [stage.name for stage in schedule_stages(box, "shuffled", depth)]
    assert names == ["palms", "thumb_fingers_right+thumb_fingers_left",
                     "fingers_left+fingers_right"]
    drum = _scenario("twoarm_drum")
    names = [stage.name for stage in schedule_stages(drum, "drum-sequence", depth)]
    assert names == ["arms_chest", "palms", "thumb_fingers_right+thumb_fingers_left"]


def test_a_stage_sums_its_spaces_errors_and_keeps_their_own_steps():
    """evaluate_stage: the error is the sum of the members', each member's
    regions take that member's own displacement, complete only if all are."""
    a = OppositionSpace(name="a", virtual_fingers=[
        VirtualFinger(name="a1", regions=["r1"]), VirtualFinger(name="a2", regions=["r2"])])
    b = OppositionSpace(name="b", virtual_fingers=[
        VirtualFinger(name="b1", regions=["r3"]), VirtualFinger(name="b2", regions=["r4"])])
    rng = np.random.default_rng(3)
    sensed = {}
    for r in ("r1", "r2", "r3", "r4"):
        n = rng.normal(size=3)
        sensed[r] = (rng.normal(size=3) * 0.05, n / np.linalg.norm(n))
    options = dict(step_size=0.01, assumed_radius=0.05, moment_length=0.05)
    dut = evaluate_stage(SpaceStage(spaces=(a, b)), sensed, **options)
    alone = [evaluate_space(space, sensed, **options) for space in (a, b)]
    assert math.isclose(dut.error, alone[0].error + alone[1].error)
    for probe in alone:
        for region, delta in probe.displacements.items():
            np.testing.assert_array_equal(dut.displacements[region], delta)
    assert dut.complete and dut.step.displacements.shape == (4, 3)
    missing = evaluate_stage(SpaceStage(spaces=(a, b)),
                             {k: v for k, v in sensed.items() if k != "r4"}, **options)
    assert not missing.complete and missing.step is None and missing.missing_fingers == ("b2",)


def test_thumb_fingers_freeze_the_arms_but_not_the_wrists():
    """space_joint_mask: thumb-fingers move the wrists and hands, not the
    arms' joints proximal to the wrist; fingers the hands only; palms the
    arms only; a stage what any member may."""
    from drake_wbgrasp.controller.hand_model import space_joint_mask

    spaces = {s.name: s for s in _scenario("twoarm_box").opposition_spaces}
    names = ["r_shoulder", "r_wrist", "r_finger", "l_shoulder", "l_wrist", "l_finger"]

    class Hand:
        arm_mask = np.array([n.endswith(("shoulder", "wrist")) for n in names])
        wrist_mask = np.array([n.endswith("wrist") for n in names])

    def moved(space):
        return [n for n, m in zip(names, space_joint_mask(space, Hand), strict=True) if m]

    assert moved(spaces["thumb_fingers_right"]) == ["r_wrist", "r_finger", "l_wrist",
                                                    "l_finger"]
    assert moved(spaces["fingers_left"]) == ["r_finger", "l_finger"]
    assert moved(spaces["palms"]) == ["r_shoulder", "r_wrist", "l_shoulder", "l_wrist"]
    stage = SpaceStage(spaces=(spaces["palms"], spaces["fingers_left"]))
    assert moved(stage) == names


@pytest.mark.parametrize("text, field", [
    ("opposition_spaces: [{name: elbows, virtual_fingers: [{name: a, regions: "
     "[right_elbow_pad]}, {name: b, regions: [chest]}]}]\n"
     "schedules: [{name: s, spaces: [elbows]}]",
     "opposition_spaces[0].virtual_fingers[0].regions"),
    ("opposition_spaces: [{name: alone, virtual_fingers: [{name: a, regions: [chest]}]}]\n"
     "schedules: [{name: s, spaces: [alone]}]",
     "opposition_spaces[0].virtual_fingers"),
    ("schedules: [{name: s, spaces: [nothing]}]", "schedules[0].spaces"),
    ("schedules: [{name: s, spaces: [palms, fingers_left], stage_ends: [3, 5]}]",
     "schedules[0].stage_ends"),
    ("world: !Rigid {}", "world"),
])
def test_bad_two_armed_input_exits_2_with_one_line(text, field, tmp_path, capsys):
    """A region no model has, a space with one virtual finger, a schedule of an
    unknown space or with the wrong number of switches, a world no one has:
    exit 2, one line naming the field, nothing written."""
    out = tmp_path / "out"
    status = main(["--scenario-name", "twoarm_box", "--scenario-text", text,
                   "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith(f"error: {field}:"), err
    assert not out.exists()


def test_a_chest_region_on_the_hand_arm_exits_2(tmp_path, capsys):
    """The one-hand experiments command rejects a region only the upper body has."""
    from drake_wbgrasp.experiments.cli import main as experiments_main

    status = experiments_main([
        "--scenario-text", "metric_regions: [chest]", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith("error: metric_regions: chest")


@pytest.mark.slow
@pytest.mark.parametrize("name, experiment", [("twoarm_box", "box-sequence"),
                                              ("twoarm_drum", "drum-sequence")])
def test_a_short_two_armed_trial_keeps_the_invariants(name, experiment):
    """One trial of three probes (one a stage) in the kinematic world: ok, each
    probe in its stage, nothing inside the object, joints within limits."""
    from drake_wbgrasp.trial.logger import JOINT_LIMIT_TOLERANCE
    from drake_wbgrasp.trial.twoarm_runner import TwoArmTrialRunner

    scenario = _scenario(name, "experiment: {trials: 1, probes: 3}")
    dut = TwoArmTrialRunner(scenario).run(experiment, 0)
    assert dut.status == "ok", dut.message
    assert len(dut.probes) == 3
    stages = [row["opposition_space"] for row in dut.probes]
    assert len(set(stages)) == 3 and stages[0] == ("palms" if name == "twoarm_box"
                                                  else "arms_chest")
    assert dut.physics["max_penetration_m"] <= 0.0
    assert dut.physics["min_joint_limit_margin_rad"] >= -JOINT_LIMIT_TOLERANCE
    assert all(np.isfinite(row["net_force"]) for row in dut.probes)


def test_each_hands_view_moves_its_own_joints():
    """describe_sides: each view's palm is its side's, its arm and closing
    joints its own, its fingers its own; the whole robot's view has both."""
    from pydrake.multibody.tree import BodyIndex

    from drake_wbgrasp.controller.robot_description import describe_hand, describe_sides
    from drake_wbgrasp.station.kinematic import make_kinematic_station
    from drake_wbgrasp.station.kinematics import ActuatedKinematics, coupling_from_sdf

    station = make_kinematic_station(_scenario("twoarm_box"))
    scene = station.scene
    with open(scene.model_path) as model:
        kinematics = ActuatedKinematics(scene.plant, scene.robot, coupling_from_sdf(model.read()))
    full = describe_hand(scene, kinematics)
    sides = describe_sides(scene, kinematics, full)
    names = kinematics.joint_names
    assert len(sides) == 2 and len(full.digits) == 10 and full.arm_mask.sum() == 14
    for side, prefix in zip(sides, ("right_", "left_"), strict=True):
        moved = [n for n, a, c in zip(names, side.arm_mask, side.closing_direction,
                                      strict=True) if a or c]
        assert moved and all(n.startswith(prefix) for n in moved)
        assert side.arm_mask.sum() == 7 and side.wrist_mask.sum() == 2
        assert scene.plant.get_body(BodyIndex(side.palm_body_index)).name() == prefix + "palm"
        assert all(full.region_names[tip].startswith(prefix) for _, tip in side.digits)


@pytest.mark.slow
def test_a_two_armed_run_is_the_same_bytes_on_one_worker_or_two(tmp_path):
    """probes.csv and trials.csv do not depend on how trials are spread."""
    outs = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        assert main(["--scenario-name", "twoarm_box", "box-palms", "--trials", "2",
                     "--probes", "2", "--workers", workers, "--out", str(out)]) == 0
        outs.append(out)
    for name in ("probes.csv", "trials.csv"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
