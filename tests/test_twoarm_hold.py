"""The two-armed runs' hold test (`twoarm.hold`): the squeeze's ramp, the
settle it gives on a grasp handed over a hair off the object (as the
kinematic world hands over), the per-run table and the command's bad input."""

import contextlib

import numpy as np
import pytest
from scripted_hand import TOUCH, close_hand

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.trial.hold_test import HoldTester
from drake_wbgrasp.twoarm import hold
from drake_wbgrasp.twoarm.hold import MAX_SQUEEZE_PER_STEP_RAD, RampedHoldTester


@pytest.fixture(scope="module")
def tester():
    return RampedHoldTester(Scenario())


def test_the_ramp_reaches_the_squeeze_in_steps_no_larger_than_its_bound(tester):
    """The ramp ends at hold_command (the full squeeze); each time step adds
    at most MAX_SQUEEZE_PER_STEP_RAD to a closing joint and nothing to the
    others; 0.1 rad takes 50 steps."""
    assert tester.ramp_steps() == 50
    command = np.zeros(len(tester.closing_direction))
    steps = tester.ramp_steps()
    ramp = [tester.ramped_command(command, k / steps) for k in range(steps + 1)]
    np.testing.assert_allclose(ramp[-1], tester.hold_command(command))
    np.testing.assert_allclose(ramp[0][:len(command)], np.clip(
        command, tester._actuated_lower, tester._actuated_upper))
    change = np.abs(np.diff(np.array(ramp), axis=0))
    assert change.max() <= MAX_SQUEEZE_PER_STEP_RAD + 1e-12
    assert np.all(change[:, :len(command)][:, tester.closing_direction == 0] == 0)
    assert tester.settle_time_s() == pytest.approx(50 * 0.01 + 0.2)


def _deepest_digit(dut, samples) -> float:
    """The deepest any finger's or thumb's geometry reaches into the object
    over a run's trace samples, m (the palm's pads are left out)."""
    plant, scene_graph = dut._plant, dut.scene.scene_graph
    context = dut.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    deepest = 0.0
    for _, q, _ in samples:
        plant.SetPositions(plant_context, q)
        query = scene_graph.get_query_output_port().Eval(
            scene_graph.GetMyContextFromRoot(context))
        for pair in query.ComputePointPairPenetration():
            names = {query.inspector().GetName(i) for i in (pair.id_A, pair.id_B)}
            if not any("palm" in name for name in names):
                deepest = max(deepest, dut._penetration.depth(query, pair))
    return deepest


@pytest.mark.slow
def test_a_ramped_squeeze_from_a_hair_off_settles_shallower_than_a_step():
    """The scripted hand resting on the cylinder, each closing joint backed
    off 0.02 rad (its fingers a hair off the cylinder, as the kinematic
    world hands a grasp over): in the settle, the step squeeze of
    `HoldTester` presses a finger deeper than the ramped squeeze, by more
    than 0.5 mm (the solver sees no contact at the step's start, so a step
    is carried out unopposed)."""
    hand = close_hand(TOUCH, duration=0.3)
    kin = hand["kin"]
    scenario = Scenario()
    depths = []
    for cls in (HoldTester, RampedHoldTester):
        dut = cls(scenario)
        backed = kin.actuated_positions(hand["q"]) - 0.02 * dut.closing_direction
        traces: list = []
        with contextlib.suppress(hold.HoldFailure):
            dut._settle(kin.full_positions(backed), backed, None, traces, True)
        depths.append(_deepest_digit(dut, traces[0][1]))
    step, ramped = depths
    assert ramped + 0.0005 < step


@pytest.mark.slow
def test_the_hold_of_a_grasp_gives_every_direction_a_verdict_and_a_reason():
    """`RampedHoldTester.hold` on the scripted hand closed on the cylinder
    (0.5 kg): the settle passes within the depth bound, each of the six
    directions is held or not, a direction that is not has its reason, and
    the simulated time is the settle's and the directions' (each at most
    duration_s)."""
    hand = close_hand(TOUCH, duration=0.3)
    kin = hand["kin"]
    scenario = Scenario()
    dut = RampedHoldTester(scenario)
    qa = kin.actuated_positions(hand["q"])
    row = dut.hold(kin.full_positions(qa), qa)
    assert row["hold_status"] == "ok", row["hold_reason"]
    assert 0.0 <= row["settle_depth_m"] <= scenario.hold_test.max_penetration_m
    for name in hold.DIRECTION_NAMES:
        assert row[f"held_{name}"] in (0, 1)
        assert (row[f"reason_{name}"] == "") == bool(row[f"held_{name}"]), name
    assert dut.settle_time_s() < row["sim_s"] <= dut.settle_time_s() + \
        6 * scenario.hold_test.duration_s + 1e-9


def _row(experiment, held, reason):
    row = {"experiment": experiment, "hold_reason": ""}
    for name, h in zip(hold.DIRECTION_NAMES, held):
        row[f"held_{name}"] = h
        row[f"reason_{name}"] = "" if h else reason
    return row


def test_the_table_counts_holds_per_direction_and_the_reasons_of_the_others():
    rows = [_row("a", [1] * 6, ""),
            _row("a", [1, 0, 1, 1, 1, 1], "slipped (moved: 5.0 mm, 0.2 deg, at 0.63 s)"),
            {**_row("b", [0] * 6, "settle failed"),
             "hold_reason": "settle: penetration 5.95 mm > 5.00 mm"}]
    table = hold.summarise(rows)
    assert [t["experiment"] for t in table] == ["a", "b"]
    a, b = table
    assert (a["trials"], a["plus_x"], a["minus_x"], a["all_six"]) == (2, 2, 1, 1)
    assert a["reasons"] == {"slipped (moved)": 1}
    assert b["reasons"] == {"settle failed: penetration": 6}
    assert "| a | 2 | 2 | 1 | 2 | 2 | 2 | 2 | 1 | slipped (moved) 1 |" in \
        hold.table_markdown(table, 5.0)


@pytest.mark.parametrize("argv, field", [
    (["--mass-kg", "-5"], "--mass-kg"),
    (["--mass-kg", "5, squeeze_rad: 0.5"], "--mass-kg"),
    (["--trials", "0"], "experiment.trials"),
    (["--scenario-name", "twoarm_drum", "box-sequence"], "EXPERIMENT"),
    (["--scenario-name", "paper"], "robot"),
    (["--scenario-text", "world: !Rigid {}"], "world"),
    (["--world", "rigid"], "--world"),
    (["--out", "FILE"], "--out"),
])
def test_bad_input_exits_2_with_one_line_naming_the_field(argv, field, capsys, tmp_path):
    (tmp_path / "FILE").write_text("")
    argv = [str(tmp_path / "FILE") if a == "FILE" else a for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    assert hold.main(argv) == hold.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"error: {field}:")
    assert not (tmp_path / "out").exists()
