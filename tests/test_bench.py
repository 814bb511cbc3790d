"""The performance bench: a tiny run gives every row, and the physics-only replay is faithful."""

import json
import math

import numpy as np
import pytest

from drake_wbgrasp import bench
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial.runner import TrialRunner

SCENARIO = "experiment: {trials: 1, probes: 2, switch_probe: 1}"
EXPERIMENT = "proximal-distal"

# The same commands through the same plant from the same start give the same
# motion (bitwise, in practice); replaying them one plant step late moves the
# final robot positions by about 3e-3 rad, so this tolerance tells the two apart.
REPLAY_TOLERANCE_RAD = 1e-5


@pytest.fixture(scope="module")
def dut(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    # One throughput trial per worker of the larger count: the rows and the
    # same-trials check need no more (the bench itself runs two per worker).
    result = bench.run(scenario=load_scenario(text=SCENARIO), experiments=[EXPERIMENT],
                       trials=1, probes=2, repeats=1, throughput_trials=2, out=out)
    return result, out


@pytest.mark.slow
@pytest.mark.slow
def test_table_has_every_row(dut):
    """The table prints every row with a finite value, and bench.json holds the same."""
    result, out = dut
    table = bench.format_table(result)
    for key, label, unit in bench.ROWS:
        line = next((row for row in table.splitlines() if row.startswith(f"| {label} |")),
                    None)
        assert line is not None, label
        assert f"| {unit} |" in line
        value = result["summary"]["values"][key]
        assert value is not None and math.isfinite(value), (key, value)
    saved = json.loads((out / "bench.json").read_text())
    assert saved["summary"]["values"].keys() == result["summary"]["values"].keys()


@pytest.mark.slow
@pytest.mark.slow
def test_measurements_are_plausible(dut):
    """Trials succeed, run in sim time, both worker counts ran the same trials."""
    result, _ = dut
    values = result["summary"]["values"]
    assert values["failed_trials"] == 0
    (job,) = result["closed_loop"]["jobs"]
    assert job["probes"] == 2 and job["sim_s"] > 0
    assert values["real_time_factor"] > 0 and values["closed_over_physics"] > 0
    assert values["probe_sim_s"] > 0
    assert 0 < values["peak_memory_worker_mb"] < 4000
    one, two = result["throughput"]["1"], result["throughput"]["2"]
    assert len(one["peak_memory_mb"]) == 1 and len(two["peak_memory_mb"]) == 2
    assert sorted((t["experiment"], t["trial"]) for t in one["trials"]) == \
        sorted((t["experiment"], t["trial"]) for t in two["trials"])
    # The closed loop is deterministic: the logged run and the timed run end alike.
    assert job["closed_vs_logged_rad"] == 0.0


@pytest.mark.slow
@pytest.mark.slow
def test_bench_replay_reproduces_the_closed_loop(dut):
    """The bench's replay ends at the closed loop's final robot positions."""
    result, _ = dut
    assert result["summary"]["values"]["replay_fidelity_rad"] < REPLAY_TOLERANCE_RAD


@pytest.mark.slow
@pytest.mark.slow
def test_replay_has_no_python_systems_and_lagged_commands_are_detected():
    """The replay diagram is plant, scene graph and a TrajectorySource only; replayed
    on time it matches the closed loop, one step late it does not."""
    scenario = bench.bench_scenario(load_scenario(text=SCENARIO), trials=1, probes=2)
    runner = TrialRunner(scenario, log_commands=True)
    closed = bench.run_closed_loop(runner, EXPERIMENT, 0)
    assert closed.status == "ok", closed.message
    h = scenario.plant_config.time_step
    logged_times, logged_samples = bench.logged_commands(runner, EXPERIMENT)
    assert np.allclose(np.diff(logged_times), h)
    sample_times, samples, end = closed.replay_commands(logged_times, logged_samples, h)
    _, q0 = bench.initial_positions(runner, EXPERIMENT, 0)

    dut = bench.build_replay_diagram(scenario, sample_times, samples)
    for system in dut.diagram.GetSystems():
        assert type(system).__module__.startswith("pydrake."), system.get_name()
    assert {s.get_name() for s in dut.diagram.GetSystems()} == {
        "plant", "scene_graph", "command_replay"}
    _, q_on_time = bench.simulate_replay(dut, q0, end)
    assert np.max(np.abs(q_on_time - closed.q_final)) < REPLAY_TOLERANCE_RAD

    late = bench.build_replay_diagram(scenario, sample_times[1:], samples[:, :-1])
    _, q_late = bench.simulate_replay(late, q0, end)
    assert np.max(np.abs(q_late - closed.q_final)) > 10 * REPLAY_TOLERANCE_RAD

    # The floor's guard ticks at the controller's period, sees the touches the
    # closed loop made, and does not change the motion.
    floor = bench.build_replay_diagram(scenario, sample_times, samples, python_guard=True)
    guard = floor.diagram.GetSubsystemByName("python_guard")
    _, q_floor = bench.simulate_replay(floor, q0, end)
    np.testing.assert_array_equal(q_floor, q_on_time)
    ticks = end / scenario.controller.period
    assert 0.2 * ticks < guard.touches < ticks


def test_bad_input_is_one_line_and_status_2(capsys):
    """An unknown experiment is refused before anything runs."""
    assert bench.main(["--experiment", "nope", "--no-workers"]) == 2
    assert capsys.readouterr().err.startswith("error: experiment: 'nope'")


def _run(sim_s: float, terminated: bool, repeated: int) -> bench.ClosedLoopRun:
    return bench.ClosedLoopRun(wall_s=1.0, sim_s=sim_s, q_final=np.zeros(2), probes=[],
                               status="ok", message="", terminated=terminated,
                               repeated_batches=repeated, final_command=np.array([7.0, 8.0]))


def test_replay_commands_repeat_the_final_step_only_when_the_plant_took_it():
    """A run that ended on a plant step with a repeated batch gets one more step of the
    final command; off the plant's grid, or not terminated, the log is replayed as is."""
    h = 0.004
    times = np.arange(0, 6) * h
    samples = np.vstack([np.arange(6.0), -np.arange(6.0)])
    dut = _run(5 * h, True, 1)
    t, s, end = dut.replay_commands(times, samples, h)
    assert np.allclose(t, np.arange(0, 7) * h) and np.allclose(s[:, -1], [7.0, 8.0])
    assert end == pytest.approx(6.5 * h)
    for dut in (_run(5 * h + 0.002, True, 1), _run(5 * h, False, 0)):
        t, s, end = dut.replay_commands(times, samples, h)
        assert t is times and s is samples and end == dut.sim_s


def test_the_smoke_timing_says_whether_the_run_kept_to_its_minute(monkeypatch, capsys):
    """`--smoke` prints one line with the run's wall and CPU time and whether it kept to
    README's minute (a wall time is the bench's to report, not a test's to assert); it
    exits 1 when the run itself failed."""
    from drake_wbgrasp.bench import command, smoke

    fast = {"wall_s": 41.5, "cpu_s": 70.2, "status": 0, "budget_s": smoke.SMOKE_BUDGET_S,
            "within_budget": True}
    slow = {**fast, "wall_s": 75.0, "within_budget": False}
    assert "41.5 s wall, 70.2 s CPU, exit 0: within README's 60 s" in smoke.format_smoke(fast)
    assert ": NOT within README's 60 s" in smoke.format_smoke(slow)
    for result, status in ((fast, 0), ({**slow, "status": 1}, 1)):
        monkeypatch.setattr(command, "time_smoke_run", lambda result=result: result)
        assert command.main(["--smoke"]) == status
        assert capsys.readouterr().out.count("\n") == 1
