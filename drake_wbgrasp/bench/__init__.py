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
  on the local pool `python -m drake_wbgrasp.experiments` runs them on) and
  their ratio, with each worker's peak memory;
- the wall time of the full default run (3 experiments x 40 trials x 40
  probes) extrapolated from the per-probe wall time and the 2-worker speedup.

With --profile N it also runs one closed-loop trial under cProfile and prints
where the time went: inside `Simulator.AdvanceTo` (C++: the plant, SAP,
geometry) versus the Python systems' update and calc functions that
AdvanceTo calls back.

The numbers depend on the machine and on what else runs on it: the table's
header records the cores and the load average before and after.

The modules: replay (the physics-only replay and the guard floor),
closed_loop (closed-loop trials against their replays), throughput (worker
processes), profiling (cProfile), table (the values and the table), smoke
(`--smoke`: the newcomer's first run, `--scenario-name smoke`, timed against
README's minute), command (`run` and `main`).
"""

from drake_wbgrasp.bench.closed_loop import (
    ClosedLoopRun,
    initial_positions,
    logged_commands,
    measure_closed_vs_physics,
    probe_sim_durations,
    run_closed_loop,
)
from drake_wbgrasp.bench.command import WORKER_COUNTS, bench_scenario, main, run
from drake_wbgrasp.bench.profiling import format_profile, profile_trial
from drake_wbgrasp.bench.replay import (
    PythonGuardFloor,
    ReplayDiagram,
    build_replay_diagram,
    command_trajectory,
    simulate_replay,
)
from drake_wbgrasp.bench.table import (
    FULL_RUN_PROBES,
    FULL_RUN_TRIALS,
    ROWS,
    format_table,
    summarize,
)
from drake_wbgrasp.bench.throughput import measure_throughput

__all__ = [
    "FULL_RUN_PROBES", "FULL_RUN_TRIALS", "ROWS", "WORKER_COUNTS", "ClosedLoopRun",
    "PythonGuardFloor", "ReplayDiagram", "bench_scenario", "build_replay_diagram",
    "command_trajectory", "format_profile", "format_table", "initial_positions",
    "logged_commands", "main", "measure_closed_vs_physics", "measure_throughput",
    "probe_sim_durations", "profile_trial", "run", "run_closed_loop", "simulate_replay",
    "summarize",
]
