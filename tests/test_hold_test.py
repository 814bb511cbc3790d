"""The physical hold test alone: its configuration, its load, its plant, and a hand closed
on the cylinder by a fixed command (not by the method) that holds, its slip ramp, and the
same hand opened, which does not hold."""

import dataclasses
import math
import re

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from scripted_hand import WRAP, close_hand

from drake_wbgrasp.grasp import grasp_quality
from drake_wbgrasp.scenario.schema import HoldTestConfig, Scenario, load_scenario
from drake_wbgrasp.station.scene import add_scene
from drake_wbgrasp.trial.hold_test import (
    DIRECTIONS,
    DirectionResult,
    HoldResult,
    HoldTester,
)


def test_every_hold_test_field_is_documented():
    """Each HoldTestConfig field appears under Attributes: with a description."""
    attributes = HoldTestConfig.__doc__.split("Attributes:", 1)[1]
    for field in dataclasses.fields(HoldTestConfig):
        assert re.search(rf"^\s+{field.name}: (\S.*)$", attributes, re.MULTILINE), field.name


@pytest.mark.parametrize("text, field", [
    ("hold_test: {mass_kg: 0}", "hold_test.mass_kg"),
    ("hold_test: {mass_kg: -0.5}", "hold_test.mass_kg"),
    ("hold_test: {squeeze_rad: -0.1}", "hold_test.squeeze_rad"),
    ("hold_test: {settle_s: -1}", "hold_test.settle_s"),
    ("hold_test: {duration_s: 0}", "hold_test.duration_s"),
    ("hold_test: {max_translation_m: 0}", "hold_test.max_translation_m"),
    ("hold_test: {max_rotation_deg: -5}", "hold_test.max_rotation_deg"),
    ("hold_test: {ramp_rate_n_per_s: 0}", "hold_test.ramp_rate_n_per_s"),
    ("hold_test: {max_force_n: .inf}", "hold_test.max_force_n"),
])
def test_a_bad_hold_test_value_is_a_one_line_error_naming_the_field(text, field):
    """A mass, tolerance, rate or cap <= 0 (a squeeze or settling < 0) fails
    with one line that starts with the field's name."""
    with pytest.raises(ValueError) as info:
        load_scenario(text=text)
    assert str(info.value).startswith(field + ":")
    assert "\n" not in str(info.value)


def test_the_default_scene_keeps_its_welded_cylinder():
    """add_scene without floating_object welds the cylinder (the robot's 26
    positions only: 26 revolute joints, models/sdf/README.md); with it, the
    cylinder floats (7 more) with the hold test's mass and its gravity off."""
    scenario = Scenario()
    welded = add_scene(DiagramBuilder(), scenario)
    assert welded.plant.num_positions() == 26
    assert welded.plant.num_positions(welded.robot) == 26
    floating = add_scene(DiagramBuilder(), scenario, floating_object=True)
    plant = floating.plant
    assert plant.num_positions() == 26 + 7
    body = plant.GetBodyByName(floating.object_body_name)
    assert body.default_mass() == scenario.hold_test.mass_kg
    assert not plant.is_gravity_enabled(body.model_instance())


def test_the_load_is_constant_or_ramped_and_capped():
    """ObjectLoad: 0 before its start, base + rate (t - start) after, capped."""
    dut = HoldTester(Scenario()).load
    context = dut.CreateDefaultContext()
    dut.set_load(context, direction=[0, 0, -1.0], base=1.0, rate=10.0, cap=6.0, start=0.5)
    for t, expected in ((0.2, 0.0), (0.5, 1.0), (0.8, 4.0), (2.0, 6.0)):
        context.SetTime(t)
        np.testing.assert_allclose(dut.GetOutputPort("force").Eval(context), [0, 0, -expected])
    (applied,) = dut.GetOutputPort("applied_spatial_force").Eval(context)
    np.testing.assert_allclose(applied.F_Bq_W.translational(), [0, 0, -6.0])


@pytest.mark.slow
def test_a_free_object_falls_at_g():
    """Nothing touching (the object 0.6 m to the side of the hanging arm),
    its weight m g applied downward: its height over 0.3 s fits
    z0 + v0 t + a t^2 / 2 with a = -g within 1 %."""
    dut = HoldTester(Scenario())
    plant = dut.scene.plant
    context = dut.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    body = plant.GetBodyByName(dut.scene.object_body_name)
    plant.SetFloatingBaseBodyPoseInWorldFrame(plant_context, body, RigidTransform([0, 0.6, 0]))
    plant.get_desired_state_input_port(dut.scene.robot).FixValue(
        plant_context, dut.hold_command(np.zeros(19)))
    dut.load.set_load(dut.load.GetMyMutableContextFromRoot(context), direction=[0, 0, -1.0],
                      base=dut.weight_n)
    simulator = Simulator(dut.diagram, context)
    times, heights = [], []
    for step in range(31):
        simulator.AdvanceTo(0.01 * step)
        times.append(context.get_time())
        heights.append(plant.EvalBodyPoseInWorld(plant_context, body).translation()[2])
    results = plant.get_contact_results_output_port().Eval(plant_context)
    assert results.num_hydroelastic_contacts() + results.num_point_pair_contacts() == 0
    acceleration = 2.0 * np.polyfit(times, heights, 2)[0]
    g = np.linalg.norm(plant.gravity_field().gravity_vector())
    assert acceleration == pytest.approx(-g, rel=0.01)
    assert dut.weight_n == pytest.approx(0.5 * g)


@pytest.fixture(scope="module")
def scripted():
    """A hand closed round the cylinder by a fixed command (`scripted_hand.WRAP`), not by
    the method: (scenario, hand, positions, command), the command where the hand came to
    rest (as the controller's last command holds a touching joint where it is)."""
    hand = close_hand(WRAP)
    return Scenario(), hand, hand["q"], hand["kin"].actuated_positions(hand["q"])


def downward(scenario) -> str:
    """The direction of the object's frame that points most nearly down."""
    R_WO = RollPitchYaw(np.radians(scenario.object.rpy_deg)).ToRotationMatrix().matrix()
    return max(DIRECTIONS, key=lambda d: -d[2] * R_WO[2, d[1]])[0]


def opposite(name: str) -> str:
    return name.replace("plus", "minus") if name.startswith("plus") else name.replace(
        "minus", "plus")


def opened(dut, kin, q, command):
    """(positions, command) of the same hand with every closing joint at its open limit
    (only the palm pads, above the cylinder, can touch)."""
    closing = dut.closing_direction
    open_positions = np.where(closing > 0, kin.lower, np.where(closing < 0, kin.upper, 0.0))
    qa_open = np.where(closing != 0, open_positions, kin.actuated_positions(q))
    command_open = np.where(closing != 0, open_positions, command[:len(closing)])
    return kin.full_positions(qa_open), command_open


@pytest.mark.slow
def test_a_closed_hand_holds_and_the_same_hand_opened_drops_the_object(scripted):
    """The scripted closed hand holds the object's weight downward (it moves less than
    5 mm and 5 degrees in 1 s); with every closing joint opened (only the palm pads, above
    the cylinder, in touch) the same weight pulls it away (past the thresholds)."""
    scenario, hand, q, command = scripted
    config = scenario.hold_test
    down = downward(scenario)
    index = [name for name, _, _ in DIRECTIONS].index(down)
    dut = HoldTester(scenario)
    held = dut.run(q, command, directions=(down,), slip=False)
    assert held.status == "ok", held.message
    result = held.directions[index]
    assert result.held
    assert result.translation_m < config.max_translation_m
    assert result.rotation_deg < config.max_rotation_deg
    assert held.max_penetration_m <= scenario.max_penetration  # under the trials' bound too
    assert held.hold_directions == 1

    dropped = dut.run(*opened(dut, hand["kin"], q, command), directions=(down,),
                      slip=False, trace=True)
    assert dropped.status == "ok", dropped.message
    result = dropped.directions[index]
    assert not result.held
    assert (result.translation_m >= config.max_translation_m
            or result.rotation_deg >= config.max_rotation_deg)
    assert dropped.hold_directions == 0
    # The trace follows the object away under its load.
    label, samples = dropped.trace[-1]
    assert label == f"hold {down}" and len(samples) > 1


@pytest.mark.slow
def test_the_slip_ramp_reads_the_largest_load_resisted(scripted):
    """The ramp's slip force: downward, the closed hand (which held the weight) slips
    between the weight and the cap, and the force is the load at the ramp's last step
    within both thresholds (the next step is past one); pushed into the palm it never
    slips (the cap); the opened hand, which cannot hold, slips downward below the
    weight."""
    scenario, hand, q, command = scripted
    config = scenario.hold_test
    down = downward(scenario)
    up = opposite(down)
    dut = HoldTester(scenario)
    result = dut.run(q, command, directions=(down, up), trace=True)
    assert result.status == "ok", result.message
    by_name = {d.name: d for d in result.directions}
    assert by_name[down].held and by_name[down].slipped
    assert dut.weight_n <= by_name[down].slip_force_n < config.max_force_n
    assert by_name[up].held and not by_name[up].slipped
    assert by_name[up].slip_force_n == config.max_force_n
    # The bookkeeping, from the ramp's trace: (time, plant positions, load) per step.
    traces = dict(result.trace)
    plant = dut.scene.plant
    context = plant.CreateDefaultContext()
    body = plant.GetBodyByName(dut.scene.object_body_name)

    def pose(positions):
        plant.SetPositions(context, positions)
        return plant.EvalBodyPoseInWorld(context, body)

    X_WO0 = pose(traces["settle"][0][1])  # locked until released
    samples = traces[f"ramp {down}"]

    def past(positions) -> bool:
        X_WO = pose(positions)
        turn = X_WO0.rotation().InvertAndCompose(X_WO.rotation()).ToAngleAxis().angle()
        return (np.linalg.norm(X_WO.translation() - X_WO0.translation())
                >= config.max_translation_m or np.degrees(turn) >= config.max_rotation_deg)

    assert past(samples[-1][1]) and not any(past(p) for _, p, _ in samples[:-1])
    assert by_name[down].slip_force_n == pytest.approx(np.linalg.norm(samples[-2][2]))
    assert by_name[down].slip_force_n == pytest.approx(
        config.ramp_rate_n_per_s * (samples[-2][0] - samples[0][0]))

    weak = dut.run(*opened(dut, hand["kin"], q, command), directions=(down,))
    assert weak.status == "ok", weak.message
    (slipped,) = [d for d in weak.directions if d.name == down]
    assert not slipped.held and slipped.slipped
    assert 0.0 <= slipped.slip_force_n < dut.weight_n


@pytest.mark.slow
def test_the_quality_of_the_sensed_grasp(scripted):
    """The scripted grasp's sensed contacts give finite qualities."""
    scenario, hand, _, _ = scripted
    sensor = hand["sensor"]
    sensed = sensor.read(sensor.GetMyContextFromRoot(hand["context"]))
    positions = np.array([p for p, _ in sensed.values()])
    normals = np.array([n for _, n in sensed.values()])
    quality = grasp_quality.quality_from_contacts(
        positions, normals, mu=scenario.object.mu, center=scenario.object.position,
        length=scenario.object.radius)
    assert quality["n_contacts"] == len(sensed) >= 4
    assert math.isfinite(quality["epsilon_l1"]) and math.isfinite(quality["epsilon_linf"])
    assert quality["epsilon_linf"] >= quality["epsilon_l1"] - 1e-9


def test_a_hold_result_flattens_to_one_row():
    """A hold result flattens to one row of numbers and strings: the directions held,
    the least and the median slip force, each direction's columns."""
    result = HoldResult(status="ok", message="", directions=[
        DirectionResult(name, held=i < 4, translation_m=0.001, rotation_deg=0.5,
                        slip_force_n=10.0 + i, slipped=True)
        for i, (name, _, _) in enumerate(DIRECTIONS)])
    row = result.as_row()
    assert row["hold_directions"] == 4
    assert row["max_hold_force_min_n"] == 10.0
    assert row["max_hold_force_median_n"] == 12.5
    assert row["hold_plus_x"] == 1 and row["hold_minus_z"] == 0
    assert all(isinstance(value, (int, float, str)) for value in row.values())
