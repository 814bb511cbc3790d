"""The whole diagram: named systems, the connections the design card lists, a short trial."""

import itertools

import numpy as np
import pytest

from drake_wbgrasp.diagram import build_grasp_diagram
from drake_wbgrasp.scenario import load_scenario
from drake_wbgrasp.trial import TrialRunner

SCENARIO = """
experiment: {trials: 1, probes: 3, switch_probe: 2}
"""

NAMES = ("plant", "scene_graph", "tactile_sensor", "grasp_controller", "sequencer",
         "probe_logger")


@pytest.fixture(scope="module")
def dut():
    return build_grasp_diagram(load_scenario(text=SCENARIO), "proximal-distal")


def _connections(diagram):
    """{(input system name, input port name): (output system name, output port name)}."""
    result = {}
    for (in_system, in_index), (out_system, out_index) in diagram.connection_map().items():
        result[(in_system.get_name(), in_system.get_input_port(in_index).get_name())] = (
            out_system.get_name(), out_system.get_output_port(out_index).get_name())
    return result


def test_named_subsystems(dut):
    """Plant, scene graph, sensor, controller, sequencer and logger are there by name."""
    for name in NAMES:
        assert dut.diagram.HasSubsystemNamed(name), name


def test_connections_of_the_design_card(dut):
    """Plant -> sensor -> controller -> plant; controller <-> sequencer; controller -> logger."""
    c = _connections(dut.diagram)
    assert c[("tactile_sensor", "contact_results")] == ("plant", "contact_results")
    for port in ("force", "position", "normal"):
        assert c[("grasp_controller", f"tactile_{port}")] == ("tactile_sensor", port)
    assert c[("grasp_controller", "robot_state")] == ("plant", "hand_arm_state")
    assert c[("plant", "hand_arm_desired_state")] == ("grasp_controller", "desired_state")
    assert c[("grasp_controller", "active_space")] == ("sequencer", "active_space")
    assert c[("sequencer", "probes_done")] == ("grasp_controller", "probes_done")
    assert c[("probe_logger", "last_probe")] == ("grasp_controller", "last_probe")
    assert c[("probe_logger", "query_object")] == ("scene_graph", "query")


def test_controller_acts_only_through_the_desired_state(dut):
    """The only plant input fed by a non-geometry system is the robot's desired state."""
    c = _connections(dut.diagram)
    plant_inputs = {port: source for (system, port), source in c.items() if system == "plant"}
    assert set(plant_inputs) == {"geometry_query", "hand_arm_desired_state"}
    # And the controller does not see the object: none of its inputs comes
    # from the scene graph or from the plant's object state.
    for (system, port), (source, _) in c.items():
        if system == "grasp_controller":
            assert source in ("plant", "tactile_sensor", "sequencer"), (port, source)
            if source == "plant":
                assert port == "robot_state"


def test_exported_ports(dut):
    """The diagram exports the tactile readings, the command and the active space by name."""
    names = {dut.diagram.get_output_port(i).get_name()
             for i in range(dut.diagram.num_output_ports())}
    assert {"tactile_force", "tactile_position", "tactile_normal", "desired_state",
            "active_space", "robot_state", "controller_mode"} <= names


def test_a_short_trial_logs_every_probe_with_the_schedule():
    """Three probes run; probes 1-2 palmar, 3 thumb-fingers; times increase; physics sane."""
    runner = TrialRunner(load_scenario(text=SCENARIO))
    result = runner.run("proximal-distal", 0)
    assert result.status == "ok", result.message
    assert [row["probe"] for row in result.probes] == [1, 2, 3]
    assert [row["opposition_space"] for row in result.probes] == [
        "palmar", "palmar", "thumb_fingers"]
    times = [row["sim_time"] for row in result.probes]
    assert all(b > a for a, b in itertools.pairwise(times))
    for row in result.probes:
        assert np.isfinite(row["net_force"]) and np.isfinite(row["net_moment"])
        assert row["n_contacts"] >= 1
        assert row["untracked_contacts"] == 0
    assert result.physics["max_penetration_m"] < 0.003
    assert result.physics["min_joint_limit_margin_rad"] > -0.02


def test_bad_experiment_name_is_rejected():
    """An unknown experiment is a one-line ValueError naming it."""
    with pytest.raises(ValueError) as info:
        build_grasp_diagram(load_scenario(text=SCENARIO), "fingertips")
    assert "fingertips" in str(info.value)


def test_bad_opposition_space_region_is_rejected():
    """An opposition space naming a region the hand lacks fails at build time."""
    text = SCENARIO + """
opposition_spaces:
  - name: palmar
    virtual_fingers:
      - {name: a, regions: [palm_thumb_base]}
      - {name: b, regions: [elbow_pad]}
"""
    with pytest.raises(ValueError) as info:
        build_grasp_diagram(load_scenario(text=text), "palmar")
    assert "elbow_pad" in str(info.value)


def test_proximal_to_distal_order_from_the_kinematic_tree():
    """On the real hand-arm the palm is shallower than the fingertips: palmar runs first."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_wbgrasp.diagram import experiment_schedule
    from drake_wbgrasp.opposition import region_depths_from_plant
    from drake_wbgrasp.scene import add_scene

    scenario = load_scenario(text=SCENARIO)
    scene = add_scene(DiagramBuilder(), scenario)
    depth = region_depths_from_plant(scene.plant, scene.region_body, scene.robot)
    assert depth["palm_thumb_base"] == depth["palm_finger_base"] == 7  # the arm's 7 joints
    assert depth["index_distal"] == 11  # + yaw, proximal, middle, distal
    # Reverse the scenario's order: the tree, not the list, decides.
    reordered = load_scenario(text=SCENARIO)
    reordered.opposition_spaces = list(reversed(reordered.opposition_spaces))
    stages, ends = experiment_schedule(reordered, "convergence", depth)
    names = [reordered.opposition_spaces[i].name for i in stages]
    assert names == ["palmar", "thumb_fingers"] and ends is None
