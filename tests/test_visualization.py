"""Meshcat visualization: the HTML replay of a short trial holds the scene, the
drawing stays out of the physics, and the notebook helpers agree with the
controller."""

import math

import numpy as np
import pytest
from pydrake.geometry import Meshcat

from drake_wbgrasp import visualization
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.station.scene import TACTILE_REGIONS
from drake_wbgrasp.trial.runner import TrialRunner

SCENARIO = "experiment: {trials: 1, probes: 3, switch_probe: 2}"
EXPERIMENT, TRIAL = "proximal-distal", 0


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(text=SCENARIO)


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


@pytest.fixture(scope="module")
def replay(scenario, meshcat, tmp_path_factory):
    """(result, path) of one 3-probe trial recorded by run_trial_with_meshcat."""
    path = tmp_path_factory.mktemp("replay") / "trial.html"
    result = visualization.run_trial_with_meshcat(scenario, EXPERIMENT, TRIAL,
                                                  meshcat=meshcat, record_html=path)
    return result, path


@pytest.fixture(scope="module")
def visualized(scenario, meshcat):
    """(runner, result) of the same trial run with a VisualizedTrialRunner."""
    runner = visualization.VisualizedTrialRunner(scenario, meshcat)
    return runner, runner.run(EXPERIMENT, TRIAL)


@pytest.mark.slow
def test_replay_html_holds_the_scene(replay):
    """The file is Meshcat's self-contained page with the robot, the cylinder,
    the contact drawing and an animation of them."""
    result, path = replay
    assert result.status == "ok", result.message
    assert len(result.probes) == 3
    html = path.read_text(encoding="utf-8")
    assert html.lstrip().startswith("<!DOCTYPE html>")
    assert "MeshCat" in html  # the viewer's code is inlined: no server needed
    assert "<script src=" not in html
    paths = visualization.html_scene_paths(html)
    for expected in ("/drake/visualizer/hand_arm/palm",
                     "/drake/visualizer/object/cylinder/object/cylinder_visual",
                     "/drake/contacts/net_force", "/drake/contacts/net_moment"):
        assert expected in paths, expected
    for region in TACTILE_REGIONS:
        assert any(p.startswith("/drake/visualizer/hand_arm/") and region in p
                   for p in paths), region
        assert f"/drake/contacts/{region}" in paths, region
    animations = [command for command in visualization.html_commands(html)
                  if b"set_animation" in command]
    assert len(animations) == 1
    for moving in (b"/drake/visualizer/hand_arm/index_distal", b"/drake/contacts/net_force",
                   b"/drake/contacts/palm_thumb_base", b".visible", b".scale"):
        assert moving in animations[0], moving


@pytest.mark.slow
def test_visualizer_leaves_the_physics_alone(scenario, visualized):
    """The visualized trial's probe rows equal a plain TrialRunner's, exactly."""
    _, result = visualized
    plain = TrialRunner(scenario).run(EXPERIMENT, TRIAL)
    assert result.status == plain.status == "ok"
    assert result.probes == plain.probes


@pytest.mark.slow
def test_contact_visualizer_only_reads_the_tactile_ports(visualized):
    """It has no outputs and no state, and reads the grasp diagram's exported
    tactile ports."""
    runner, _ = visualized
    diagram = runner.diagram(EXPERIMENT).diagram
    dut = diagram.GetSubsystemByName("contact_visualizer")
    assert dut.num_output_ports() == 0
    context = dut.CreateDefaultContext()
    assert context.num_discrete_state_groups() == 0
    assert context.num_abstract_states() == 0
    assert context.num_continuous_states() == 0
    connections = {(inp.get_name(), dut_in): (out.get_name(), out.get_output_port(i).get_name())
                   for (inp, dut_in), (out, i) in diagram.connection_map().items()
                   if inp is dut}
    for port in ("force", "position", "normal"):
        index = dut.GetInputPort(f"tactile_{port}").get_index()
        assert connections[("contact_visualizer", index)] == ("grasp", f"tactile_{port}")


@pytest.mark.slow
def test_explain_probe_recomputes_the_controllers_displacements(scenario, visualized):
    """The breakdown's displacements are the snapshot's, its moment step leaves
    f unchanged to first order, and its errors are the logged error."""
    runner, result = visualized
    snapshot = visualization.last_probe(runner.diagram(EXPERIMENT), runner.final_context())
    assert snapshot.probe == 3
    space = scenario.opposition_spaces[snapshot.space_index]
    assert space.name == "thumb_fingers"
    dut = visualization.explain_probe(snapshot, space, scenario.controller)
    assert len(dut.finger_names) == 2
    # The first probe of the space: a new search, a step from here at full scale.
    assert snapshot.decision == "step" and dut.step_scale == 1.0
    assert np.abs(dut.displacements).max() > 0.0
    for i, region in enumerate(snapshot.regions):
        expected = dut.region_displacements.get(region, np.zeros(3))
        np.testing.assert_allclose(snapshot.displacements[i], expected, atol=1e-12)
    np.testing.assert_allclose(dut.force_change_of_moment_step, 0.0, atol=1e-9)
    np.testing.assert_allclose(dut.gradient, dut.force_gradient
                               + dut.projected_moment_gradient, atol=1e-12)
    assert dut.moment_length == scenario.controller.assumed_radius  # moment_length null
    assert math.isclose(dut.force_error + dut.moment_error / dut.moment_length**2,
                        result.probes[-1]["error"], rel_tol=1e-9)
    assert math.isclose(dut.error, result.probes[-1]["error"], rel_tol=1e-9)


@pytest.mark.slow
def test_sensed_contacts_lie_on_the_true_surface(scenario, visualized):
    """Sensed positions are within 2 mm of the cylinder's side and sensed
    normals within 10 degrees of its true inward normals."""
    runner, _ = visualized
    snapshot = visualization.last_probe(runner.diagram(EXPERIMENT), runner.final_context())
    errors = visualization.surface_errors(scenario, visualization.probe_contacts(snapshot))
    assert len(errors) >= 4
    for error in errors:
        assert error.on_side, error
        assert abs(error.distance_m) < 0.002, error
        assert error.normal_error_deg < 10.0, error


@pytest.mark.slow
def test_sensed_contacts_now_match_the_sensor(scenario, visualized):
    """sensed_contacts reads the regions above the force threshold, with unit normals."""
    runner, _ = visualized
    sensed = visualization.sensed_contacts(runner.diagram(EXPERIMENT), runner.final_context(),
                                           scenario)
    assert "palm_finger_base" in sensed
    for position, normal in sensed.values():
        assert np.isfinite(position).all()
        assert math.isclose(np.linalg.norm(normal), 1.0, rel_tol=1e-9)


@pytest.mark.slow
def test_draw_probe_and_plot(scenario, meshcat, visualized):
    """draw_probe puts each contact in Meshcat; the cross-section plot draws them."""
    from matplotlib.figure import Figure

    runner, _ = visualized
    snapshot = visualization.last_probe(runner.diagram(EXPERIMENT), runner.final_context())
    visualization.draw_probe(meshcat, snapshot, metric_regions=scenario.metric_regions)
    for region in snapshot.regions:
        assert meshcat.HasPath(f"/drake/probe/{region}")
    axes = Figure().subplots()
    visualization.plot_sensed_vs_true(scenario, visualization.probe_contacts(snapshot), axes)
    assert len(axes.lines) == 1 + len(snapshot.regions)  # the surface and a dot each


@pytest.mark.slow
def test_fingers_across_axis_at_the_start(scenario, visualized):
    """The start's finger direction is the sampled yaw from across the axis."""
    from drake_wbgrasp.trial.starts import sample_initial_condition

    runner, _ = visualized
    grasp, context = visualization.show_start(runner, EXPERIMENT, TRIAL)
    yaw = sample_initial_condition(scenario, TRIAL)["yaw_deg"]
    tilt = scenario.robot_start.tilt_deg_max
    angle = visualization.fingers_across_axis_deg(grasp, context, scenario)
    assert abs(angle - abs(yaw)) < 1.5 * tilt


def test_opposition_angle():
    """|n1 + n2| = 2 is no opposition, 0 is full opposition."""
    assert visualization.opposition_angle_deg(2.0) == pytest.approx(0.0)
    assert visualization.opposition_angle_deg(0.0) == pytest.approx(180.0)
    assert visualization.opposition_angle_deg(math.sqrt(2.0)) == pytest.approx(90.0)


@pytest.mark.slow
def test_experiments_command_records_one_html_replay_per_trial(tmp_path):
    """`--record DIR` writes a replay per trial holding the scene, beside the usual outputs."""
    from drake_wbgrasp.experiments.cli import main

    record = tmp_path / "replays"
    status = main(["palmar", "--trials", "1", "--probes", "2", "--switch-probe", "1",
                   "--workers", "2", "--record", str(record), "--out", str(tmp_path / "out")])
    assert status == 0
    (replay,) = sorted(record.glob("*.html"))
    assert replay.name == "palmar_trial000.html"
    text = replay.read_text()
    assert any("hand_arm" in path for path in visualization.html_scene_paths(text))
    assert (tmp_path / "out" / "probes.csv").is_file()


@pytest.mark.parametrize("rpy_deg", [[0.0, 90.0, 0.0], [0.0, 90.0, 60.0]])
def test_the_replay_camera_looks_down_on_the_grasp_from_the_fingers_side(rpy_deg):
    """The replay's camera is above the object's top, at its distance, on the
    side the fingers wrap to (+across, as in docs/meshcat.png), and looks at
    the object half a radius above its axis (issue 26: the first camera was low, on the other
    side, with the hand behind the cylinder)."""
    scenario = load_scenario(text=f"object: {{rpy_deg: {rpy_deg}}}")
    position, target = visualization.grasp_camera(scenario, distance=0.3)
    centre, across, top = visualization.inspection.cross_section_basis(scenario)
    assert np.linalg.norm(position - target) == pytest.approx(0.3)
    np.testing.assert_allclose(target, centre + 0.5 * scenario.object.radius * top, atol=1e-12)
    view = position - target
    assert view @ top > 0.3 * 0.3 and view @ across > 0.3 * 0.3
    assert position[2] > target[2]
