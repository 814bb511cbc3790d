"""Any object: every shape loads, runs both opposition spaces with its physics
checked and its sensing true to its surface; its geometry is exact; bad
object input is one line, exit 2, nothing written."""

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from guarantees import assert_search
from pydrake.math import RigidTransform, RollPitchYaw

from drake_wbgrasp.experiments import cli
from drake_wbgrasp.scenario import objects
from drake_wbgrasp.scenario.schema import load_scenario, scenario_from_layers
from drake_wbgrasp.station import object_files
from drake_wbgrasp.station.object_geometry import box_vertices, object_geometry
from drake_wbgrasp.station.scene import models_dir
from drake_wbgrasp.trial.diagram import controller_config
from drake_wbgrasp.trial.logger import JOINT_LIMIT_TOLERANCE
from drake_wbgrasp.trial.runner import TrialRunner

HANDRAIL = "package://drake_wbgrasp/meshes/handrail.obj"
HANDLE = "package://drake_wbgrasp/meshes/drill_handle.obj"
SHAPES = {
    "cylinder": "object: !Cylinder {}",
    "box": "object: !Box {}",
    "sphere": "object: !Sphere {}",
    "capsule": "object: !Capsule {}",
    "handrail": f"object: !Mesh {{url: {HANDRAIL}}}",
}
#: The shapes whose sensing is checked against the true surface.
TACTILE_CHECKED = ("box", "sphere", "handrail")
SHORT = "\nexperiment: {trials: 1, probes: 2, switch_probe: 1}"


# --- A short trial of each shape. ------------------------------------------------------


#: The experiments each shape runs: each opposition space from a trial's first probe
#: (proximal-distal is these two in sequence, and its switch does not depend on the
#: shape: it runs on the cylinder in tests/test_closed_loop.py and the end-to-end run).
SHAPE_EXPERIMENTS = ("palmar", "thumb-fingers")


@pytest.fixture(scope="module")
def trials():
    """shape -> (runner, {experiment: trial 0's TrialResult}), one runner per shape."""
    results = {}
    for shape, text in SHAPES.items():
        runner = TrialRunner(load_scenario(text=text + SHORT))
        results[shape] = (runner, {name: runner.run(name, 0) for name in SHAPE_EXPERIMENTS})
    return results


@pytest.mark.slow
@pytest.mark.parametrize("shape", SHAPES)
def test_each_shape_runs_both_opposition_spaces_with_sound_physics(trials, shape):
    """Trial 0 of palmar and of thumb-fingers is ok with every probe logged and finite, the
    robot no deeper in the object than the bound, its joints within their limits, nothing
    touching the object but the tactile regions, and the search's bookkeeping kept."""
    runner, results = trials[shape]
    for experiment, result in results.items():
        assert result.status == "ok", (experiment, result.message)
        assert len(result.probes) == 2
        for row in result.probes:
            assert all(math.isfinite(v) for v in row.values() if isinstance(v, float)), row
        physics = result.physics
        assert 0.0 <= physics["max_penetration_m"] < runner.scenario.max_penetration
        assert physics["min_joint_limit_margin_rad"] > -JOINT_LIMIT_TOLERANCE
        assert physics["untracked_contacts"] == 0
        assert result.outcome["best_net_force"] >= 0.0
        assert_search(result.probes, runner.scenario)


@pytest.mark.slow
@pytest.mark.parametrize("shape", TACTILE_CHECKED)
def test_sensed_contacts_lie_on_the_true_surface(trials, shape):
    """At every experiment's last probe each sensed position is within 2 mm of the true
    object's surface and each sensed normal within 5 degrees of its inward normal there."""
    _, results = trials[shape]
    for experiment, result in results.items():
        assert result.outcome["sensing_position_error_m"] < 0.002, (experiment, result.outcome)
        assert result.outcome["sensing_normal_error_deg"] < 5.0, (experiment, result.outcome)


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["box", "handrail"])
def test_the_hold_test_sets_the_object_free(trials, shape):
    """The hold test builds the object as a free body, loads it downward and watches its
    penetration on the true shape (under its bound, and 0 nowhere it was positive)."""
    from drake_wbgrasp.trial.hold_test import HoldTester, final_grasp

    runner, results = trials[shape]
    assert results["thumb-fingers"].status == "ok"  # the runner's last trial
    positions, command = final_grasp(runner, "thumb-fingers")
    result = HoldTester(runner.scenario).run(positions, command, directions=("plus_x",),
                                             slip=False)
    assert result.status == "ok", result.message
    assert 0.0 < result.max_penetration_m < runner.scenario.hold_test.max_penetration_m
    assert math.isfinite(result.directions[0].translation_m)


# --- The geometry of each shape. -------------------------------------------------------


def _point_depths(shape, p_O: np.ndarray) -> np.ndarray:
    """Each point's depth inside the object (0 outside), from its nearest surface point."""
    nearest, inward = shape.nearest_surface(p_O)
    return np.maximum(np.einsum("ij,ij->i", nearest - p_O, -inward), 0.0)


GEOMETRIES = {
    "box": objects.Box(), "sphere": objects.Sphere(), "capsule": objects.Capsule(),
    "handrail": objects.Mesh(url=HANDRAIL), "handle": objects.Mesh(url=HANDLE),
}


@pytest.mark.parametrize("name", GEOMETRIES)
def test_box_depth_is_the_deepest_of_a_dense_sampling_of_the_box(name):
    """For a robot-sized box placed at random across the surface, the exact depth is no
    less than the deepest of 17^3 points of the box (their depths from the nearest surface
    point) and exceeds it by at most half a grid cell's diagonal (depth changes by at most
    the distance moved) up to 5 mm; on a mesh a deeper box is at least 3 mm deep, past the
    trials' bound."""
    config = GEOMETRIES[name]
    shape = object_geometry(config)
    X_WO = RigidTransform(RollPitchYaw(np.radians(config.rpy_deg)), config.position)
    half = np.array([0.009, 0.0065, 0.0065])  # a fingertip
    grid = np.stack(np.meshgrid(*[np.linspace(-1, 1, 17)] * 3), axis=-1).reshape(-1, 3) * half
    slack = 0.5 * np.linalg.norm(2 * half / 16)
    rng = np.random.default_rng(3)
    deep = 0
    for _ in range(12):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        surface, inward = shape.nearest_surface(direction[None, :] * 0.2)
        R_OB = RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)).ToRotationMatrix()
        # The box reaches about `reach` (up to 4 mm) past the surface point.
        support = float(np.abs(R_OB.matrix().T @ inward[0]) @ half)
        centre_O = surface[0] - inward[0] * (rng.uniform(0.0, 0.004) - support)
        X_OB = RigidTransform(R_OB, centre_O)
        X_WB = X_WO.multiply(X_OB)
        exact = shape.box_depth(X_WB, half, X_WO)
        sampled = float(_point_depths(shape, X_OB.multiply(grid.T).T).max())
        if sampled < 0.005:
            assert sampled - 1e-9 <= exact <= sampled + slack, (exact, sampled)
        else:  # deep into a mesh: reported past the trials' 3 mm bound
            assert exact >= 0.003, (exact, sampled)
        deep += exact > 0.0005
    assert deep >= 4  # most placements reach in


def test_box_depth_on_worked_cases():
    """A box face 1 mm into a sphere, a box, a capsule's side or past its cap end reaches
    1 mm in; a box 1 mm clear reaches 0."""
    half = np.array([0.01, 0.01, 0.005])
    cases = {"sphere": (objects.Sphere(rpy_deg=[0, 0, 0]), 0.05),
             "box": (objects.Box(rpy_deg=[0, 0, 0]), 0.10),
             "capsule side": (objects.Capsule(rpy_deg=[0, 90, 0]), 0.04),
             "capsule cap": (objects.Capsule(rpy_deg=[0, 0, 0]), 0.15)}
    for case, (config, top) in cases.items():
        shape = object_geometry(config)
        X_WO = RigidTransform(RollPitchYaw(np.radians(config.rpy_deg)), [0.1, 0.2, 0.3])
        for gap, expected in ((-0.001, 0.001), (0.001, 0.0)):
            X_WB = RigidTransform(X_WO.translation() + np.array([0, 0, top + half[2] + gap]))
            assert shape.box_depth(X_WB, half, X_WO) == pytest.approx(expected, abs=1e-9), case


@pytest.mark.parametrize("name", GEOMETRIES)
def test_nearest_surface_points_lie_on_the_surface(name):
    """Each point's nearest surface point is the nearest of it: its own nearest point is
    itself, the inward normal is a unit vector pointing back from the point outside."""
    shape = object_geometry(GEOMETRIES[name])
    points = np.random.default_rng(1).uniform(-0.12, 0.12, size=(40, 3))
    nearest, inward = shape.nearest_surface(points)
    again, _ = shape.nearest_surface(nearest)
    np.testing.assert_allclose(again, nearest, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(inward, axis=1), 1.0, atol=1e-9)
    outside = _point_depths(shape, points) == 0.0
    offset = points - nearest
    assert np.all(np.einsum("ij,ij->i", offset[outside], inward[outside]) <= 1e-12)


def test_mesh_signed_distance_sign_agrees_with_the_winding_number():
    """The handle's pseudonormal sign says inside exactly where the generalised winding
    number does, on 300 points around it."""
    mesh = object_files.load_object_mesh(objects.Mesh(url=HANDLE))
    points = np.random.default_rng(2).uniform([-0.03, -0.025, -0.07], [0.03, 0.025, 0.07],
                                              size=(300, 3))
    a, b, c = (mesh.vertices[mesh.triangles[:, k]] for k in range(3))
    winding = []
    for p in points:
        x, y, z = a - p, b - p, c - p
        lx, ly, lz = (np.linalg.norm(v, axis=1) for v in (x, y, z))
        numerator = np.einsum("ij,ij->i", x, np.cross(y, z))
        denominator = (lx * ly * lz + np.einsum("ij,ij->i", x, y) * lz
                       + np.einsum("ij,ij->i", y, z) * lx + np.einsum("ij,ij->i", z, x) * ly)
        winding.append(np.sum(2 * np.arctan2(numerator, denominator)) / (4 * np.pi))
    inside = np.array(winding) > 0.5
    assert 50 < inside.sum() < 250
    assert np.array_equal(mesh.signed_distances(points) < 0.0, inside)


def test_convexity_decides_the_plane_held_fast_return():
    """The handrail is convex, the grooved handle is not: on the handle the controller runs
    with assume_convex off although the scenario says true; primitives keep it."""
    for text, convex in ((SHAPES["handrail"], True), (f"object: !Mesh {{url: {HANDLE}}}", False),
                         ("object: !Box {}", True)):
        scenario = load_scenario(text=text)
        assert scenario.controller.assume_convex
        assert object_files.is_convex(scenario.object) == convex
        assert controller_config(scenario).assume_convex == convex


def test_start_seat_and_top_follow_the_object():
    """The palm's seat point is found for a cylinder's radius and for half a box's width
    across the palm; the start puts it the clearance above the object's top."""
    from drake_wbgrasp.trial.starts import start_palm_pose, start_seat_radius

    for text, radius, top in (("object: !Cylinder {radius: 0.05}", 0.05, 0.05),
                              ("object: !Box {size: [0.04, 0.1, 0.2]}", 0.05, 0.02),
                              ("object: !Sphere {radius: 0.03}", 0.03, 0.03)):
        scenario = load_scenario(text=text)
        assert start_seat_radius(scenario) == pytest.approx(radius)
        initial = dict(yaw_deg=0.0, tilt_x_deg=0.0, tilt_y_deg=0.0, offset_along_m=0.0,
                       offset_across_m=0.0)
        X_WP = start_palm_pose(scenario, initial, np.zeros(3))
        assert X_WP.translation()[2] == pytest.approx(top + scenario.robot_start.clearance)


def test_the_meshes_are_what_their_generator_writes(tmp_path, monkeypatch):
    """tools/generate_meshes.py writes exactly the committed OBJ files."""
    tool = Path(__file__).resolve().parent.parent / "tools" / "generate_meshes.py"
    spec = importlib.util.spec_from_file_location("generate_meshes", tool)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "generate_meshes", module)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "OUT_DIR", tmp_path)
    module.main()
    for name in module.MESHES:
        assert (tmp_path / name).read_text() == (models_dir() / "meshes" / name).read_text()


# --- Loading the object. ---------------------------------------------------------------


def test_object_option_and_text_layer_over_each_other():
    """--object picks a shape with its defaults, --scenario-text then sets its fields and an
    untagged mapping keeps the shape; --radius sets a sphere's radius."""
    args = cli._parser().parse_intermixed_args(
        ["--object", "box", "--scenario-text", "object: {size: [0.05, 0.05, 0.3]}"])
    dut = scenario_from_layers(cli.scenario_layers(args))
    assert dut.object == objects.Box(size=[0.05, 0.05, 0.3])
    args = cli._parser().parse_intermixed_args(["--object", "sphere", "--radius", "0.07"])
    assert scenario_from_layers(cli.scenario_layers(args)).object == objects.Sphere(
        radius=0.07)


def test_the_sweep_varies_the_object():
    """`--grid object.size=...` varies a box's size, `--grid object=!Sphere {},!Box {}`
    the shape itself."""
    from drake_wbgrasp.sweep import grid

    base = [cli.object_option_layer("box")]
    sizes = grid.grid_points([grid.parse_axis("object.size=[0.06, 0.06, 0.2],[0.08, 0.08, 0.2]")])
    assert [scenario_from_layers([*base, p.layer()]).object.size[0] for p in sizes] == [
        0.06, 0.08]
    shapes = grid.grid_points([grid.parse_axis("object=!Sphere {},!Box {}")])
    assert [type(scenario_from_layers([p.layer()]).object) for p in shapes] == [
        objects.Sphere, objects.Box]


OPEN_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\n"
BAD_OBJECTS = [
    ("unknown shape", ["--object", "torus"],
     "error: --object: torus: one of cylinder, box, sphere, capsule, mesh"),
    ("unknown tag", ["--scenario-text", "object: !Torus {}"],
     "error: object: '!Torus': a mapping tagged with its type, one of !Cylinder, !Box,"),
    ("unknown key of the shape", ["--object", "box", "--scenario-text", "object: {radius: 1}"],
     "error: --scenario-text: object.radius: not a key of object; allowed: size,"),
    ("size zero", ["--scenario-text", "object: !Box {size: [0.06, 0, 0.2]}"],
     "error: object.size[1]: 0.0: must be a positive number"),
    ("radius negative", ["--object", "sphere", "--radius", "-0.05"],
     "error: --radius: -0.05: must be a positive number"),
    ("scale zero", ["--object", "mesh", "--scenario-text", "object: {scale: 0}"],
     "error: object.scale: 0.0: must be a positive number"),
    ("mesh missing", ["--scenario-text", "object: !Mesh {url: {tmp}/none.obj}"],
     "error: object.url: {tmp}/none.obj: an OBJ surface mesh file that exists and parses "
     "(no file"),
    ("mesh does not parse", ["--scenario-text", "object: !Mesh {url: {tmp}/bad.obj}"],
     "error: object.url: {tmp}/bad.obj: an OBJ surface mesh file that exists and parses "
     "(line 2:"),
    ("mesh not closed", ["--scenario-text", "object: !Mesh {url: {tmp}/open.obj}"],
     "error: object.url: {tmp}/open.obj: an OBJ surface mesh file that exists and parses "
     "(not a closed surface"),
    ("no start clears the object", ["--scenario-text", "object: !Sphere {radius: 0.3}"],
     "error: object: sphere, radius 30 cm: an object the robot can start clear of and reach:"
     " none of the 2 sampled starts succeeds"),
]


@pytest.mark.parametrize("case, argv, expected", BAD_OBJECTS, ids=[c for c, _, _ in BAD_OBJECTS])
def test_bad_object_input_is_one_line_exit_2_nothing_written(case, argv, expected, tmp_path,
                                                             capsys):
    """Each bad object exits 2 with one line naming the field, and writes nothing."""
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 zero 0\nf 1 2 3\n")
    (tmp_path / "open.obj").write_text(OPEN_OBJ)
    argv = [arg.replace("{tmp}", str(tmp_path)) for arg in argv]
    out = tmp_path / "out"
    status = cli.main(["palmar", "--trials", "2", "--probes", "1", *argv, "--out", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(lines) == 1, lines
    assert lines[0].startswith(expected.replace("{tmp}", str(tmp_path))), lines[0]
    assert not out.exists()


def test_box_vertices_are_its_corners():
    """box_vertices gives the 8 sign combinations of the half extents."""
    corners = box_vertices([1.0, 2.0, 3.0])
    assert len({tuple(c) for c in corners}) == 8
    assert np.all(np.abs(corners) == [1.0, 2.0, 3.0])


def test_a_box_edge_admits_every_normal_between_its_faces():
    """At a box's edge a sensed normal halfway between its two faces is true (0 degrees);
    the same normal in the middle of a face is 45 degrees off."""
    shape = object_geometry(objects.Box(size=[0.06, 0.06, 0.2]))
    between = -np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    errors = shape.normal_errors_deg(np.array([[0.0295, 0.0295, 0.0], [0.0299, 0.0, 0.0]]),
                                     np.array([between, between]))
    np.testing.assert_allclose(errors, [0.0, 45.0], atol=1e-6)


def test_the_true_normal_at_a_box_edge_is_the_cone_normal_nearest_the_sensed_one():
    """At an edge the true normal is the sensed one when it lies between the two faces'
    normals, else the nearest of the faces' cone (here the +x face's, 45 degrees from a
    normal tilted past it); in a face's middle it is the face's whatever was sensed; a
    normal pointing away from the whole cone falls back to one of the faces' normals."""
    shape = object_geometry(objects.Box(size=[0.06, 0.06, 0.2]))
    between = -np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    past = -np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)  # beyond the +x face's normal
    edge, face = [0.0295, 0.0295, 0.0], [0.0299, 0.0, 0.0]
    got = shape.true_normals(np.array([edge, edge, face, edge]),
                             np.array([between, past, between, -between]))
    np.testing.assert_allclose(got[0], between, atol=1e-12)
    np.testing.assert_allclose(got[1], [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(got[2], [-1.0, 0.0, 0.0], atol=1e-12)
    assert any(np.allclose(got[3], f) for f in ([-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]))
    # Smooth shapes take the nearest point's normal, as without a sensed one.
    sphere = object_geometry(objects.Sphere())
    p = np.array([[0.0, 0.0, 0.0501]])
    np.testing.assert_allclose(sphere.true_normals(p, np.array([[1.0, 0.0, 0.0]])),
                               sphere.nearest_surface(p)[1])
