"""Reliability of `python -m drake_wbgrasp.experiments` and its Dask executor,
on the real simulation at small scale.

One uninterrupted reference run (palmar, 3 trials x 3 probes, 1 worker) is
made once; 2 workers, a run killed and resumed, a run whose workers die, and a
Dask run must give the same probes.csv byte for byte, and the same trials.csv
apart from its timing column. Bad input is checked case by case: exit 2, one
line naming the field, nothing written. Faults are injected through the
runner factory the command takes (`main(..., runner_factory=...)`).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drake_wbgrasp.experiments import analysis, cli, columns, records, runner
from drake_wbgrasp.experiments.simulation import TrialRunners
from drake_wbgrasp.scenario.schema import load_scenario

REPO = Path(__file__).resolve().parents[1]
REFERENCE_ARGS = ["palmar", "--trials", "3", "--probes", "3", "--switch-probe", "2",
                  "--seed", "0"]
JOBS = [("palmar", trial) for trial in range(3)]


# --- Helpers. ------------------------------------------------------------------------


def read_trials(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="", encoding="utf-8") as stream:
        reader = csv.DictReader(stream)
        return list(reader.fieldnames or []), list(reader)


def assert_same_results(out_dir: Path, reference: Path) -> None:
    """probes.csv byte-identical; trials.csv identical but for timing columns."""
    assert (out_dir / "probes.csv").read_bytes() == (reference / "probes.csv").read_bytes()
    header, rows = read_trials(out_dir / "trials.csv")
    reference_header, reference_rows = read_trials(reference / "trials.csv")
    assert header == reference_header

    def untimed(rows):
        return [{key: value for key, value in row.items()
                 if key not in columns.TIMING_COLUMNS} for row in rows]

    assert untimed(rows) == untimed(reference_rows)


def env_with_repo() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    return env


def start_command(args: list[str], stderr_path: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "drake_wbgrasp.experiments", *args],
        cwd=REPO, env=env_with_repo(), stdout=subprocess.DEVNULL,
        stderr=open(stderr_path, "w"))


def wait_for_records(process: subprocess.Popen, out_dir: Path, count: int,
                     timeout: float = 180.0) -> None:
    """Waits until `count` trials are in the run's record."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(list((out_dir / records.RECORD_DIR).glob("palmar-*.json"))) >= count:
            return
        if process.poll() is not None:
            pytest.fail(f"the run ended (status {process.returncode}) before "
                        f"{count} trials were recorded")
        time.sleep(0.05)
    process.kill()
    pytest.fail("timed out waiting for trials to be recorded")


def children_of(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(child) for child in path.read_text().split()] if path.exists() else []


def assert_files_whole(out_dir: Path) -> int:
    """The CSV files of an interrupted run parse, and every trial in them is
    whole; returns how many trials they hold."""
    header, trial_rows = read_trials(out_dir / "trials.csv")
    assert header[:4] == list(columns.TRIAL_LEADING_COLUMNS)
    probe_rows = analysis.read_csv(out_dir / "probes.csv")
    with open(out_dir / "probes.csv", newline="") as stream:
        assert tuple(next(csv.reader(stream))) == columns.PROBE_COLUMNS
    for row in trial_rows:
        assert None not in row.values() and row["status"] == "ok", row
    in_trials = {analysis.trial_key(row) for row in trial_rows}
    for key in in_trials:
        probes = [int(row["probe"]) for row in probe_rows if analysis.trial_key(row) == key]
        assert probes == [1, 2, 3]
    assert {analysis.trial_key(row) for row in probe_rows} == in_trials
    assert not [path for path in out_dir.iterdir() if ".tmp-" in path.name]
    return len(trial_rows)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted run, 1 worker, in this process."""
    out_dir = tmp_path_factory.mktemp("reference") / "out"
    assert cli.main([*REFERENCE_ARGS, "--workers", "1", "--out", str(out_dir)]) == 0
    return out_dir


class _NoTrials:
    """A checked runner whose trials must not run."""

    def __init__(self, runner):
        self.scenario = runner.scenario
        self.diagram = runner.diagram

    def run(self, experiment, trial):
        pytest.fail(f"a trial ran: {experiment} {trial}")


@dataclasses.dataclass(frozen=True)
class NoTrials(TrialRunners):
    """The real factory and checks; running a trial fails the test."""

    def __call__(self, scenario_yaml):
        return _NoTrials(super().__call__(scenario_yaml))


# --- Bad input: exit 2, one line, nothing written. ----------------------------------


BAD_MODEL = "<sdf version='1.7'><model name='x'><link name='a'/><oops></model></sdf>"
ONE_VF = ("opposition_spaces: [{name: palmar, virtual_fingers: "
          "[{name: a, regions: [palm_thumb_base]}]}]")
NO_VF = "opposition_spaces: [{name: palmar, virtual_fingers: []}]"
UNKNOWN_REGION = ("opposition_spaces: [{name: palmar, virtual_fingers: "
                  "[{name: a, regions: [palm_thumb_base]}, {name: b, regions: [nose]}]}]")
VF_UNKNOWN_REGION_IN_SECOND_SPACE = (
    "opposition_spaces: [{name: palmar, virtual_fingers: [{name: a, regions: "
    "[palm_thumb_base]}, {name: b, regions: [palm_finger_base]}]}, {name: thumb_fingers, "
    "virtual_fingers: [{name: thumb, regions: [thumb_tip]}, {name: fingers, regions: "
    "[index_distal]}]}]")

# (case, arguments, expected start of the line). "{tmp}" is a fresh folder;
# "{file:TEXT}" a scenario file there holding TEXT; "{model}" a model file that
# does not parse.
BAD_INPUT = [
    ("unknown key, text", ["--scenario-text", "colour: red"],
     "error: --scenario-text: colour: not a scenario key; allowed: seed,"),
    ("unknown nested key, text", ["--scenario-text", "plant_config: {time_stepp: 0.01}"],
     "error: --scenario-text: plant_config.time_stepp: not a key of plant_config"),
    ("unknown key, file", ["--scenario", "{file:cylinder: {colour: red}}"],
     "error: {tmp}/scenario.yaml: object.colour: not a key of object; allowed: radius"),
    ("wrong type, text", ["--scenario-text", "cylinder: {radius: abc}"],
     "error: object.radius: abc: a number (in --scenario-text)"),
    ("wrong type, file", ["--scenario", "{file:experiment: {trials: 1.5}}"],
     "error: experiment.trials: 1.5: a whole number (in {tmp}/scenario.yaml)"),
    ("wrong kind of document", ["--scenario-text", "[1, 2]"],
     "error: --scenario-text: [1, 2]: a mapping with keys seed,"),
    ("YAML does not parse, text", ["--scenario-text", "seed: [1"],
     "error: --scenario-text: seed: [1: valid YAML (it does not parse at line 1"),
    ("YAML does not parse, file", ["--scenario", "{file:seed: [1\n}"],
     "error: --scenario: {tmp}/scenario.yaml: valid YAML (it does not parse at line 2"),
    ("scenario file missing", ["--scenario", "{tmp}/none.yaml"],
     "error: --scenario: {tmp}/none.yaml: an existing scenario YAML file"),
    ("radius zero", ["--radius", "0"], "error: --radius: 0: must be a positive number"),
    ("radius negative", ["--radius", "-0.04"],
     "error: --radius: -0.04: must be a positive number"),
    ("radius not a number", ["--radius", "wide"], "error: --radius: wide: a number"),
    ("radius NaN", ["--radius", "nan"], "error: --radius: nan: must be a positive number"),
    ("radius zero, scenario", ["--scenario-text", "cylinder: {radius: 0}"],
     "error: object.radius: 0.0: must be a positive number"),
    ("length zero", ["--scenario-text", "cylinder: {length: 0}"],
     "error: object.length: 0.0: must be a positive number"),
    ("length negative", ["--scenario-text", "cylinder: {length: -0.3}"],
     "error: object.length: -0.3: must be a positive number"),
    ("length NaN", ["--scenario-text", "cylinder: {length: .nan}"],
     "error: object.length: nan: must be a positive number"),
    ("length not a number", ["--scenario-text", "cylinder: {length: long}"],
     "error: object.length: long: a number (in --scenario-text)"),
    ("time step zero", ["--scenario-text", "plant_config: {time_step: 0}"],
     "error: plant_config.time_step: 0.0: must be a positive number"),
    ("time step negative", ["--scenario-text", "plant_config: {time_step: -0.004}"],
     "error: plant_config.time_step: -0.004: must be a positive number"),
    ("time step not a number", ["--scenario-text", "plant_config: {time_step: fast}"],
     "error: plant_config.time_step: fast: a number (in --scenario-text)"),
    ("trials zero", ["--trials", "0"], "error: --trials: 0: must be an integer >= 1"),
    ("trials negative", ["--trials", "-3"], "error: --trials: -3: must be an integer >= 1"),
    ("trials not a number", ["--trials", "many"], "error: --trials: many: a whole number"),
    ("trials zero, scenario", ["--scenario-text", "experiment: {trials: 0}"],
     "error: experiment.trials: 0: must be an integer >= 1"),
    ("probes zero", ["--probes", "0"], "error: --probes: 0: must be an integer >= 1"),
    ("probes negative", ["--probes", "-1"], "error: --probes: -1: must be an integer >= 1"),
    ("probes not a number", ["--probes", "4.5"], "error: --probes: 4.5: a whole number"),
    ("probes not a number, scenario", ["--scenario-text", "experiment: {probes: x}"],
     "error: experiment.probes: x: a whole number (in --scenario-text)"),
    ("workers zero", ["--workers", "0"], "error: --workers: 0: a whole number >= 1"),
    ("workers negative", ["--workers", "-2"], "error: --workers: -2: a whole number >= 1"),
    ("workers not a number", ["--workers", "two"], "error: --workers: two: a whole number"),
    ("switch probe zero", ["--switch-probe", "0"], "error: --switch-probe: 0: must be in 1.."),
    ("switch probe above probes", ["--probes", "3", "--switch-probe", "4"],
     "error: --switch-probe: 4: must be in 1..3"),
    ("seed negative", ["--seed", "-1"], "error: --seed: -1: must be an integer >= 0"),
    ("scenario name unknown", ["--scenario-name", "huge"],
     "error: --scenario-name: huge: one of paper, smoke"),
    ("switch probe above probes, scenario",
     ["--scenario-text", "experiment: {probes: 3, switch_probe: 4}"],
     "error: experiment.switch_probe: 4: must be in 1..3"),
    ("unknown experiment", ["sideways"], "error: EXPERIMENT: sideways: one of palmar,"),
    ("opposition space region unknown", ["--scenario-text", UNKNOWN_REGION],
     "error: opposition_spaces[0].virtual_fingers[1].regions: nose: a tactile region, "
     "one of palm_thumb_base,"),
    ("virtual finger region unknown", ["--scenario-text", VF_UNKNOWN_REGION_IN_SECOND_SPACE],
     "error: opposition_spaces[1].virtual_fingers[0].regions: thumb_tip: a tactile region"),
    ("one virtual finger", ["--scenario-text", ONE_VF],
     "error: opposition_spaces[0].virtual_fingers: 1 virtual finger in 'palmar': at least 2"),
    ("no virtual finger", ["--scenario-text", NO_VF],
     "error: opposition_spaces[0].virtual_fingers: 0 virtual fingers in 'palmar': at least 2"),
    ("metric region unknown", ["--scenario-text", "metric_regions: [palm, nose]"],
     "error: metric_regions: palm: a tactile region"),
    ("penetration bound zero", ["--scenario-text", "max_penetration: 0"],
     "error: max_penetration: 0.0: must be a positive number"),
    ("model file missing", ["--scenario-text", "model_url: {tmp}/none.sdf"],
     "error: model_url: {tmp}/none.sdf: a model file that exists and parses"),
    ("model file does not parse", ["--scenario-text", "model_url: {model}"],
     "error: model_url: {tmp}/bad.sdf: a model file that exists and parses (Error parsing"),
    ("output path is a file", ["--out", "{tmp}/a_file"],
     "error: --out: {tmp}/a_file: a folder (this is an existing file)"),
    ("output path under a file", ["--out", "{tmp}/a_file/sub"],
     "error: --out: {tmp}/a_file/sub: a folder path ({tmp}/a_file is a file)"),
    ("output folder holds other files", ["--out", "{tmp}/notes"],
     "error: --out: {tmp}/notes: a new or empty folder"),
    ("--resume with --overwrite", ["--resume", "--overwrite"],
     "error: --overwrite: given with --resume: one or the other"),
    ("--dask with --workers", ["--dask", "tcp://127.0.0.1:9", "--workers", "2"],
     "error: --workers: 2: not used with --dask"),
]


def _expand(text: str, tmp: Path) -> str:
    if text.startswith("{file:"):
        (tmp / "scenario.yaml").write_text(text[len("{file:"):-1])
        return str(tmp / "scenario.yaml")
    return text.replace("{tmp}", str(tmp)).replace("{model}", str(tmp / "bad.sdf"))


def _snapshot(folder: Path) -> dict:
    return {str(path.relative_to(folder)): path.read_bytes() if path.is_file() else None
            for path in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("case, argv, expected", BAD_INPUT,
                         ids=[case for case, _, _ in BAD_INPUT])
def test_bad_input_is_one_line_exit_2_nothing_written(case, argv, expected, tmp_path,
                                                     capsys):
    (tmp_path / "bad.sdf").write_text(BAD_MODEL)
    (tmp_path / "a_file").write_text("keep")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "notes.txt").write_text("keep")
    argv = [_expand(arg, tmp_path) for arg in argv]
    before = _snapshot(tmp_path)
    out = [] if "--out" in argv else ["--out", str(tmp_path / "out")]
    # The switch probe is checked where proximal-distal runs.
    experiments = ([] if case == "unknown experiment"
                   else ["proximal-distal"] if "switch probe" in case else ["palmar"])
    status = cli.main([*experiments, *argv, *out], runner_factory=NoTrials())
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2 and len(lines) == 1, captured.err
    assert lines[0].startswith(expected.replace("{tmp}", str(tmp_path))), lines[0]
    assert captured.out == ""
    assert _snapshot(tmp_path) == before  # nothing written, nothing removed


def test_dask_address_without_a_scheduler(tmp_path):
    """An address where no scheduler listens is bad input, before anything is written."""
    with pytest.raises(runner.InputError) as info:
        runner.run(scenario=load_scenario(text="experiment: {trials: 1, probes: 1}"),
                   experiments=["palmar"], out_dir=tmp_path / "out",
                   dask="tcp://127.0.0.1:9", dask_timeout_s=0.5, runner_factory=NoTrials())
    assert info.value.line().startswith(
        "error: --dask: tcp://127.0.0.1:9: the address of a running Dask scheduler")
    assert not (tmp_path / "out").exists()


def test_bad_input_without_dask_installed(tmp_path, capsys, monkeypatch):
    """--dask without the dask extra says how to install it."""
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    status = cli.main(["palmar", "--dask", "tcp://127.0.0.1:9", "--out",
                       str(tmp_path / "out")])
    line = capsys.readouterr().err.strip()
    assert status == 2 and "pip install 'drake_wbgrasp[dask]'" in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.slow
def test_folder_of_another_run_is_refused_and_says_how(reference, tmp_path, capsys):
    """Another scenario, other experiments, or this run without --resume: refused,
    saying how to resume it, discard it, or choose another folder."""
    out_dir = tmp_path / "out"
    shutil.copytree(reference, out_dir)
    before = _snapshot(out_dir)
    cases = [
        ([*REFERENCE_ARGS, "--seed", "1"], "holds a run of another scenario"),
        ([*REFERENCE_ARGS, "--seed", "1", "--resume"], "holds a run of another scenario"),
        ([*REFERENCE_ARGS, "thumb-fingers", "--resume"], "holds a run of another scenario"),
        (REFERENCE_ARGS, "holds a finished run of this scenario (3 of 3 trials done): "
                         "finish it with --resume"),
    ]
    for argv, expected in cases:
        assert cli.main([*argv, "--out", str(out_dir)]) == 2
        line = capsys.readouterr().err.strip()
        assert "\n" not in line and line.startswith(f"error: --out: {out_dir}: "), line
        assert expected in line and "--out" in line and "--overwrite" in line, line
        if "another" in expected:  # The command that resumes the run in the folder.
            assert (f"python -m drake_wbgrasp.experiments palmar --scenario "
                    f"{out_dir}/scenario.yaml --out {out_dir} --resume") in line
    assert _snapshot(out_dir) == before


# --- Faults: recorded, left out, the others finish, exit non-zero. ----------------


class FaultyRunner:
    """The real runner for trial 0; trial 1 raises; trial 2 returns trial 0's
    result with a NaN net force."""

    def __init__(self, runner):
        self._runner = runner
        self._first = None
        self.scenario = runner.scenario
        self.diagram = runner.diagram

    def run(self, experiment, trial):
        if trial == 1:
            raise RuntimeError("injected fault")
        if self._first is None:
            self._first = self._runner.run(experiment, 0)
        if trial == 0:
            return self._first
        probes = [dict(probe) for probe in self._first.probes]
        probes[1]["net_force"] = math.nan
        return dataclasses.replace(self._first, trial=trial, probes=probes)


@dataclasses.dataclass(frozen=True)
class FaultyRunners(TrialRunners):
    """The real factory; its runners are FaultyRunner."""

    def __call__(self, scenario_yaml):
        return FaultyRunner(super().__call__(scenario_yaml))


@pytest.mark.slow
@pytest.mark.slow
def test_failing_trials_are_recorded_left_out_and_counted(tmp_path, capsys):
    out_dir = tmp_path / "out"
    status = cli.main([*REFERENCE_ARGS, "--workers", "1", "--out", str(out_dir)],
                      runner_factory=FaultyRunners())
    err = capsys.readouterr().err
    assert status == 1
    assert "error: 2 of 3 trials failed" in err and "injected fault" in err
    _, rows = read_trials(out_dir / "trials.csv")
    assert [(row["trial"], row["status"]) for row in rows] == [
        ("0", "ok"), ("1", "failed"), ("2", "failed")]
    assert rows[1]["message"] == "runner raised RuntimeError: injected fault"
    assert rows[2]["message"] == "nan in net_force at probe 2"
    probe_rows = analysis.read_csv(out_dir / "probes.csv")
    assert len(probe_rows) == 6  # trial 2's probes are kept, trial 1 had none
    # Only trial 0 reaches the claims, the figures and the summary.
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["experiments"]["palmar"]["per_probe"]["n_trials"] == [1, 1, 1]
    assert summary["experiments"]["palmar"]["trials_failed"] == 2
    report = (out_dir / "report.md").read_text()
    assert "2 of 3 trials failed" in report and "injected fault" in report


@pytest.mark.slow
@pytest.mark.slow
def test_physics_invariant_fails_trials_through_the_real_path(tmp_path, capsys):
    """A penetration bound no trial can keep: every trial fails its invariant in
    the simulation, with the reason and the measured penetration recorded."""
    out_dir = tmp_path / "out"
    status = cli.main(["palmar", "--trials", "2", "--probes", "2", "--switch-probe", "1",
                       "--scenario-text", "max_penetration: 1.0e-9", "--workers", "2",
                       "--out", str(out_dir)])
    err = capsys.readouterr().err
    assert status == 1 and "error: 2 of 2 trials failed" in err, err
    _, rows = read_trials(out_dir / "trials.csv")
    for row in rows:
        assert row["status"] == "failed" and row["message"].startswith("penetration "), row
        assert row["message"].endswith("mm > 0.00 mm")
        assert float(row["max_penetration_m"]) > 1e-9
    assert "| palmar | 0 | penetration" in (out_dir / "report.md").read_text()


# --- Workers that die. --------------------------------------------------------------


class _DyingRunner:
    """A runner that kills its process (SIGKILL) when given palmar trial 1: once
    if WBGRASP_TEST_DIE_ONCE names a marker file that does not exist yet, else
    every time."""

    def __init__(self, runner):
        self._runner = runner
        self.scenario = runner.scenario
        self.diagram = runner.diagram

    def run(self, experiment, trial):
        marker = os.environ.get("WBGRASP_TEST_DIE_ONCE")
        if (experiment, trial) == ("palmar", 1) and not (marker and Path(marker).exists()):
            if marker:
                Path(marker).write_text("died")
            os.kill(os.getpid(), signal.SIGKILL)
        return self._runner.run(experiment, trial)


@dataclasses.dataclass(frozen=True)
class DyingRunners(TrialRunners):
    """The real factory, its runners wrapped in _DyingRunner (picklable: the
    spawned workers import this module)."""

    def __call__(self, scenario_yaml):
        return _DyingRunner(super().__call__(scenario_yaml))


@pytest.mark.slow
@pytest.mark.slow
def test_a_killed_worker_is_replaced_and_its_trial_rerun(reference, tmp_path, capsys,
                                                         monkeypatch):
    monkeypatch.setenv("WBGRASP_TEST_DIE_ONCE", str(tmp_path / "died"))
    out_dir = tmp_path / "out"
    assert cli.main([*REFERENCE_ARGS, "--workers", "2", "--out", str(out_dir)],
                    runner_factory=DyingRunners()) == 0
    err = capsys.readouterr().err
    assert ("warning: a worker process died (exit code -9) running palmar trial 1; "
            "running it again") in err
    assert (tmp_path / "died").exists()
    assert_same_results(out_dir, reference)


@pytest.mark.slow
@pytest.mark.slow
def test_a_trial_that_keeps_killing_its_worker_is_lost_then_resumed(
        reference, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("WBGRASP_TEST_DIE_ONCE", raising=False)
    out_dir = tmp_path / "out"
    assert cli.main([*REFERENCE_ARGS, "--workers", "2", "--out", str(out_dir)],
                    runner_factory=DyingRunners()) == 1
    err = capsys.readouterr().err
    assert "recording it as lost" in err and "1 lost with their worker" in err
    _, rows = read_trials(out_dir / "trials.csv")
    assert [row["status"] for row in rows] == ["ok", "failed", "ok"]
    assert rows[1]["message"] == ("its worker process died (exit code -9) on each of 2 "
                                  "attempts; --resume runs it again")
    assert cli.main([*REFERENCE_ARGS, "--workers", "1", "--out", str(out_dir),
                     "--resume"]) == 0
    assert "resuming: 2 of 3 trials already done, 1 to run" in capsys.readouterr().err
    assert_same_results(out_dir, reference)


# --- Interruptions and --resume. ----------------------------------------------------


@pytest.mark.slow
@pytest.mark.slow
def test_killed_run_keeps_finished_trials_and_resume_matches(reference, tmp_path, capsys):
    """SIGKILL after a trial is recorded: the files are whole, and --resume
    finishes the run with the same files as an uninterrupted run."""
    out_dir = tmp_path / "out"
    process = start_command([*REFERENCE_ARGS, "--workers", "1", "--out", str(out_dir)],
                            tmp_path / "stderr.txt")
    wait_for_records(process, out_dir, 1)
    process.send_signal(signal.SIGKILL)
    process.wait(30)
    kept = len(list((out_dir / records.RECORD_DIR).glob("palmar-*.json")))
    assert 1 <= kept < 3
    assert assert_files_whole(out_dir) <= kept
    assert cli.main([*REFERENCE_ARGS, "--workers", "1", "--out", str(out_dir)]) == 2
    assert "finish it with --resume" in capsys.readouterr().err
    assert cli.main([*REFERENCE_ARGS, "--workers", "1", "--out", str(out_dir),
                     "--resume"]) == 0
    assert f"resuming: {kept} of 3 trials already done" in capsys.readouterr().err
    assert_same_results(out_dir, reference)
    assert sorted(path.name for path in (out_dir / records.RECORD_DIR).iterdir()) == sorted(
        [records.LOCK, records.MANIFEST, *(f"palmar-{trial:05d}.json" for trial in range(3))])


def test_a_signal_while_a_pool_waits_is_held_and_raised_where_no_lock_is_held():
    """A SIGTERM that comes while the pool's results are awaited does not raise
    inside concurrent.futures (it could leave a future's lock taken and the run
    hung); it is raised by check(), through the handler that was in place."""
    from drake_wbgrasp.experiments.executors import _HeldSignals

    def handler(signum, frame):
        raise runner.Interrupted(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        with _HeldSignals() as signals:
            signals.check()  # Nothing held: nothing happens.
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)  # Handlers run between bytecodes: it has run by now.
            with pytest.raises(runner.Interrupted) as raised:
                signals.check()
            assert raised.value.signum == signal.SIGTERM
        assert signal.getsignal(signal.SIGTERM) is handler  # restored
    finally:
        signal.signal(signal.SIGTERM, previous)


@pytest.mark.slow
@pytest.mark.slow
def test_sigterm_stops_workers_keeps_trials_and_resume_matches(reference, tmp_path, capsys):
    """SIGTERM with 2 workers: exit 143 with the command that resumes, no worker
    left running, finished trials kept; --resume gives the same files."""
    out_dir = tmp_path / "out"
    stderr_path = tmp_path / "stderr.txt"
    process = start_command([*REFERENCE_ARGS, "--workers", "2", "--out", str(out_dir)],
                            stderr_path)
    wait_for_records(process, out_dir, 1)
    workers = children_of(process.pid)
    process.send_signal(signal.SIGTERM)
    assert process.wait(60) == 128 + signal.SIGTERM
    err = stderr_path.read_text()
    assert "interrupted by SIGTERM: " in err and "trials finished, kept in" in err, err
    assert err.rstrip().endswith(
        f"--workers 2 --out {out_dir} --resume"), err
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{pid}").exists() for pid in workers):
        assert time.monotonic() < deadline, "a worker outlived the run"
        time.sleep(0.05)
    kept = assert_files_whole(out_dir)
    assert kept >= 1
    assert cli.main([*REFERENCE_ARGS, "--workers", "1", "--out", str(out_dir),
                     "--resume"]) == 0
    capsys.readouterr()
    assert_same_results(out_dir, reference)


@pytest.mark.slow
@pytest.mark.slow
def test_resume_of_a_finished_run_runs_nothing(reference, tmp_path, capsys):
    out_dir = tmp_path / "out"
    shutil.copytree(reference, out_dir)
    assert cli.main([*REFERENCE_ARGS, "--out", str(out_dir), "--resume"],
                    runner_factory=NoTrials()) == 0
    assert "resuming: 3 of 3 trials already done, 0 to run" in capsys.readouterr().err
    assert_same_results(out_dir, reference)
    assert (out_dir / "report.md").exists()


# --- Determinism. -----------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.slow
def test_two_workers_give_the_same_files_as_one(reference, tmp_path, capsys):
    out_dir = tmp_path / "out"
    assert cli.main([*REFERENCE_ARGS, "--workers", "2", "--out", str(out_dir)]) == 0
    capsys.readouterr()
    assert_same_results(out_dir, reference)
    # Timing lives in wall_s alone: every other column is equal (checked above)
    # and no other column of either file is a wall-clock time.
    header, _ = read_trials(out_dir / "trials.csv")
    assert [column for column in header if "wall" in column or column.endswith("_s")] == [
        "wall_s"]
    assert "sim_time" in columns.PROBE_COLUMNS  # simulated, hence deterministic


@pytest.mark.slow
@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_files(reference, tmp_path, capsys, monkeypatch):
    distributed = pytest.importorskip(
        "dask.distributed", reason="dask.distributed is not installed (the dask extra)")
    monkeypatch.setenv("PYTHONPATH", env_with_repo()["PYTHONPATH"])  # for the workers
    out_dir = tmp_path / "out"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        status = cli.main([*REFERENCE_ARGS, "--dask", cluster.scheduler_address,
                           "--out", str(out_dir)])
    capsys.readouterr()
    assert status == 0
    assert_same_results(out_dir, reference)


# --- Physical sanity, reported. ---------------------------------------------------


@pytest.mark.slow
@pytest.mark.slow
def test_each_trial_records_and_the_report_summarises_physics(reference):
    header, rows = read_trials(reference / "trials.csv")
    checks = ("max_penetration_m", "min_joint_limit_margin_rad", "untracked_contacts")
    assert set(checks) <= set(header)
    for row in rows:
        for check in checks:
            assert math.isfinite(float(row[check])), (check, row)
    report = (reference / "report.md").read_text()
    section = report.split("## Physics sanity", 1)[1].split("\n## ", 1)[0]
    for check in checks:
        line = next(line for line in section.splitlines() if line.startswith(f"| {check} |"))
        assert "| 3 |" in line  # all three trials report it
    assert "deepest robot-object penetration" in section
    assert "a trial fails above 0.003" in section
    assert "not a tactile region" in section
