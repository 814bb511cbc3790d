"""The performance bench: `python -m drake_wbgrasp.bench`.

Measures, on a small subset of the paper's experiments, and prints as a
markdown table (and writes bench.json with --out):

- the real-time factor (sim time / wall time) of closed-loop trials;
- the closed-loop / physics-only ratio: each trial is run once with the
  controller's commands logged (the diagram's "command_log"), then the same
  commands are replayed open loop, as a zero-order hold in a C++
  `TrajectorySource`, into a diagram holding only the plant and the scene
  graph (`add_scene`), from the same initial positions, for the same sim
  time. Closed-loop trials and replays are timed alternately in this one
  process; the ratio is of their medians. The replay's final robot positions
  are compared with the closed loop's (a faithful replay gives the same
  motion: "replay fidelity");
- the floor of any Python guard at the controller's rate: the same replay
  with the tactile sensor and one Python system added that, every tick,
  reads the sensor's force and compares it with the contact threshold, and
  does nothing else (the least a guarded Python controller does), timed
  alongside; its ratio to the physics-only replay is what a closed loop
  with such a guard cannot beat;
- per-probe wall and sim time;
- throughput with 1 and 2 worker processes (each a long-lived `TrialRunner`,
  as `python -m drake_wbgrasp.experiments` runs them) and their ratio, with
  each worker's peak memory;
- the wall time of the full default run (3 experiments x 40 trials x 40
  probes) extrapolated from the per-probe wall time and the 2-worker speedup.

With --profile N it also runs one closed-loop trial under cProfile and prints
where the time went: inside `Simulator.AdvanceTo` (C++: the plant, SAP,
geometry) versus the Python systems' update and calc functions that
AdvanceTo calls back.

The numbers depend on the machine and on what else runs on it: the table's
header records the cores and the load average before and after.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import itertools
import json
import math
import multiprocessing
import os
import platform
import pstats
import queue
import resource
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_wbgrasp.diagram import EXPERIMENTS
from drake_wbgrasp.probe import Mode
from drake_wbgrasp.scenario import (
    ExperimentConfig,
    Scenario,
    load_scenario,
    scenario_to_yaml,
)
from drake_wbgrasp.scene import TACTILE_REGIONS, Scene, add_scene
from drake_wbgrasp.tactile import TactileSensor
from drake_wbgrasp.trial import TrialRunner, sample_initial_condition

#: The full default run the extrapolation is for: every experiment, with the
#: default trials and probes (paper section 5: 40 x 40).
FULL_RUN_TRIALS = ExperimentConfig().trials * len(EXPERIMENTS)
FULL_RUN_PROBES = FULL_RUN_TRIALS * ExperimentConfig().probes

#: Worker counts whose throughput is measured.
WORKER_COUNTS = (1, 2)

#: The table's rows, in order: (key, label, unit). `format_table` prints
#: every one of them ("n/a" where a value could not be measured).
ROWS: tuple[tuple[str, str, str], ...] = (
    ("real_time_factor", "real-time factor, closed loop", "sim s / wall s"),
    ("real_time_factor_physics", "real-time factor, physics only", "sim s / wall s"),
    ("closed_loop_wall_s", "closed-loop trial wall", "s"),
    ("physics_only_wall_s", "physics-only replay wall", "s"),
    ("closed_over_physics", "closed loop / physics only", "ratio"),
    ("guard_floor_over_physics", "floor: physics + a Python guard / physics only", "ratio"),
    ("trial_setup_wall_s", "trial set-up wall (context + IK)", "s"),
    ("replay_fidelity_rad", "replay fidelity: max final |dq|", "rad"),
    ("probe_wall_s", "per-probe wall", "s"),
    ("probe_sim_s", "per-probe sim time", "s"),
    ("throughput_1", "throughput, 1 worker", "trials/s"),
    ("throughput_2", "throughput, 2 workers", "trials/s"),
    ("throughput_ratio", "throughput ratio, 2 / 1 workers", "ratio"),
    ("worker_startup_s", "worker start-up (spawn, import, build)", "s"),
    ("peak_memory_worker_mb", "peak memory per worker", "MB"),
    ("peak_memory_bench_mb", "peak memory, bench process", "MB"),
    ("full_run_s", "full run, extrapolated", "s"),
    ("failed_trials", "failed trials", "count"),
)


# --- The physics-only replay. ------------------------------------------------------


@dataclasses.dataclass
class ReplayDiagram:
    """A diagram of only the plant and scene graph, fed recorded commands.

    Attributes:
        diagram: the built Diagram (no Python systems in it).
        scene: the plant, scene graph and robot.
        source: the TrajectorySource replaying the desired states.
    """

    diagram: Diagram
    scene: Scene
    source: TrajectorySource


def command_trajectory(sample_times: np.ndarray, samples: np.ndarray,
                       time_step: float) -> PiecewisePolynomial:
    """A zero-order hold of commands sampled at every plant step.

    Each sample k (taken at plant step time t_k) holds over
    [t_k - h/2, t_k + h/2), so that the plant's update at t_k reads sample k
    whatever the rounding of t_k; the last sample is repeated to give it a
    segment of its own.

    Args:
        sample_times: the sample times, s (n, increasing, one per plant step).
        samples: the desired states (rows, n).
        time_step: the plant's time step h, s.
    """
    sample_times = np.asarray(sample_times, dtype=float)
    samples = np.asarray(samples, dtype=float)
    if samples.ndim != 2 or samples.shape[1] != len(sample_times) or len(sample_times) < 1:
        raise ValueError(f"commands: {samples.shape} samples for {len(sample_times)} times")
    half = 0.5 * time_step
    breaks = np.concatenate([sample_times - half, [sample_times[-1] + half]])
    return PiecewisePolynomial.ZeroOrderHold(breaks, np.hstack([samples, samples[:, -1:]]))


class PythonGuardFloor(LeafSystem):
    """The least a guarded Python controller does each tick: read the
    tactile force and compare it with the contact threshold (the bench's
    floor; it commands nothing).

    Input ports:
        tactile_force: per region contact force, N.
    """

    def __init__(self, num_regions: int, period: float, threshold: float):
        super().__init__()
        self._force = self.DeclareVectorInputPort("tactile_force", num_regions)
        self._threshold = threshold
        self.touches = 0  # ticks that saw a touch (so the work is not dead)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def _update(self, context, state):
        if np.any(self._force.Eval(context) > self._threshold):
            self.touches += 1
        return EventStatus.DidNothing()


def build_replay_diagram(scenario: Scenario, sample_times: np.ndarray,
                         samples: np.ndarray, *, python_guard: bool = False) -> ReplayDiagram:
    """The plant and scene graph alone, the robot's desired-state input fed
    by a zero-order-hold replay of `samples` (see `command_trajectory`).
    With `python_guard`, also the tactile sensor and a `PythonGuardFloor`
    ticking at the controller's period."""
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario)
    source = builder.AddNamedSystem("command_replay", TrajectorySource(
        command_trajectory(sample_times, samples, scenario.plant_config.time_step)))
    builder.Connect(source.get_output_port(),
                    scene.plant.get_desired_state_input_port(scene.robot))
    if python_guard:
        sensor = builder.AddNamedSystem("tactile_sensor", TactileSensor(
            TACTILE_REGIONS, scene.region_geometry, scene.robot_geometries))
        builder.Connect(scene.plant.get_contact_results_output_port(),
                        sensor.GetInputPort("contact_results"))
        guard = builder.AddNamedSystem("python_guard", PythonGuardFloor(
            len(TACTILE_REGIONS), scenario.controller.period,
            scenario.controller.contact_force_threshold))
        builder.Connect(sensor.GetOutputPort("force"), guard.GetInputPort("tactile_force"))
    diagram = builder.Build()
    diagram.set_name("physics_python_guard_replay" if python_guard else "physics_only_replay")
    return ReplayDiagram(diagram=diagram, scene=scene, source=source)


def simulate_replay(replay: ReplayDiagram, q0: np.ndarray,
                    end_time: float) -> tuple[float, np.ndarray]:
    """Runs the replay from robot positions q0 (at rest) to `end_time`.

    Returns:
        (wall time, s, of context + simulator + AdvanceTo; final robot positions).
    """
    plant, robot = replay.scene.plant, replay.scene.robot
    start = time.perf_counter()
    context = replay.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, robot, q0)
    simulator = Simulator(replay.diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(end_time)
    wall = time.perf_counter() - start
    return wall, plant.GetPositions(plant_context, robot)


# --- Closed loop. -------------------------------------------------------------------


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
    qa = runner.initial_configuration(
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


# --- Throughput with worker processes. ----------------------------------------------


def _throughput_worker(rank: int, scenario_yaml: str, experiments: list[str],
                       jobs, results) -> None:
    """A worker: one TrialRunner, built once; runs jobs until it reads None."""
    runner = TrialRunner(load_scenario(text=scenario_yaml))
    for experiment in experiments:
        runner.diagram(experiment)
    results.put(("ready", rank, None))
    while True:
        job = jobs.get()
        if job is None:
            break
        result = runner.run(*job)
        results.put(("trial", rank, {"experiment": result.experiment, "trial": result.trial,
                                     "status": result.status, "wall_s": result.wall_s,
                                     "probes": len(result.probes)}))
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    results.put(("done", rank, peak_mb))


def _get(results, processes, timeout_s: float):
    """The next worker message; raises if every worker died or time ran out."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return results.get(timeout=1.0)
        except queue.Empty:
            if not any(p.is_alive() for p in processes):
                codes = [p.exitcode for p in processes]
                raise RuntimeError(f"bench workers exited early (exit codes {codes})") \
                    from None
            if time.monotonic() > deadline:
                raise RuntimeError(f"bench workers: no message in {timeout_s:g} s") from None


def measure_throughput(scenario: Scenario, jobs: Sequence[tuple[str, int]],
                       workers: int, *, timeout_s: float = 1800.0) -> dict:
    """Runs `jobs` on `workers` spawned processes, each a long-lived TrialRunner.

    Timing starts once every worker has imported Drake and built its
    diagrams (that start-up is reported apart) and ends at the last result.

    Returns:
        trials_per_s, probes_per_s, elapsed_s, startup_s (slowest worker),
        peak_memory_mb (each worker's RUSAGE_SELF maxrss), children_maxrss_mb
        (RUSAGE_CHILDREN after they are joined), trials (each result).
    """
    context = multiprocessing.get_context("spawn")
    job_queue, results = context.Queue(), context.Queue()
    experiments = sorted({experiment for experiment, _ in jobs})
    scenario_yaml = scenario_to_yaml(scenario)
    spawned = time.perf_counter()
    processes = [context.Process(target=_throughput_worker, daemon=True,
                                 args=(rank, scenario_yaml, experiments, job_queue, results))
                 for rank in range(workers)]
    for process in processes:
        process.start()
    try:
        for _ in range(workers):
            kind, _, _ = _get(results, processes, timeout_s)
            assert kind == "ready", kind
        startup = time.perf_counter() - spawned
        start = time.perf_counter()
        for job in jobs:
            job_queue.put(job)
        for _ in range(workers):
            job_queue.put(None)
        # An idle worker's "done" may come before a busy one's last trial.
        trials, peaks = [], {}
        elapsed = math.nan
        while len(trials) < len(jobs) or len(peaks) < workers:
            kind, rank, payload = _get(results, processes, timeout_s)
            if kind == "trial":
                trials.append(payload)
                if len(trials) == len(jobs):
                    elapsed = time.perf_counter() - start
            elif kind == "done":
                peaks[rank] = payload
        for process in processes:
            process.join(timeout=60.0)
    finally:
        for process in processes:
            if process.is_alive():
                process.terminate()
                process.join()
    probes = sum(t["probes"] for t in trials)
    return {"workers": workers, "elapsed_s": elapsed, "startup_s": startup,
            "trials_per_s": len(jobs) / elapsed, "probes_per_s": probes / elapsed,
            "peak_memory_mb": [peaks[rank] for rank in sorted(peaks)],
            "children_maxrss_mb":
                resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0,
            "trials": trials}


# --- Profile. -----------------------------------------------------------------------


def _function_name(key) -> str:
    filename, line, name = key
    if filename == "~":
        return name
    parts = Path(filename).parts
    short = "/".join(parts[-2:]) if "drake_wbgrasp" in parts else Path(filename).name
    return f"{short}:{line}({name})"


def profile_trial(scenario: Scenario, experiment: str, trial: int, *, top: int = 15) -> dict:
    """One closed-loop trial under cProfile (diagram built beforehand).

    Returns:
        total_s; advance_to_s (AdvanceTo's cumulative time) and
        advance_to_internal_s (its own time: C++ physics, geometry, the
        framework); callbacks (the Python functions AdvanceTo calls back,
        with their cumulative time, largest first); top (the `top` largest
        entries by own time); text (pstats' own listing).
    """
    runner = TrialRunner(scenario)
    runner.diagram(experiment)
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.enable()
    runner.run(experiment, trial)
    profiler.disable()
    total = time.perf_counter() - start
    stats = pstats.Stats(profiler)
    entries = stats.stats  # key -> (primitive calls, calls, own, cumulative, callers)
    advance = [key for key in entries if "AdvanceTo" in key[2]]
    advance_cum = sum(entries[key][3] for key in advance)
    advance_own = sum(entries[key][2] for key in advance)
    callbacks = {}
    for key, (_, _, _, _, callers) in entries.items():
        for caller in advance:
            if caller in callers:
                edge = callers[caller]  # (primitive calls, calls, own, cumulative)
                name = _function_name(key)
                calls, cumulative = callbacks.get(name, (0, 0.0))
                callbacks[name] = (calls + edge[1], cumulative + edge[3])
    ranked = sorted(entries.items(), key=lambda item: item[1][2], reverse=True)[:top]
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(top)
    return {
        "experiment": experiment, "trial": trial, "total_s": total,
        "advance_to_s": advance_cum, "advance_to_internal_s": advance_own,
        "callbacks": [{"function": name, "calls": calls, "cumulative_s": cumulative}
                      for name, (calls, cumulative)
                      in sorted(callbacks.items(), key=lambda kv: -kv[1][1])],
        "top": [{"function": _function_name(key), "calls": value[1], "own_s": value[2],
                 "cumulative_s": value[3]} for key, value in ranked],
        "text": text.getvalue(),
    }


def format_profile(profile: dict, *, top: int = 10) -> str:
    """A short markdown account of `profile_trial`'s result."""
    total = profile["total_s"]
    python = sum(c["cumulative_s"] for c in profile["callbacks"])

    def share(seconds: float) -> str:
        return f"{seconds:.3g} s ({100 * seconds / total:.0f} %)" if total > 0 else "n/a"

    lines = [f"cProfile of {profile['experiment']} trial {profile['trial']}: "
             f"{total:.3g} s under the profiler",
             f"- Simulator.AdvanceTo, cumulative: {share(profile['advance_to_s'])}",
             f"- AdvanceTo's own time (C++: plant, SAP, geometry, framework): "
             f"{share(profile['advance_to_internal_s'])}",
             f"- Python callbacks from AdvanceTo, cumulative: {share(python)}"]
    lines += [f"  - {c['function']}: {share(c['cumulative_s'])}, {c['calls']} calls"
              for c in profile["callbacks"][:top]]
    lines.append("- largest own times:")
    lines += [f"  - {e['function']}: {share(e['own_s'])}, {e['calls']} calls"
              for e in profile["top"][:top]]
    return "\n".join(lines)


# --- The bench. ---------------------------------------------------------------------


def bench_scenario(scenario: Scenario, *, trials: int, probes: int) -> Scenario:
    """The scenario with `trials` and `probes`; the switch probe kept if it
    fits, else moved to the middle."""
    switch = scenario.experiment.switch_probe
    if switch > probes:
        switch = max(1, probes // 2)
    return dataclasses.replace(scenario, experiment=dataclasses.replace(
        scenario.experiment, trials=trials, probes=probes, switch_probe=switch))


def _median(values) -> float:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(values) if values else math.nan


def _machine() -> dict:
    from importlib import metadata

    try:
        drake_version = metadata.version("drake")
    except metadata.PackageNotFoundError:  # a source build of Drake
        drake_version = "?"
    return {"cpus": os.cpu_count(), "python": platform.python_version(),
            "drake": drake_version, "platform": platform.platform(),
            "load_average_before": list(os.getloadavg())}


def summarize(closed: dict, throughput: dict[int, dict], *, probes: int) -> dict:
    """The table's values from the raw measurements.

    Medians are over every (job, repeat); the closed-loop / physics-only ratio
    is the sum over jobs of each job's median closed-loop wall over the same
    for its replays (with one job, the ratio of the medians). Per-probe wall is
    each trial's wall over its probes. The full run is extrapolated as
    FULL_RUN_PROBES x per-probe wall / (2-worker speedup) + worker start-up.
    """
    jobs = closed["jobs"]
    closed_medians = [_median(j["closed_wall_s"]) for j in jobs]
    physics_medians = [_median(j["physics_wall_s"]) for j in jobs]
    floor_medians = [_median(j.get("guard_floor_wall_s", [])) for j in jobs]
    rtf = [j["sim_s"] / w for j in jobs for w in j["closed_wall_s"] if w > 0]
    rtf_physics = [j["sim_s"] / w for j in jobs for w in j["physics_wall_s"] if w > 0]
    probe_wall = [w / j["probes"] for j in jobs if j["probes"] for w in j["closed_wall_s"]]
    probe_sim = [d for j in jobs for d in j["probe_sim_s"]]
    values: dict[str, float | None] = {key: None for key, _, _ in ROWS}
    values.update({
        "real_time_factor": _median(rtf),
        "real_time_factor_physics": _median(rtf_physics),
        "closed_loop_wall_s": _median([w for j in jobs for w in j["closed_wall_s"]]),
        "physics_only_wall_s": _median([w for j in jobs for w in j["physics_wall_s"]]),
        "closed_over_physics": (sum(closed_medians) / sum(physics_medians)
                                if sum(physics_medians) > 0 else math.nan),
        "guard_floor_over_physics": (sum(floor_medians) / sum(physics_medians)
                                     if sum(physics_medians) > 0 else math.nan),
        "trial_setup_wall_s": _median([j["setup_wall_s"] for j in jobs]),
        "replay_fidelity_rad": max(j["replay_fidelity_rad"] for j in jobs),
        "probe_wall_s": _median(probe_wall),
        "probe_sim_s": _median(probe_sim),
    })
    notes = {
        "closed_over_physics": f"{len(jobs)} trial(s), alternated; issue target <= 1.15",
        "guard_floor_over_physics": ("the same replay with the sensor and a Python "
                                     "system reading its force every tick, alternated"),
        "replay_fidelity_rad": "replay vs closed loop, robot positions at the end",
        "probe_wall_s": f"trial wall / {probes} probes, median",
        "probe_sim_s": (f"median; mean {statistics.fmean(probe_sim):.3g} s"
                        if probe_sim else ""),
    }
    failed = sum(j["status"] != "ok" for j in jobs)
    for workers, measured in throughput.items():
        key = f"throughput_{workers}"
        if key in values:
            values[key] = measured["trials_per_s"]
            notes[key] = (f"{measured['probes_per_s']:.3g} probes/s over "
                          f"{len(measured['trials'])} trials")
        failed += sum(t["status"] != "ok" for t in measured["trials"])
    if 1 in throughput and 2 in throughput:
        values["throughput_ratio"] = (throughput[2]["trials_per_s"]
                                      / throughput[1]["trials_per_s"])
        notes["throughput_ratio"] = "issue target >= 1.7"
    if throughput:
        values["worker_startup_s"] = max(m["startup_s"] for m in throughput.values())
        peaks = [p for m in throughput.values() for p in m["peak_memory_mb"]]
        values["peak_memory_worker_mb"] = max(peaks)
        children = max(m["children_maxrss_mb"] for m in throughput.values())
        notes["peak_memory_worker_mb"] = (f"max RUSAGE_SELF maxrss over workers "
                                          f"(RUSAGE_CHILDREN {children:.0f} MB); "
                                          "issue target <= 400")
    values["peak_memory_bench_mb"] = (
        resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    speedup = values["throughput_ratio"] if values["throughput_ratio"] else 1.0
    values["full_run_s"] = (FULL_RUN_PROBES * values["probe_wall_s"] / speedup
                            + (values["worker_startup_s"] or 0.0))
    divisor = f"{speedup:.2f}" if values["throughput_ratio"] else "1 (no 2-worker run)"
    notes["full_run_s"] = (f"{FULL_RUN_PROBES} probes x per-probe wall / {divisor} "
                           f"+ start-up = {values['full_run_s'] / 60:.1f} min; "
                           "issue target <= 300 s")
    if 2 in throughput:
        direct = FULL_RUN_PROBES / throughput[2]["probes_per_s"]
        notes["throughput_2"] += (f"; full run at this rate {direct:.0f} s")
    values["failed_trials"] = failed
    return {"values": values, "notes": notes}


def _format_value(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if isinstance(value, int):
        return str(value)
    if value != 0 and abs(value) < 1e-3:
        return f"{value:.2e}"
    if abs(value) >= 1000:
        return f"{value:.0f}"
    return f"{value:.3g}"


def format_table(result: dict) -> str:
    """The bench as a markdown table: every row of ROWS, with a header
    saying what was run and on what."""
    machine, config = result["machine"], result["config"]
    summary = result["summary"]
    lines = [
        f"drake_wbgrasp bench: {', '.join(config['experiments'])}, {config['trials']} trial(s)"
        f" x {config['probes']} probes, {config['repeats']} repeat(s), time step "
        f"{config['time_step'] * 1000:g} ms",
        f"machine: {machine['cpus']} CPUs, Python {machine['python']}, drake "
        f"{machine['drake']}, load average (1, 5, 15 min) before "
        f"{', '.join(f'{x:.2f}' for x in machine['load_average_before'])}, after "
        f"{', '.join(f'{x:.2f}' for x in machine['load_average_after'])}",
        "",
        "| quantity | value | unit | note |",
        "|---|---|---|---|",
    ]
    for key, label, unit in ROWS:
        note = summary["notes"].get(key, "")
        lines.append(f"| {label} | {_format_value(summary['values'][key])} | {unit} | {note} |")
    return "\n".join(lines)


def run(*, scenario: Scenario, experiments: Sequence[str], trials: int, probes: int,
        repeats: int, worker_counts: Sequence[int] = WORKER_COUNTS,
        profile_top: int = 0, out: str | os.PathLike | None = None) -> dict:
    """Runs the bench.

    Args:
        scenario: the scenario (its trials and probes are replaced).
        experiments: the experiments to run, each of EXPERIMENTS.
        trials: trials per experiment (trial indices 0..trials-1).
        probes: probes per trial.
        repeats: how many times each closed-loop trial and replay is timed.
        worker_counts: the worker counts whose throughput is measured (the
            same jobs each time); empty to skip.
        profile_top: if > 0, profile one closed-loop trial and keep this many
            top entries.
        out: if given, bench.json is written in this folder.

    Returns:
        {"machine", "config", "closed_loop", "throughput", "profile",
        "summary": {"values", "notes"}}.
    """
    for experiment in experiments:
        if experiment not in EXPERIMENTS:
            raise ValueError(f"experiment: {experiment!r}: must be one of "
                             f"{', '.join(EXPERIMENTS)}")
    for name, value in (("trials", trials), ("probes", probes), ("repeats", repeats)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name}: {value!r}: must be an integer >= 1")
    machine = _machine()
    scenario = bench_scenario(scenario, trials=trials, probes=probes)
    jobs = [(experiment, trial) for experiment in experiments for trial in range(trials)]
    closed = measure_closed_vs_physics(scenario, jobs, repeats)
    # Every worker count runs the same jobs: at least two per worker of the
    # largest count, so that none idles (more trial indices if needed).
    throughput_trials = max(trials, 2 * max(worker_counts, default=1))
    throughput_jobs = [(experiment, trial) for experiment in experiments
                       for trial in range(throughput_trials)]
    throughput = {workers: measure_throughput(scenario, throughput_jobs, workers)
                  for workers in worker_counts}
    profile = profile_trial(scenario, *jobs[0], top=profile_top) if profile_top > 0 else None
    machine["load_average_after"] = list(os.getloadavg())
    result = {
        "machine": machine,
        "config": {"experiments": list(experiments), "trials": trials, "probes": probes,
                   "repeats": repeats, "time_step": scenario.plant_config.time_step,
                   "worker_counts": list(worker_counts),
                   "throughput_trials": throughput_trials,
                   "full_run_probes": FULL_RUN_PROBES},
        "closed_loop": closed,
        "throughput": {str(k): v for k, v in throughput.items()},
        "profile": profile,
        "summary": summarize(closed, throughput, probes=probes),
    }
    if out is not None:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "bench.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    return result


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m drake_wbgrasp.bench",
        description="Times closed-loop trials against the physics alone, with 1 and 2 "
        "workers, and extrapolates the full run; prints a markdown table.")
    parser.add_argument("--trials", type=int, default=2, metavar="N",
                        help="trials per experiment (default 2)")
    parser.add_argument("--probes", type=int, default=4, metavar="N",
                        help="probes per trial (default 4)")
    parser.add_argument("--repeats", type=int, default=3, metavar="R",
                        help="timed repeats of each closed-loop trial and replay (default 3)")
    parser.add_argument("--experiment", default="proximal-distal", metavar="NAME",
                        help=f"one of {', '.join(EXPERIMENTS)}, or all "
                        "(default proximal-distal)")
    parser.add_argument("--scenario", metavar="FILE", help="scenario YAML file")
    parser.add_argument("--scenario-text", metavar="YAML",
                        help="scenario YAML applied over --scenario")
    parser.add_argument("--no-workers", action="store_true",
                        help="skip the 1- and 2-worker throughput runs")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="also cProfile one closed-loop trial and print N top entries")
    parser.add_argument("--out", metavar="DIR", help="write DIR/bench.json")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parses the command line and runs the bench; 0 on success, 2 on bad input."""
    args = _parser().parse_args(argv)
    experiments = list(EXPERIMENTS) if args.experiment == "all" else [args.experiment]
    try:
        scenario = load_scenario(filename=args.scenario, text=args.scenario_text)
        result = run(scenario=scenario, experiments=experiments, trials=args.trials,
                     probes=args.probes, repeats=args.repeats,
                     worker_counts=() if args.no_workers else WORKER_COUNTS,
                     profile_top=args.profile, out=args.out)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(format_table(result))
    if result["profile"] is not None:
        print()
        print(format_profile(result["profile"], top=args.profile))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
