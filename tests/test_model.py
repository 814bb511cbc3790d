"""The hand-arm model: parses strictly, has the paper's 19 DOF and every tactile region."""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from drake_wbgrasp.station.kinematics import coupling_from_sdf
from drake_wbgrasp.station.scene import ARM_JOINTS, TACTILE_REGIONS, make_parser, models_dir

SDF_FILES = sorted((models_dir() / "sdf").glob("*.sdf"))


def _plant():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="sap"), builder)
    return plant, scene_graph


@pytest.mark.parametrize("path", SDF_FILES, ids=lambda p: p.name)
def test_every_sdf_parses_strictly_without_warnings(path):
    """Each SDF in models/sdf parses under strict parsing with no warning."""
    plant, _ = _plant()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        models = make_parser(plant).AddModels(file_name=str(path))
    assert len(models) == 1


def test_model_is_addressed_by_package_url():
    """The model loads as package://drake_wbgrasp/sdf/hand_arm.sdf."""
    plant, _ = _plant()
    (robot,) = make_parser(plant).AddModels(url="package://drake_wbgrasp/sdf/hand_arm.sdf")
    assert plant.GetModelInstanceName(robot) == "hand_arm"


def test_nineteen_actuated_dofs_seven_arm_twelve_hand():
    """Exactly 19 actuators: the 7 arm joints and 12 hand joints, each with PD gains."""
    plant, _ = _plant()
    (robot,) = make_parser(plant).AddModels(url="package://drake_wbgrasp/sdf/hand_arm.sdf")
    plant.Finalize()
    names = [plant.get_joint_actuator(i).joint().name()
             for i in plant.GetJointActuatorIndices(robot)]
    assert len(names) == 19
    assert [n for n in names if n in ARM_JOINTS] == list(ARM_JOINTS)
    hand = [n for n in names if n not in ARM_JOINTS]
    assert len(hand) == 12
    fingers = {prefix: [n for n in hand if n.startswith(prefix)]
               for prefix in ("thumb", "index", "middle", "ring", "little", "palm_cup")}
    assert {k: len(v) for k, v in fingers.items()} == {
        "thumb": 3, "index": 3, "middle": 3, "ring": 1, "little": 1, "palm_cup": 1}
    for i in plant.GetJointActuatorIndices(robot):
        assert plant.get_joint_actuator(i).has_controller()


def test_coupled_joints_are_coupler_constraints_on_real_joints():
    """Index/middle distal, ring/little middle+distal and the ring cup (half the palm cup)
    are joints tied by coupler constraints."""
    text = (models_dir() / "sdf" / "hand_arm.sdf").read_text()
    coupling = coupling_from_sdf(text)
    coupled = sorted(c for c, _, _, _ in coupling)
    assert coupled == sorted([
        "index_distal_joint", "middle_distal_joint", "ring_middle_joint",
        "ring_distal_joint", "little_middle_joint", "little_distal_joint", "ring_cup_joint"])
    by_joint = {c: (leader, ratio) for c, leader, ratio, _ in coupling}
    assert by_joint["ring_cup_joint"] == ("palm_cup_joint", 0.5)
    plant, _ = _plant()
    make_parser(plant).AddModels(url="package://drake_wbgrasp/sdf/hand_arm.sdf")
    plant.Finalize()
    assert plant.num_constraints() == 7
    # Every phalanx is a body of its own.
    for region in TACTILE_REGIONS:
        if not region.startswith("palm"):
            assert plant.HasBodyNamed(region)


def test_joint_limits_are_finite_and_ordered():
    """Every joint has finite limits, lower below upper."""
    plant, _ = _plant()
    make_parser(plant).AddModels(url="package://drake_wbgrasp/sdf/hand_arm.sdf")
    plant.Finalize()
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    assert np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))
    assert np.all(lower < upper)


def test_generator_reproduces_committed_model(tmp_path, monkeypatch):
    """tools/generate_hand_arm.py writes exactly the committed SDF."""
    import importlib.util

    tool = Path(__file__).resolve().parent.parent / "tools" / "generate_hand_arm.py"
    spec = importlib.util.spec_from_file_location("generate_hand_arm", tool)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "generate_hand_arm", module)
    spec.loader.exec_module(module)
    out = tmp_path / "hand_arm.sdf"
    module.main(["--out", str(out)])
    assert out.read_text() == (models_dir() / "sdf" / "hand_arm.sdf").read_text()


#: Each shipped variant and the generator's options that write it
#: (models/sdf/README.md, "Variants").
VARIANTS = {
    "ring_coupling_1.0_0.8.sdf": ["--ring-coupling", "1.0,0.8"],
    "ring_coupling_0.7_0.5.sdf": ["--ring-coupling", "0.7,0.5"],
    "pads_graspit_tilts.sdf": ["--pads", "graspit-tilts"],
    "pads_graspit.sdf": ["--pads", "graspit"],
}


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_generator_reproduces_each_variant(name, tmp_path, monkeypatch):
    """Every committed variant is what tools/generate_hand_arm.py writes with its option."""
    import importlib.util

    tool = Path(__file__).resolve().parent.parent / "tools" / "generate_hand_arm.py"
    spec = importlib.util.spec_from_file_location("generate_hand_arm", tool)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "generate_hand_arm", module)
    spec.loader.exec_module(module)
    out = tmp_path / name
    module.main([*VARIANTS[name], "--out", str(out)])
    assert out.read_text() == (models_dir() / "sdf" / "variants" / name).read_text()
