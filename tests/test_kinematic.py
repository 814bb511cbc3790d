"""The kinematic world (docs/kinematic.md): its scenario, its station's ports,
the guarded closing, the sensed contact on a cylinder, the resolved-rate
displacement, a gradient step, step size 0, determinism, and one trial in
each world through the experiments code (those that run trials are slow:
they simulate)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drake_wbgrasp.controller.probe import MotionTarget, executed_length
from drake_wbgrasp.experiments.cli import _parser, main, scenario_layers
from drake_wbgrasp.experiments.runner import run
from drake_wbgrasp.scenario.errors import InputError
from drake_wbgrasp.scenario.schema import load_scenario, scenario_from_layers
from drake_wbgrasp.scenario.world import Hydroelastic, Kinematic
from drake_wbgrasp.station.interface import STATION_INPUTS, STATION_OUTPUTS
from drake_wbgrasp.station.object_geometry import (
    box_in_cylinder_depth,
    box_to_segment_distance,
    object_pose,
)
from drake_wbgrasp.station.scene import TACTILE_REGIONS
from drake_wbgrasp.trial.runner import TrialRunner

KINEMATIC = "world: !Kinematic {}\nexperiment: {trials: 1, probes: %d, switch_probe: 1}\n"


def _runner(probes: int = 2, extra: str = "") -> TrialRunner:
    return TrialRunner(load_scenario(text=KINEMATIC % probes + extra))


@pytest.fixture(scope="module")
def dut():
    """A kinematic runner with the palmar diagram built and trial 0's first
    probe taken."""
    runner = _runner(1)
    result = runner.run("palmar", 0)
    assert result.status == "ok", result.message
    return runner


def _state(runner, experiment="palmar"):
    grasp = runner.diagram(experiment)
    context = runner.last_simulator.get_context()
    return grasp, grasp.controller.state(grasp.controller.GetMyContextFromRoot(context))


def _distances(grasp, qa, radius: float, length: float) -> np.ndarray:
    """Every tactile region's signed distance to the cylinder at qa, m, by
    the exact geometry and an algorithm of its own (the box's distance to
    the axis segment less the radius: a golden-section search; inside, the
    box's exact depth), from the poses of the station's scene graph (not
    through the oracle)."""
    station = grasp.station
    context = station.diagram.CreateDefaultContext()
    station.set_positions_in(context, grasp.kinematics.full_positions(qa))
    query = station.diagram.GetOutputPort("query_object").Eval(context)
    scene = station.scene
    X_WC = query.GetPoseInWorld(scene.object_geometry)
    ends = [X_WC.multiply([0.0, 0.0, z]) for z in (-0.5 * length, 0.5 * length)]
    distances = []
    for name in TACTILE_REGIONS:
        geometry = scene.region_geometry[name]
        half = 0.5 * np.asarray(query.inspector().GetShape(geometry).size())
        X_WB = query.GetPoseInWorld(geometry)
        a, b = (X_WB.inverse().multiply(end) for end in ends)
        depth = box_in_cylinder_depth(X_WB, half, X_WC, radius, length)
        distances.append(-depth if depth > 0.0 else box_to_segment_distance(a, b, half) - radius)
    return np.array(distances)


def test_world_loads_by_tag_and_keeps_it_untagged():
    """`world: !Kinematic {...}` picks the world; an untagged mapping sets the
    current world's fields; the default stays hydroelastic."""
    assert isinstance(load_scenario().world, Hydroelastic)
    assert isinstance(load_scenario(text="world: {}").world, Hydroelastic)
    scenario = load_scenario(text="world: !Kinematic {closing: together}")
    assert isinstance(scenario.world, Kinematic) and scenario.world.closing == "together"
    parser = _parser()
    layers = scenario_layers(parser.parse_args(
        ["--world", "kinematic", "--scenario-text", "world: {contact_distance: 0.0003}"]))
    world = scenario_from_layers(layers).world
    assert isinstance(world, Kinematic) and world.contact_distance == 0.0003


@pytest.mark.parametrize("text, field", [
    ("world: !Kinematic {closing: sideways}", "world.closing"),
    ("world: !Kinematic {contact_distance: -1.0}", "world.contact_distance"),
    ("world: !Kinematic {contact_tolerance: 0.001}", "world.contact_tolerance"),
])
def test_bad_world_values_name_the_field(text, field):
    """A bad kinematic field is one InputError naming it."""
    with pytest.raises(InputError) as error:
        load_scenario(text=text)
    assert error.value.field == field


def test_bad_world_option_exits_2(tmp_path, capsys):
    """`--world nope`: exit 2, one line naming the option and the worlds, nothing written."""
    assert main(["--world", "nope", "--out", str(tmp_path / "out")]) == 2
    line = capsys.readouterr().err.strip()
    assert line == "error: --world: nope: one of hydroelastic, kinematic"
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_station_exports_the_seam_ports(dut):
    """The kinematic station exports the seam's ports, the same as the
    hydroelastic one, and the kinematic controller has GraspController's."""
    station = dut.diagram("palmar").station.diagram
    assert [station.get_input_port(i).get_name() for i in range(station.num_input_ports())] \
        == list(STATION_INPUTS)
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert outputs == set(STATION_OUTPUTS)


@pytest.mark.slow
def test_closing_stops_in_the_contact_band_and_never_inside(dut):
    """After a probe's closing every touching region lies within the contact
    distance of the object and no region is inside it (by the exact
    geometry, computed apart from the world's own reading); every
    configuration a motion ended in was clear."""
    grasp, state = _state(dut)
    config, cylinder = dut.scenario.world, dut.scenario.object
    d = _distances(grasp, state.qa, cylinder.radius, cylinder.length)
    touching = np.array([name in state.last_probe.regions for name in TACTILE_REGIONS])
    assert touching.sum() >= 3
    assert np.all(d >= 0.0), d
    assert np.all(d[touching] <= config.contact_distance + 1e-9), d[touching]
    assert np.all(d[~touching] > config.contact_distance - 1e-9)
    assert grasp.station.oracle.least_distance >= 0.0


@pytest.mark.slow
def test_sensed_normal_on_the_cylinder_is_the_analytic_one(dut):
    """Each sensed contact lies on the cylinder's surface and its normal is the
    cylinder's inward radial normal there (to round-off)."""
    _, state = _state(dut)
    snapshot = state.last_probe
    X_OW = object_pose(dut.scenario.object).inverse()
    radius = dut.scenario.object.radius
    for p_W, n_W in zip(snapshot.positions, snapshot.normals, strict=True):
        p_O = X_OW.multiply(p_W)
        radial = np.array([p_O[0], p_O[1], 0.0])
        assert abs(np.linalg.norm(radial) - radius) < 1e-9
        inward_O = -radial / np.linalg.norm(radial)
        np.testing.assert_allclose(X_OW.rotation().multiply(n_W), inward_O, atol=1e-9)


@pytest.mark.slow
def test_a_reachable_displacement_is_executed_to_tolerance(dut):
    """A fingertip point lifted off the object and asked to move 5 mm (well
    inside its joints' reach) gets there to the motion tolerance."""
    grasp, state = _state(dut)
    motions = grasp.controller.motions
    lifted, _ = motions.lift(state.qa)
    hand = grasp.hand
    tip = TACTILE_REGIONS.index("index_distal")
    body = hand.region_body_index[tip]
    motions.hk.set_configuration(lifted)
    start = motions.hk.point_world(body, np.zeros(3))
    target = MotionTarget("index_distal", body, np.zeros(3),
                          start + np.array([0.0, 0.0, 0.005]), start)
    mask = np.ones_like(hand.arm_mask)  # arm and hand
    end, worst, limited = motions.resolved_rate(lifted, (target,), mask)
    assert worst < dut.scenario.world.motion_tolerance and not limited
    moved = executed_length((target,), motions.ends(end, (target,)))
    assert abs(moved - 0.005) < 1e-5


@pytest.mark.slow
def test_a_gradient_step_lowers_the_error_from_a_known_pose():
    """Seed 0, trial 0, palmar: the first probe's step (10 mm down the
    gradient) lowers the palmar error at the second probe."""
    runner = _runner(2)
    result = runner.run("palmar", 0)
    assert result.status == "ok", result.message
    first, second = result.probes
    assert first["decision"] == "step" and first["complete"] == 1
    assert second["error"] < first["error"] - 0.05, (first["error"], second["error"])


@pytest.mark.slow
def test_step_size_zero_probes_the_same_grasp_again():
    """At step size 0 every probe after the first senses the very same
    contacts: the probe-to-probe jump of the net force is 0."""
    runner = _runner(5, "controller: {step_size: 0.0}\n")
    for experiment in ("palmar", "thumb-fingers"):
        result = runner.run(experiment, 1)
        assert result.status == "ok", result.message
        forces = [row["net_force"] for row in result.probes]
        contacts = {row["contacts"] for row in result.probes}
        assert len(contacts) == 1, contacts
        assert np.max(np.abs(np.diff(forces))) == 0.0, forces


@pytest.mark.slow
def test_the_same_seed_gives_the_same_rows_in_any_order():
    """Two runners, trials taken in opposite orders: the same rows, value for
    value (a trial depends only on the seed and its index)."""
    a, b = _runner(3), _runner(3)
    first = [a.run("proximal-distal", t).probes for t in (0, 1)]
    second = [b.run("proximal-distal", t).probes for t in (1, 0)][::-1]
    assert first == second


@pytest.mark.slow
def test_corner_bounds_hold_for_small_motions(dut):
    """The oracle's configuration-free lever bounds: no tactile corner moves
    farther than the bound under small random hand-joint motions from a
    grasp (corners by forward kinematics)."""
    grasp, state = _state(dut)
    oracle, hk = grasp.station.oracle, grasp.controller.hk
    rng = np.random.default_rng(0)
    arm = grasp.hand.arm_mask
    for _ in range(20):
        delta = np.where(arm, 0.0, rng.normal(scale=0.05, size=len(state.qa)))
        bound = oracle._corner_speeds(state.qa, delta)[:len(TACTILE_REGIONS)]
        before = hk.corners_at(state.qa)
        after = hk.corners_at(state.qa + delta)
        moved = np.linalg.norm(after - before, axis=2).max(axis=1)
        assert np.all(moved <= bound + 1e-12), (moved - bound).max()


@pytest.mark.slow
@pytest.mark.parametrize("world", ["hydroelastic", "kinematic"])
def test_one_trial_in_each_world_through_the_experiments_code(world, tmp_path):
    """The experiments' run, unchanged, runs one palmar trial in either world
    (in this process) and its summary names the world."""
    layers = scenario_layers(_parser().parse_args(
        ["--world", world, "--trials", "1", "--probes", "2"]))
    scenario = scenario_from_layers(layers)
    status = run(scenario=scenario, experiments=["palmar"], out_dir=tmp_path, workers=1)
    assert status == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["world"] == world
    assert summary["trials_failed"] == 0
    assert f"- world: {world}" in (tmp_path / "report.md").read_text()
    probes = (tmp_path / "probes.csv").read_text().splitlines()
    assert len(probes) == 1 + 2
