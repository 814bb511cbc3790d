"""The humanoid upper body (models/sdf/upper_body.sdf): it parses strictly, its
generator reproduces it, its left side is the mirror of its right, and it has the
proximal tactile regions the paper's section 6 asks for."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_wbgrasp.station.model_files import models_dir
from drake_wbgrasp.station.scene import make_parser

URL = "package://drake_wbgrasp/sdf/upper_body.sdf"
TOOL = Path(__file__).resolve().parents[1] / "tools" / "generate_upper_body.py"


@pytest.fixture(scope="module")
def dut():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    (instance,) = make_parser(plant).AddModels(url=URL)
    plant.Finalize()
    return plant, scene_graph, instance


def test_generator_reproduces_committed_model(tmp_path, monkeypatch):
    """tools/generate_upper_body.py writes exactly the committed SDF."""
    spec = importlib.util.spec_from_file_location("generate_upper_body", TOOL)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "generate_upper_body", module)
    spec.loader.exec_module(module)
    out = tmp_path / "upper_body.sdf"
    module.main(["--out", str(out)])
    assert out.read_text() == (models_dir() / "sdf" / "upper_body.sdf").read_text()


def test_two_arms_of_seven_joints_and_hands_of_twelve(dut):
    """38 actuators: per side the hand-arm's 7 arm and 12 hand joints, by the same names
    with a side prefix; the torso is welded to the world."""
    plant, _, instance = dut
    names = {plant.get_joint_actuator(i).joint().name()
             for i in plant.GetJointActuatorIndices(instance)}
    assert len(names) == 38
    for side in ("right", "left"):
        for joint in ("shoulder_yaw", "elbow", "wrist_yaw", "palm_cup_joint",
                      "index_proximal_joint", "thumb_yoke"):
            assert f"{side}_{joint}" in names
    assert plant.GetJointByName("torso_weld").num_positions() == 0


def test_left_is_the_mirror_of_right_at_any_configuration(dut):
    """At random joint positions, the same on both sides, every left body's pose is the
    right one's reflected through the torso's sagittal plane (y -> -y)."""
    plant, _, instance = dut
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    q = np.zeros(plant.num_positions())
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if joint.num_positions() == 1 and joint.name().startswith("right_"):
            other = plant.GetJointByName("left_" + joint.name()[len("right_"):])
            value = rng.uniform(max(joint.position_lower_limits()[0], -2.0),
                                min(joint.position_upper_limits()[0], 2.0))
            q[joint.position_start()] = q[other.position_start()] = value
    plant.SetPositions(context, q)
    M = np.diag([1.0, -1.0, 1.0])
    compared = 0
    for index in plant.GetBodyIndices(instance):
        body = plant.get_body(index)
        if not body.name().startswith("right_"):
            continue
        X_WR = plant.EvalBodyPoseInWorld(context, body)
        X_WL = plant.EvalBodyPoseInWorld(
            context, plant.GetBodyByName("left_" + body.name()[len("right_"):]))
        np.testing.assert_allclose(M @ X_WR.translation(), X_WL.translation(), atol=1e-12)
        np.testing.assert_allclose(M @ X_WR.rotation().matrix() @ M,
                                   X_WL.rotation().matrix(), atol=1e-12)
        compared += 1
    assert compared == 26  # the hand-arm's bodies but its base


def test_proximal_tactile_regions_on_chest_and_arms(dut):
    """Compliant hydroelastic collision geometry (the tactile regions) on the chest, both
    upper arms and forearms, and each hand's 17 regions, side-prefixed."""
    plant, scene_graph, instance = dut
    inspector = scene_graph.model_inspector()
    names = set()
    for index in plant.GetBodyIndices(instance):
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(index)):
            names.add(inspector.GetName(geometry).split("::")[-1])
    for region in ("chest", "right_upper_arm_sleeve", "right_forearm_sleeve",
                   "left_upper_arm_sleeve", "left_forearm_sleeve",
                   "right_palm_thumb_base", "left_palm_thumb_base", "left_little_distal"):
        assert region in names, region
