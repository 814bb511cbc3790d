"""`python -m drake_wbgrasp.experiments` with a fake simulation: the command line,
the scenario's layers, and the writing path, run with a fake runner factory
passed in (`main(..., runner_factory=...)`), so no trial is simulated."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import random
import subprocess
import sys

import fakes
import numpy as np
import pytest

from drake_wbgrasp.experiments import analysis, cli, columns, outcomes, records, runner
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import load_scenario, scenario_to_yaml

FAILED_JOB = ("thumb-fingers", 1)
FAILED_FORCE = 99.0  # only the failed trial has it: must not reach the figures


class FakeTrialRunner:
    """Deterministic in (seed, experiment, trial); thumb-fingers trial 1 fails. Its rows
    and physics are the real ones' fields (`fakes`): every probe in the space the real
    schedule gives it, touching the space's regions (a fingertip now and then not)."""

    def __init__(self, scenario, calls: list, stop_after: int | None):
        self.scenario = scenario
        self._calls, self._stop_after = calls, stop_after

    def run(self, experiment, trial):
        if self._stop_after is not None and len(self._calls) == self._stop_after:
            raise KeyboardInterrupt
        self._calls.append((experiment, trial))
        rng = np.random.default_rng(
            [self.scenario.seed, EXPERIMENTS.index(experiment), trial])
        rows = []
        for probe in range(1, self.scenario.experiment.probes + 1):
            space = fakes.space_of_probe(self.scenario, experiment, probe)
            force = 2.0 * math.exp(-probe / 2.0) + 0.3 * rng.random()
            moment = 0.05 * (0.4 if space.name == "thumb_fingers" else 1.0)
            contacts, missing = fakes.touching(space, rng)
            rows.append(fakes.probe_row(
                probe, space.name, net_force=force,
                net_moment=moment * (1 + 0.1 * rng.random()), contacts=contacts,
                missing=missing, space_net_force=force / 2, space_net_moment=moment / 2,
                error=force**2 + moment**2, sim_time=0.5 * probe))
        status, message = "ok", ""
        if (experiment, trial) == FAILED_JOB:
            status, message = "failed", "simulation diverged at probe 3"
            rows = rows[:2]
            for row in rows:
                row["net_force"] = FAILED_FORCE
        return fakes.result(self.scenario, experiment, trial, rows, wall_s=float(rng.random()),
                            status=status, message=message,
                            max_penetration_m=0.001 * rng.random(),
                            min_joint_limit_margin_rad=0.1 + rng.random(),
                            untracked_contacts=int(rng.integers(0, 3)))


class FakeRunners:
    """A runner factory: fake runners, no simulation check. Counts the runners
    it builds and the trials they run; `stop_after` trials, Ctrl-C."""

    def __init__(self, stop_after: int | None = None):
        self.built, self.calls, self.stop_after = 0, [], stop_after

    def __call__(self, scenario_yaml):
        self.built += 1
        return FakeTrialRunner(load_scenario(text=scenario_yaml, experiments=()),
                               self.calls, self.stop_after)

    def check(self, scenario, experiments):
        return None


# --- Argument validation. --------------------------------------------------------------


BAD_ARGUMENTS = [
    (["--trials", "0"], "--trials"),
    (["--trials", "two"], "--trials"),
    (["--trials"], "--trials"),
    (["--probes", "-3"], "--probes"),
    (["--probes", "4", "--switch-probe", "5"], "--switch-probe"),
    (["--switch-probe", "0"], "--switch-probe"),
    (["--seed", "-1"], "--seed"),
    (["--radius", "0"], "--radius"),
    (["--radius", "nan"], "--radius"),
    (["--radius", "-0.04"], "--radius"),
    (["--workers", "0"], "--workers"),
    (["sideways"], "EXPERIMENT"),
    (["palmar", "all", "spiral"], "EXPERIMENT"),
    (["--no-such-option"], "arguments"),
    (["--scenario-text", "trials: many"], "--scenario-text"),
    (["--scenario-text", "colour: red"], "--scenario-text"),
    (["--scenario-text", "experiment: {probes: 4, switch_probe: 9}"],
     "experiment.switch_probe"),
    (["--scenario", "no/such/file.yaml"], "--scenario"),
    (["--scenario-name", "gigantic"], "--scenario-name"),
]


@pytest.mark.parametrize("argv, field_name", BAD_ARGUMENTS)
def test_bad_arguments_exit_2_with_one_line(argv, field_name, tmp_path, capsys):
    """Bad input: exit 2, one stderr line naming the field, nothing written."""
    out_dir = tmp_path / "out"
    factory = FakeRunners()
    status = cli.main([*argv, "--out", str(out_dir)], runner_factory=factory)
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"error: {field_name}: "), lines[0]
    assert captured.out == ""
    assert not out_dir.exists()
    assert factory.built == 0


def test_out_path_that_is_a_file_is_rejected(tmp_path, capsys):
    """--out naming an existing file, or a path under one, is bad input."""
    existing = tmp_path / "results"
    existing.write_text("keep me")
    for out in (existing, existing / "sub"):
        assert cli.main(["--out", str(out)], runner_factory=FakeRunners()) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: --out: ")
    assert existing.read_text() == "keep me"


def test_layers_name_then_file_then_text_then_options(tmp_path, capsys):
    """The named scenario, the scenario file, --scenario-text, then the options, in
    that order; the switch probe is half the probes when no layer gives it."""
    scenario_file = tmp_path / "scenario.yaml"
    scenario_file.write_text("seed: 7\nexperiment: {trials: 5, probes: 8}\n"
                             "cylinder: {radius: 0.05}\n")
    out_dir = tmp_path / "out"
    status = cli.main(["thumb-fingers", "palmar", "palmar", "--scenario-name", "smoke",
                       "--scenario", str(scenario_file),
                       "--scenario-text", "experiment: {probes: 6}\ncylinder: {radius: 0.06}",
                       "--trials", "2", "--radius", "0.03", "--workers", "1",
                       "--out", str(out_dir)], runner_factory=FakeRunners())
    capsys.readouterr()
    assert status == 1  # the fake's thumb-fingers trial 1 fails
    scenario = load_scenario(filename=str(out_dir / "scenario.yaml"))
    assert (scenario.seed, scenario.experiment.trials, scenario.experiment.probes,
            scenario.experiment.switch_probe, scenario.object.radius) == (7, 2, 6, 3, 0.03)
    manifest = json.loads((out_dir / records.RECORD_DIR / records.MANIFEST).read_text())
    assert manifest["experiments"] == ["palmar", "thumb-fingers"]


def test_the_switch_probe_is_checked_only_where_proximal_distal_runs(tmp_path, capsys):
    """--switch-probe past --probes is refused for proximal-distal, not for the
    experiments that do not switch."""
    argv = ["--trials", "1", "--probes", "4", "--switch-probe", "20", "--workers", "1"]
    assert cli.main(["proximal-distal", *argv, "--out", str(tmp_path / "a")],
                    runner_factory=FakeRunners()) == 2
    assert capsys.readouterr().err.startswith(
        "error: --switch-probe: 20: must be in 1..4")
    assert cli.main(["palmar", *argv, "--out", str(tmp_path / "b")],
                    runner_factory=FakeRunners()) == 0
    capsys.readouterr()
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["scenario"]["switch_probe"] == 20
    argv[argv.index("20")] = "0"
    assert cli.main(["palmar", *argv, "--out", str(tmp_path / "c")],
                    runner_factory=FakeRunners()) == 0
    capsys.readouterr()


# --- The writing path. -------------------------------------------------------------------


PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ARGS = ["--trials", "3", "--probes", "6", "--switch-probe", "3", "--seed", "11"]


def test_run_writes_every_output(tmp_path, capsys):
    """All files with their columns; a failed trial is recorded, left out, and fails."""
    factory = FakeRunners()
    out_dir = tmp_path / "out"
    status = cli.main([*ARGS, "--workers", "1", "--out", str(out_dir)],
                      runner_factory=factory)
    err = capsys.readouterr().err
    assert status == 1
    assert "error: 1 of 9 trials failed" in err and "diverged" in err
    assert factory.built == 1  # one runner, reused for every trial
    assert "9/9" in err  # the progress bar's last state

    names = {path.name for path in out_dir.iterdir()}
    # Every output but grasps.png, which needs the trials' grasp quality (the
    # fake trials report none); and no temporary files.
    assert names == {*records.OUTPUT_FILES, records.RECORD_DIR} - {"grasps.png"}
    assert sorted(path.name for path in (out_dir / records.RECORD_DIR).iterdir()) == sorted(
        [records.LOCK, records.MANIFEST]
        + [f"{e}-{t:05d}.json" for e in EXPERIMENTS for t in range(3)])
    for name in ("fig3a.png", "fig3b.png", "fig4a.png", "fig4b.png", "compare.png"):
        data = (out_dir / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, name

    probe_rows = analysis.read_csv(out_dir / "probes.csv")
    with open(out_dir / "probes.csv", newline="") as stream:
        assert tuple(next(csv.reader(stream))) == columns.PROBE_COLUMNS
    assert len(probe_rows) == 8 * 6 + 2  # the failed trial's two probes are kept
    keys = [(EXPERIMENTS.index(row["experiment"]), int(row["trial"]), int(row["probe"]))
            for row in probe_rows]
    assert keys == sorted(keys)

    with open(out_dir / "trials.csv", newline="") as stream:
        header = next(csv.reader(stream))
    assert header == ["experiment", "trial", "status", "message", "yaw_deg",
                      "tilt_x_deg", "tilt_y_deg", "offset_along_m", "offset_across_m",
                      "start_raise_m", "max_penetration_m", "min_joint_limit_margin_rad",
                      "untracked_contacts", "wall_s"]
    trial_rows = analysis.read_csv(out_dir / "trials.csv")
    failed = [row for row in trial_rows if row["status"] != "ok"]
    assert [(row["experiment"], row["trial"], row["status"]) for row in failed] == [
        ("thumb-fingers", "1", "failed")]
    assert failed[0]["message"] == "simulation diverged at probe 3"

    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["trials_failed"] == 1
    # Only the successful trials reach the claims, the figures and the summary.
    assert summary["experiments"]["thumb-fingers"]["trials_ok"] == 2
    assert summary["experiments"]["thumb-fingers"]["per_probe"]["n_trials"] == [2] * 6
    assert max(summary["experiments"]["thumb-fingers"]["per_probe"]["net_force_mean"]) < 3
    assert [claim["id"] for claim in summary["claims"]] == [
        "C1", "C2", "C3", "C4", "C5", "C6"]
    # How often each fingertip touched in the thumb-fingers space's probes of the
    # successful trials, as probes.csv says (palmar has none).
    ok = {(row["experiment"], row["trial"]) for row in trial_rows if row["status"] == "ok"}
    for experiment in EXPERIMENTS:
        distal = [row["contacts"].split(";") for row in probe_rows
                  if row["experiment"] == experiment and row["opposition_space"] == "thumb_fingers"
                  and (row["experiment"], row["trial"]) in ok]
        shares = summary["search"][experiment]["fingertip_touch_share"]
        assert shares == {tip: sum(tip in contacts for contacts in distal) / len(distal)
                          for tip in outcomes.FINGERTIPS} if distal else shares == {}
    assert 0.0 < min(summary["search"]["thumb-fingers"]["fingertip_touch_share"].values()) < 1.0
    assert summary["scenario"] == {"seed": 11, "trials": 3, "probes": 6,
                                   "switch_probe": 3,
                                   "object": "cylinder, radius 4 cm, length 30 cm",
                                   "metric_regions": list(load_scenario().metric_regions)}

    report = (out_dir / "report.md").read_text()
    for text in ("| claim | paper's words | paper reports | measured | holds |",
                 "N·in", "simulation diverged at probe 3", "max_penetration_m",
                 "(fig3a.png)", "(compare.png)", "```yaml\nseed: 11\n",
                 "Fingertips in touch in the thumb-fingers space's probes"):
        assert text in report, text
    assert (out_dir / "scenario.yaml").read_text() == scenario_to_yaml(load_scenario(
        text="seed: 11\nexperiment: {trials: 3, probes: 6, switch_probe: 3}"))


def _result(experiment: str, trial: int) -> dict:
    scenario = load_scenario(text="seed: 11\nexperiment: {probes: 3}", experiments=())
    return records.plain_result(FakeTrialRunner(scenario, [], None).run(experiment, trial))


def test_probes_csv_does_not_depend_on_arrival_order(tmp_path):
    """The CSV files are byte-identical whatever order the results come in, and a
    trial's rows are on disk as soon as it is added."""
    jobs = [(experiment, trial) for experiment in EXPERIMENTS for trial in range(3)]
    texts = []
    for order in (jobs, random.Random(3).sample(jobs, len(jobs))):
        out_dir = tmp_path / f"out{len(texts)}"
        (out_dir / records.RECORD_DIR).mkdir(parents=True)
        writer = records.ResultWriter(out_dir, {}, probes=3)
        for done, job in enumerate(order, start=1):
            writer.add(_result(*job))
            on_disk = analysis.read_csv(out_dir / "probes.csv")
            assert len({analysis.trial_key(row) for row in on_disk}) == done
        texts.append([(out_dir / name).read_bytes() for name in ("probes.csv", "trials.csv")])
    assert texts[0] == texts[1]
    assert b"99" in texts[0][0]  # the failed trial's probes are recorded


def test_run_one_experiment_skips_other_figures(tmp_path, capsys):
    """Only the chosen experiment's figures; claims needing others are not run;
    a folder holding other files is refused, and --overwrite replaces only the
    command's own files."""
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "fig4a.png").write_bytes(b"stale")
    (out_dir / "notes.txt").write_text("not ours")
    scenario = load_scenario(text="experiment: {trials: 2, probes: 4, switch_probe: 2}")
    with pytest.raises(runner.InputError, match="--overwrite"):
        runner.run(scenario=scenario, experiments=["palmar"], out_dir=out_dir, workers=1,
                   runner_factory=FakeRunners())
    assert sorted(path.name for path in out_dir.iterdir()) == ["fig4a.png", "notes.txt"]
    status = runner.run(scenario=scenario, experiments=["palmar"], out_dir=out_dir,
                        workers=1, overwrite=True, runner_factory=FakeRunners())
    capsys.readouterr()
    assert status == 0
    names = {path.name for path in out_dir.iterdir()}
    assert {"fig3a.png", "compare.png", "notes.txt"} <= names
    assert not names & {"fig3b.png", "fig4a.png", "fig4b.png"}
    assert (out_dir / "notes.txt").read_text() == "not ours"
    summary = json.loads((out_dir / "summary.json").read_text())
    holds = {claim["id"]: claim["holds"] for claim in summary["claims"]}
    assert holds["C3"] is None and holds["C6"] is None
    assert "not run" in (out_dir / "report.md").read_text()


def test_an_ok_result_with_missing_probes_or_nan_is_failed():
    """The command does not take a runner's "ok" on trust."""
    probes = [{"probe": k, "net_force": 1.0, "net_moment": 0.01} for k in (1, 2, 3)]
    result = {"experiment": "palmar", "trial": 0, "status": "ok", "probes": probes,
              "physics": {"max_penetration_m": 0.001}}
    assert records.result_problem(result, 3) == ""
    assert records.result_problem({**result, "probes": probes[:2]}, 3) == (
        "returned 2 probe rows numbered [1, 2], expected 1..3")
    bad = [dict(probe) for probe in probes]
    bad[2]["net_moment"] = math.inf
    assert records.result_problem({**result, "probes": bad}, 3) == (
        "inf in net_moment at probe 3")
    assert records.result_problem(
        {**result, "physics": {"max_penetration_m": math.nan}}, 3) == (
        "nan in physics check max_penetration_m")


def test_resume_keeps_finished_trials_and_gives_the_same_files(tmp_path, capsys):
    """A run stopped after 4 trials and resumed writes what one run writes,
    running only the trials that were not finished; the bar starts at 4."""
    assert cli.main([*ARGS, "--workers", "1", "--out", str(tmp_path / "one")],
                    runner_factory=FakeRunners()) == 1
    out_dir = tmp_path / "resumed"
    stopping = FakeRunners(stop_after=4)
    assert cli.main([*ARGS, "--workers", "1", "--out", str(out_dir)],
                    runner_factory=stopping) == 130
    assert "interrupted by SIGINT: 4 of 9 trials finished" in capsys.readouterr().err
    assert len(analysis.read_csv(out_dir / "trials.csv")) == 4
    resuming = FakeRunners()
    assert cli.main([*ARGS, "--workers", "1", "--out", str(out_dir), "--resume"],
                    runner_factory=resuming) == 1
    err = capsys.readouterr().err
    assert "resuming: 4 of 9 trials already done, 5 to run" in err
    assert "4/9" in err and "9/9" in err
    assert len(stopping.calls) == 4 and len(resuming.calls) == 5
    assert not set(stopping.calls) & set(resuming.calls)
    for name in ("probes.csv", "trials.csv"):
        assert (out_dir / name).read_bytes() == (tmp_path / "one" / name).read_bytes()
    # The report's wall time is the resumed session's, and says so.
    assert "this session, resumed with 4 of 9 trials done" in (out_dir / "report.md").read_text()
    assert "resumed with" not in (tmp_path / "one" / "report.md").read_text()


def test_the_viewer_options_choose_the_runner_factory():
    """--meshcat and --record are viewer options of the default factory, passed in."""
    from drake_wbgrasp.experiments.simulation import TrialRunners, ViewerOptions

    dut = TrialRunners(ViewerOptions(record_dir=None, meshcat=True))
    assert dut.viewer.enabled and not TrialRunners().viewer.enabled
    assert hash(dut) == hash(dataclasses.replace(dut))  # a worker cache key


@pytest.mark.slow
@pytest.mark.slow
def test_a_folder_another_process_is_writing_is_refused(tmp_path, capsys):
    """While another process holds the run's lock, the folder is bad input."""
    out_dir = tmp_path / "out"
    assert cli.main([*ARGS, "--workers", "1", "--out", str(out_dir)],
                    runner_factory=FakeRunners()) == 1
    capsys.readouterr()
    lock = out_dir / records.RECORD_DIR / records.LOCK
    holder = subprocess.Popen(
        [sys.executable, "-c", "import filelock, sys, time; lock = filelock.FileLock("
         f"{str(lock)!r}); lock.acquire(); print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert cli.main([*ARGS, "--workers", "1", "--out", str(out_dir), "--resume"],
                        runner_factory=FakeRunners()) == 2
        line = capsys.readouterr().err.strip()
        assert line.startswith(f"error: --out: {out_dir}: a folder no other run is writing")
    finally:
        holder.kill()
        holder.wait()
    assert cli.main([*ARGS, "--workers", "1", "--out", str(out_dir), "--resume"],
                    runner_factory=FakeRunners()) == 1
