"""Closed-loop trials as the bench sees them, and their physics-only replays
timed alternately in this one process (the closed-loop / physics-only ratio,
the Python-guard floor and the replay's fidelity)."""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Sequence

import numpy as np

from drake_wbgrasp.bench.replay import build_replay_diagram, simulate_replay
from drake_wbgrasp.controller.probe import Mode
from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.trial.runner import TrialRunner
from drake_wbgrasp.trial.starts import sample_initial_condition


@dataclasses.dataclass
class ClosedLoopRun:
    """One closed-loop trial as the bench sees it.

    Attributes:
        wall_s: the trial's wall time (TrialResult.wall_s), s.
        sim_s: the sim time it ran, s.
        q_final: the robot's final positions.
        probes: the probe rows.
        status: "ok" or "failed".
        message: why it failed.
        terminated: the controller ended the run (all probes taken), in the
            batch of updates at sim_s.
        repeated_batches: how many times the updates at sim_s ran again
            after that (the trial advances once more when the logger's last
            row is still missing; each repeat steps the plant again).
        final_command: the controller's desired state at the end.
    """

    wall_s: float
    sim_s: float
    q_final: np.ndarray
    probes: list
    status: str
    message: str
    terminated: bool
    repeated_batches: int
    final_command: np.ndarray

    def replay_commands(self, sample_times: np.ndarray, samples: np.ndarray,
                        time_step: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(sample times, samples, end time) that make the replay's plant take
        the steps this run's plant took.

        The log samples the command at each plant step time t_k before the
        updates at t_k, which is what the plant steps with (the plant's step
        is an unrestricted update, computed from the same context as the
        controller's). Mid-run that is all; at the end, if the controller
        terminated at a plant step time T, the plant stepped at T and once
        more per repeated batch, with the controller's final command: those
        repeats are replayed as steps at T + h, T + 2h, ... (the plant does
        not depend on time).
        """
        if not self.terminated:
            return sample_times, samples, self.sim_s
        steps_at_end = self.sim_s / time_step
        if abs(steps_at_end - round(steps_at_end)) > 1e-6:
            return sample_times, samples, self.sim_s  # no plant step at T
        extra = np.arange(1, self.repeated_batches + 1) * time_step
        times = np.concatenate([sample_times, sample_times[-1] + extra])
        commands = np.hstack([samples, np.repeat(self.final_command[:, None],
                                                 len(extra), axis=1)])
        return times, commands, float(times[-1] + 0.5 * time_step)


def run_closed_loop(runner: TrialRunner, experiment: str, trial: int) -> ClosedLoopRun:
    """Runs one trial and reads its end state from `runner.last_simulator`.

    Every step of the trial's simulator starts with a batch of unrestricted
    updates (the plant steps and the controller ticks on grids that the
    chunk ends fall on), and a terminating batch at T ends the run without a
    step: batches beyond steps + 1 are repeats of the batch at T.
    """
    result = runner.run(experiment, trial)
    grasp = runner.diagram(experiment)
    simulator = runner.last_simulator
    context = simulator.get_context()
    plant_context = grasp.scene.plant.GetMyContextFromRoot(context)
    mode = grasp.diagram.GetOutputPort("controller_mode").Eval(context)[0]
    terminated = int(round(mode)) == Mode.DONE
    repeated = (simulator.get_num_unrestricted_updates() - simulator.get_num_steps_taken() - 1
                if terminated else 0)
    return ClosedLoopRun(
        wall_s=result.wall_s, sim_s=context.get_time(),
        q_final=grasp.scene.plant.GetPositions(plant_context, grasp.scene.robot),
        probes=list(result.probes), status=result.status, message=result.message,
        terminated=terminated, repeated_batches=max(repeated, 0),
        final_command=np.array(grasp.diagram.GetOutputPort("desired_state").Eval(context)))


def logged_commands(runner: TrialRunner, experiment: str) -> tuple[np.ndarray, np.ndarray]:
    """(sample times, desired states) from the last trial's "command_log"."""
    grasp = runner.diagram(experiment)
    sink = grasp.diagram.GetSubsystemByName("command_log")
    log = sink.FindLog(runner.last_simulator.get_context())
    return np.array(log.sample_times()), np.array(log.data())


def initial_positions(runner: TrialRunner, experiment: str, trial: int) -> tuple[float, np.ndarray]:
    """(wall time, s, of a fresh context and the IK; the trial's initial robot
    positions, coupled joints included), exactly as the trial sets them."""
    grasp = runner.diagram(experiment)
    start = time.perf_counter()
    context = grasp.diagram.CreateDefaultContext()
    qa, _ = runner.start_configuration(
        grasp, sample_initial_condition(runner.scenario, trial), context)
    wall = time.perf_counter() - start
    return wall, grasp.kinematics.full_positions(qa)


def probe_sim_durations(probes: Sequence[dict]) -> list[float]:
    """Sim time each probe took: differences of the rows' sim_time, from 0."""
    times = [0.0] + [float(row["sim_time"]) for row in probes]
    return [b - a for a, b in itertools.pairwise(times)]


def measure_closed_vs_physics(scenario: Scenario, jobs: Sequence[tuple[str, int]],
                              repeats: int) -> dict:
    """Closed-loop trials and their physics-only replays, timed alternately.

    Each job is first run with its commands logged (not timed); then, `repeats`
    times, each job's closed-loop trial (without the log) and its replay are
    timed one after the other.

    Returns:
        A dict of raw measurements (see `summarize`).
    """
    log_runner = TrialRunner(scenario, log_commands=True)
    closed_runner = TrialRunner(scenario)
    prepared = []
    for experiment, trial in jobs:
        closed_runner.diagram(experiment)  # built outside the timed runs
        logged = run_closed_loop(log_runner, experiment, trial)
        sample_times, samples, end_time = logged.replay_commands(
            *logged_commands(log_runner, experiment), scenario.plant_config.time_step)
        setup_wall, q0 = initial_positions(log_runner, experiment, trial)
        replay = build_replay_diagram(scenario, sample_times, samples)
        floor = build_replay_diagram(scenario, sample_times, samples, python_guard=True)
        prepared.append((experiment, trial, logged, q0, setup_wall, (replay, floor, end_time)))

    per_job = []
    for experiment, trial, logged, _, setup_wall, _ in prepared:
        per_job.append({"experiment": experiment, "trial": trial, "status": logged.status,
                        "message": logged.message, "sim_s": logged.sim_s,
                        "probes": len(logged.probes), "setup_wall_s": setup_wall,
                        "terminated": logged.terminated,
                        "repeated_batches": logged.repeated_batches,
                        "probe_sim_s": probe_sim_durations(logged.probes),
                        "closed_wall_s": [], "physics_wall_s": [], "guard_floor_wall_s": [],
                        "closed_vs_logged_rad": 0.0, "replay_fidelity_rad": 0.0})
    for _ in range(repeats):
        for record, (experiment, trial, logged, q0, _, (replay, floor, end_time)) in zip(
                per_job, prepared, strict=True):
            closed = run_closed_loop(closed_runner, experiment, trial)
            physics_wall, q_replay = simulate_replay(replay, q0, end_time)
            floor_wall, q_floor = simulate_replay(floor, q0, end_time)
            record["closed_wall_s"].append(closed.wall_s)
            record["physics_wall_s"].append(physics_wall)
            record["guard_floor_wall_s"].append(floor_wall)
            # The guard only reads: its replay moves the robot exactly as the other.
            record["replay_fidelity_rad"] = max(
                record["replay_fidelity_rad"], float(np.max(np.abs(q_floor - q_replay))))
            # The closed loop is deterministic (the log sink only publishes),
            # and the replay should end where the closed loop did.
            record["closed_vs_logged_rad"] = max(
                record["closed_vs_logged_rad"],
                float(np.max(np.abs(closed.q_final - logged.q_final))))
            record["replay_fidelity_rad"] = max(
                record["replay_fidelity_rad"],
                float(np.max(np.abs(q_replay - logged.q_final))))
            if closed.status != "ok":
                record["status"], record["message"] = closed.status, closed.message
    return {"jobs": per_job}
