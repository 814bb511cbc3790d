"""The bench's table: the values from the raw measurements (`summarize`) and
the markdown table of every row (`format_table`)."""

from __future__ import annotations

import math
import resource
import statistics

from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import ExperimentConfig

#: The full default run the extrapolation is for: every experiment, with the
#: default trials and probes (paper section 5: 40 x 40).
FULL_RUN_TRIALS = ExperimentConfig().trials * len(EXPERIMENTS)
FULL_RUN_PROBES = FULL_RUN_TRIALS * ExperimentConfig().probes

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


def _median(values) -> float:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(values) if values else math.nan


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
        "closed_over_physics": f"{len(jobs)} trial(s), alternated; target <= 1.15",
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
        notes["throughput_ratio"] = "target >= 1.7"
    if throughput:
        values["worker_startup_s"] = max(m["startup_s"] for m in throughput.values())
        peaks = [p for m in throughput.values() for p in m["peak_memory_mb"]]
        values["peak_memory_worker_mb"] = max(peaks)
        children = max(m["children_maxrss_mb"] for m in throughput.values())
        notes["peak_memory_worker_mb"] = (f"max RUSAGE_SELF maxrss over workers "
                                          f"(RUSAGE_CHILDREN {children:.0f} MB); "
                                          "target <= 400")
    values["peak_memory_bench_mb"] = (
        resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    speedup = values["throughput_ratio"] if values["throughput_ratio"] else 1.0
    values["full_run_s"] = (FULL_RUN_PROBES * values["probe_wall_s"] / speedup
                            + (values["worker_startup_s"] or 0.0))
    divisor = f"{speedup:.2f}" if values["throughput_ratio"] else "1 (no 2-worker run)"
    notes["full_run_s"] = (f"{FULL_RUN_PROBES} probes x per-probe wall / {divisor} "
                           f"+ start-up = {values['full_run_s'] / 60:.1f} min; "
                           "target <= 300 s")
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

