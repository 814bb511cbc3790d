"""The two-armed command's `--record DIR` (issue 26): a replay per trial that
holds both hands and the object, its camera the rule of
`visualization.twoarm_replay.twoarm_camera`, which frames both hands at a
trial's start; a --record that is a file exits 2 with one line."""

import math
import struct

import numpy as np
import pytest

from drake_wbgrasp.scenario.schema import named_scenario, scenario_from_layers, validate_scenario
from drake_wbgrasp.twoarm.cli import main
from drake_wbgrasp.visualization import twoarm_replay

#: The docs picture's window (tools/render_meshcat_png.py), width / height.
ASPECT = 1200 / 900


def _scenario(name: str):
    return validate_scenario(scenario_from_layers([named_scenario(name)]), experiments=())


def _start_points(name: str, experiment: str, trial: int):
    """(trial scenario, {hand: {body: world position}}) at the trial's start:
    each hand's palm and thumb, index and little fingertips."""
    from drake_wbgrasp.station.robots import scene_spec
    from drake_wbgrasp.trial.twoarm_runner import TwoArmTrialRunner

    runner = TwoArmTrialRunner(_scenario(name))
    initial = runner.initial_condition(trial)
    grasp = runner.diagram(experiment)
    context = grasp.diagram.CreateDefaultContext()
    runner.start_configuration(grasp, initial, context)
    plant = grasp.kinematics.plant
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, grasp.kinematics.robot,
                       grasp.station.robot_positions(context))
    points = {}
    for hand in scene_spec(grasp.station.scene).hands:
        bodies = [hand.palm_body] + [f"{hand.name}_{d}_distal" for d in ("thumb", "index",
                                                                            "little")]
        points[hand.name] = {b: plant.GetFrameByName(b).CalcPoseInWorld(plant_context)
                             .translation() for b in bodies}
    return runner.scenario, points


def _image(position, target, point):
    """The point in the camera's view: (right, up), each over the tangent of
    half the vertical field of view (so the view's edges are at ±1 up and
    ±ASPECT across); the world's vertical is the view's up."""
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    offset = point - position
    depth = offset @ forward
    assert depth > 0.0, "behind the camera"
    half = math.tan(math.radians(twoarm_replay.FOV_DEG) / 2)
    return np.array([offset @ right, offset @ up]) / (depth * half)


@pytest.mark.parametrize("name, experiment", [("twoarm_box", "box-sequence"),
                                              ("twoarm_drum", "drum-sequence")])
def test_the_two_arm_camera_frames_both_hands_at_the_start(name, experiment):
    """At trial 0's start (the IK the trial runs): the target lies between
    the two palms; both palms and their thumb, index and little tips are
    inside the middle 90 % of the view, even of a square window; the hands
    span a quarter of the 4:3 picture's width at least; the camera is in
    front of the object, away from the chest (+x), and above it."""
    scenario, points = _start_points(name, experiment, 0)
    position, target = twoarm_replay.twoarm_camera(scenario)
    right_palm, left_palm = points["right"]["right_palm"], points["left"]["left_palm"]
    across = left_palm - right_palm
    share = (target - right_palm) @ across / (across @ across)
    assert 0.4 < share < 0.6, share
    assert np.linalg.norm(right_palm + share * across - target) < 0.15
    images = {body: _image(position, target, p) for hand in points.values()
              for body, p in hand.items()}
    outside = {body: xy.round(2) for body, xy in images.items()
               if np.max(np.abs(xy)) > 0.9}
    assert not outside, outside
    span = images["left_palm"][0] - images["right_palm"][0]
    assert span > 0.25 * 2 * ASPECT, span
    assert position[0] > target[0] + 0.3 and position[2] > target[2] + 0.2


def test_a_record_folder_that_is_a_file_exits_2_with_one_line(tmp_path, capsys):
    """As the experiments command: one line naming --record, nothing written."""
    record, out = tmp_path / "replays", tmp_path / "out"
    record.write_text("")
    status = main(["--scenario-name", "twoarm_box", "--record", str(record),
                   "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and err == [f"error: --record: {record}: a folder (this is a file)"]
    assert not out.exists()


def _doubles(blob: bytes, key: bytes) -> list[float]:
    """The msgpack value after the map key `key` in one command: a float64
    or an array of float64 (what Meshcat's camera commands hold)."""
    at = blob.index(bytes([0xA0 | len(key)]) + key) + 1 + len(key)
    count = 1
    if blob[at] & 0xF0 == 0x90:  # a fixarray
        count, at = blob[at] & 0x0F, at + 1
    values = []
    for _ in range(count):
        assert blob[at] == 0xCB, "a float64"
        values.append(struct.unpack(">d", blob[at + 1:at + 9])[0])
        at += 9
    return values


def _camera(html: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(position, target, fov) of the camera a replay opens with, world:
    Meshcat's camera frame is the world turned +90 degrees about x."""
    from drake_wbgrasp.visualization import html_commands

    position = target = fov = None
    path = twoarm_replay.CAMERA_PATH.encode()
    for blob in html_commands(html):
        if b"set_target" in blob:
            target = _doubles(blob, b"value")
        elif path in blob and b"position" in blob:
            position = _doubles(blob, b"value")
        elif path in blob and b"fov" in blob:
            (fov,) = _doubles(blob, b"value")

    def world(v):
        return np.array([v[0], -v[2], v[1]])

    return world(position), world(target), fov


@pytest.mark.slow
def test_record_writes_a_replay_of_both_hands_and_the_object(tmp_path):
    """`--record DIR`, one trial of one probe: box-sequence_trial000.html beside
    the run's files; it holds both palms, the box and the contact drawing,
    and opens on twoarm_camera of the trial's object."""
    from drake_wbgrasp.trial.twoarm_starts import sample_twoarm_condition, trial_scenario
    from drake_wbgrasp.visualization import html_scene_paths

    record, out = tmp_path / "replays", tmp_path / "out"
    status = main(["box-sequence", "--scenario-name", "twoarm_box", "--trials", "1",
                   "--probes", "1", "--record", str(record), "--out", str(out)])
    assert status == 0
    assert [p.name for p in record.iterdir()] == ["box-sequence_trial000.html"]
    assert (out / "probes.csv").is_file()
    html = (record / "box-sequence_trial000.html").read_text(encoding="utf-8")
    assert html.lstrip().startswith("<!DOCTYPE html>") and "<script src=" not in html
    paths = html_scene_paths(html)
    for expected in ("/drake/visualizer/upper_body/right_palm",
                     "/drake/visualizer/upper_body/left_palm",
                     "/drake/visualizer/object/box/object/box_visual",
                     "/drake/contacts/net_force"):
        assert any(p.startswith(expected) for p in paths), expected
    base = _scenario("twoarm_box")
    scenario = trial_scenario(base, sample_twoarm_condition(base, 0))
    position, target, fov = _camera(html)
    expected_position, expected_target = twoarm_replay.twoarm_camera(scenario)
    np.testing.assert_allclose(position, expected_position, atol=1e-9)
    np.testing.assert_allclose(target, expected_target, atol=1e-9)
    assert fov == twoarm_replay.FOV_DEG


def test_a_viewer_on_a_two_armed_scenario_gets_the_two_arm_runner(tmp_path):
    """The experiments command's runner factory with --record (or --meshcat)
    draws a two-armed scenario with the two-armed runner (a new object pose
    each trial), the hand-arm with the one-hand runner."""
    from drake_wbgrasp.experiments.simulation import TrialRunners, ViewerOptions
    from drake_wbgrasp.scenario.schema import load_scenario, scenario_to_yaml
    from drake_wbgrasp.visualization import VisualizedTrialRunner, VisualizedTwoArmTrialRunner

    factory = TrialRunners(ViewerOptions(record_dir=tmp_path))
    two = factory(scenario_to_yaml(_scenario("twoarm_box")))
    one = factory(scenario_to_yaml(load_scenario(text="{}")))
    assert isinstance(two, VisualizedTwoArmTrialRunner) and two.record_dir == tmp_path
    assert type(one) is VisualizedTrialRunner
