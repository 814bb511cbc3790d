"""`python -m drake_wbgrasp.sweep`: the grid (parsing, product, slugs) alone; a
2-point sweep end to end on the real simulation; bad input; resume (a deleted
and a half-done point) against the uninterrupted sweep; a different grid
refused; and, with a fake simulation, an interrupted sweep, failed trials and
the figure for many points."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import fakes
import numpy as np
import pytest

from drake_wbgrasp.experiments import analysis, records
from drake_wbgrasp.scenario.errors import InputError
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.sweep import cli, figure, grid, table

REPO = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TINY = ["palmar", "--trials", "1", "--probes", "2", "--workers", "1"]
STEP_GRID = ["--grid", "controller.step_size=0.125,0.25"]


def read_rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as stream:
        return list(csv.DictReader(stream))


def untimed(path: Path) -> list[dict]:
    """sweep.csv's rows without the wall-time columns."""
    return [{key: value for key, value in row.items() if key not in table.TIMING_COLUMNS}
            for row in read_rows(path)]


def mtimes(folder: Path) -> dict:
    return {str(path.relative_to(folder)): path.stat().st_mtime_ns
            for path in sorted(folder.rglob("*"))}


def snapshot(folder: Path) -> dict:
    return {str(path.relative_to(folder)): (path.stat().st_mtime_ns, path.read_bytes())
            if path.is_file() else None for path in sorted(folder.rglob("*"))}


# --- The grid alone. -------------------------------------------------------------------


def test_values_split_at_top_level_commas_and_read_as_yaml():
    """Commas inside brackets and quotes do not split; each value is YAML."""
    assert grid.split_values("0.1,[0, 0, 1],'a,b',{x: 1, y: 2}") == [
        "0.1", "[0, 0, 1]", "'a,b'", "{x: 1, y: 2}"]
    axis = grid.parse_axis("cylinder.position=[0, 0, 0],[0, 0, 0.01]")
    assert axis.field == "cylinder.position"
    assert axis.values == ([0, 0, 0], [0, 0, 0.01])
    assert axis.texts == ("[0, 0, 0]", "[0, 0, 0.01]")
    axis = grid.parse_axis("controller.moment_length=null,0.05,1e-3, 2")
    assert axis.values == (None, 0.05, 0.001, 2)
    assert axis.texts == ("null", "0.05", "0.001", "2")
    axis = grid.parse_axis("model_url=package://drake_wbgrasp/sdf/hand_arm.sdf,/tmp/my hand.sdf")
    assert axis.values == ("package://drake_wbgrasp/sdf/hand_arm.sdf", "/tmp/my hand.sdf")


@pytest.mark.parametrize("option, field, value", [
    ("controller.step_size", "--grid", "controller.step_size"),
    ("=1,2", "--grid", "''"),
    ("controller..step_size=1", "--grid", "controller..step_size"),
    ("seed=0,,1", "--grid seed", "''"),
    ("cylinder.position=[0, 0", "--grid cylinder.position", "[0, 0"),
    ("seed=1,01", "--grid seed", "1"),
])
def test_a_malformed_option_names_its_field_and_value(option, field, value):
    """Each malformed --grid option is an InputError naming the field and value."""
    with pytest.raises(InputError) as info:
        grid.parse_axis(option)
    assert (info.value.field, info.value.value) == (field, value), str(info.value)


def test_the_product_first_axis_slowest_and_stable_folder_names():
    """Points: the Cartesian product, first --grid slowest; names from the values."""
    axes = [grid.parse_axis("controller.step_size=0.125,0.25"),
            grid.parse_axis("cylinder.radius=0.03,0.05"),
            grid.parse_axis("seed=0,1")]
    points = grid.grid_points(axes)
    assert [point.texts for point in points] == [
        (s, r, k) for s in ("0.125", "0.25") for r in ("0.03", "0.05") for k in ("0", "1")]
    assert [point.index for point in points] == list(range(8))
    assert points[0].folder == "000_step_size-0.125_radius-0.03_seed-0"
    assert points[7].folder == "007_step_size-0.25_radius-0.05_seed-1"
    assert [p.folder for p in grid.grid_points(axes)] == [p.folder for p in points]
    assert points[5].layer().tree() == {"controller": {"step_size": 0.25},
                                        "cylinder": {"radius": 0.03}, "seed": 1}
    assert points[5].label() == "controller.step_size=0.25, cylinder.radius=0.03, seed=1"


def test_slugs_of_paths_lists_and_long_values():
    """A path gives its last name; a list its numbers; a slug stays short."""
    paths = grid.grid_points([grid.parse_axis("model_url=/a/b/hand_v2.sdf,package://x/y.sdf")])
    assert [p.folder for p in paths] == ["000_model_url-hand_v2.sdf", "001_model_url-y.sdf"]
    lists = grid.grid_points([grid.parse_axis("cylinder.position=[0, 0, 0.01]")])
    assert lists[0].folder == "000_position-0-0-0.01"
    long = grid.grid_points([grid.parse_axis("metric_regions=[" + ", ".join(
        f"region_{i}" for i in range(20)) + "]"), grid.parse_axis("seed=0")])
    assert len(long[0].folder) <= len("000_") + grid.SLUG_CHARS
    wide = grid.grid_points([grid.parse_axis("seed=" + ",".join(map(str, range(1001))))])
    assert wide[0].folder == "0000_seed-0" and wide[-1].folder == "1000_seed-1000"


def test_fields_given_twice_or_nested_are_refused():
    """Two --grid options may not set the same field, or one inside the other."""
    for options in (["seed=0", "seed=1"], ["controller={step_size: 1}",
                                           "controller.step_size=0.5"]):
        with pytest.raises(InputError):
            grid.grid_points([grid.parse_axis(option) for option in options])
    with pytest.raises(InputError, match="at least one"):
        grid.grid_points([])


# --- The real sweep, end to end. -------------------------------------------------------


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> Path:
    """A 2-point palmar sweep (1 trial x 2 probes), run as the command."""
    out_dir = tmp_path_factory.mktemp("sweep") / "out"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    completed = subprocess.run(
        [sys.executable, "-m", "drake_wbgrasp.sweep", *TINY, *STEP_GRID,
         "--out", str(out_dir)], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert completed.stderr.strip().splitlines()[-1].startswith("2 points in ")
    return out_dir


@pytest.mark.slow
def test_a_two_point_grid_end_to_end(swept):
    """sweep.csv has a row per point with its value, verdicts, complete share,
    physics; each point folder is a results folder of its own scenario."""
    rows = read_rows(swept / "sweep.csv")
    assert [row["controller.step_size"] for row in rows] == ["0.125", "0.25"]
    assert [row["point"] for row in rows] == ["0", "1"]
    assert list(rows[0]) == table.sweep_columns(["controller.step_size"])
    for row in rows:
        assert row["C1_verdict"] in ("holds", "fails") and row["C2_verdict"] in (
            "holds", "fails")
        assert all(row[f"C{i}_verdict"] == "n/a" for i in range(3, 7))  # palmar only
        assert 0.0 <= float(row["C1_fraction"]) <= 1.0
        assert 0.0 <= float(row["complete_palmar"]) <= 1.0
        assert row["complete_thumb-fingers"] == "" and row["complete_proximal-distal"] == ""
        assert (row["trials"], row["trials_failed"]) == ("1", "0")
        assert 0.0 < float(row["max_penetration_m"]) <= 0.003
        assert float(row["wall_s"]) > 0.0
        point_dir = swept / "points" / row["folder"]
        probes = analysis.read_csv(point_dir / "probes.csv")
        assert len(probes) == 1 * 2 and {p["experiment"] for p in probes} == {"palmar"}
        assert [t["status"] for t in analysis.read_csv(point_dir / "trials.csv")] == ["ok"]
        scenario = load_scenario(filename=str(point_dir / "scenario.yaml"))
        assert scenario.controller.step_size == float(row["controller.step_size"])
        assert scenario.experiment.probes == 2
        summary = json.loads((point_dir / "summary.json").read_text())
        verdict = {True: "holds", False: "fails"}[summary["claims"][0]["holds"]]
        assert row["C1_verdict"] == verdict
    assert [p.name for p in sorted((swept / "points").iterdir())] == [
        "000_step_size-0.125", "001_step_size-0.25"]
    data = json.loads((swept / "sweep.json").read_text())
    assert data["grid"][0]["field"] == "controller.step_size"
    assert data["grid"][0]["values"] == [0.125, 0.25]
    assert (data["points_total"], data["points_done"]) == (2, 2)
    assert data["points"][1]["controller.step_size"] == 0.25
    assert (swept / "sweep.png").read_bytes().startswith(PNG_MAGIC)


@pytest.mark.slow
@pytest.mark.parametrize("how", ["deleted", "half-done"])
def test_resume_keeps_the_complete_point_and_matches(swept, tmp_path, capsys, how):
    """A sweep whose second point was lost (or half done) and whose sweep.csv is
    gone: --resume leaves the first point's files alone and gives the same
    sweep.csv as the uninterrupted sweep, but for the wall times."""
    out_dir = tmp_path / "out"
    shutil.copytree(swept, out_dir)
    second = out_dir / "points" / "001_step_size-0.25"
    if how == "deleted":
        shutil.rmtree(second)
    else:  # Its trial's record and the analysis gone: the run's resume reruns it.
        (second / records.RECORD_DIR / "palmar-00000.json").unlink()
        (second / "summary.json").unlink()
    (out_dir / "sweep.csv").unlink()
    first = out_dir / "points" / "000_step_size-0.125"
    before = mtimes(first)
    status = cli.main([*TINY, *STEP_GRID, "--out", str(out_dir), "--resume"])
    assert status == 0, capsys.readouterr().err
    assert "resuming: 1 of 2 points already done, 1 to run" in capsys.readouterr().err
    assert mtimes(first) == before
    assert untimed(out_dir / "sweep.csv") == untimed(swept / "sweep.csv")
    assert analysis.read_csv(second / "probes.csv") == analysis.read_csv(
        swept / "points" / second.name / "probes.csv")


@pytest.mark.slow
@pytest.mark.parametrize("argv, words", [
    ([*STEP_GRID[:1], "controller.step_size=0.125,0.5", "--resume"],
     "holds a sweep of another grid"),
    ([*STEP_GRID, "--seed", "1", "--resume"], "holds a sweep of another grid"),
    ([*STEP_GRID], "holds a finished sweep of this grid (2 of 2 points done): finish it "
                   "with --resume"),
])
def test_another_grid_or_no_resume_is_refused(swept, tmp_path, capsys, argv, words):
    """--resume with a different grid (or base), or a sweep's folder without
    --resume: one line saying how, exit 2, nothing touched."""
    out_dir = tmp_path / "out"
    shutil.copytree(swept, out_dir)
    before = snapshot(out_dir)
    status = cli.main([*TINY, *argv, "--out", str(out_dir)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"error: --out: {out_dir}: ") and words in lines[0]
    if "another grid" in words:  # It says how to resume the sweep the folder holds.
        assert "controller.step_size=0.125,0.25" in lines[0] and "--resume`" in lines[0]
    assert snapshot(out_dir) == before


# --- Bad input. ------------------------------------------------------------------------


@pytest.mark.parametrize("option, start", [
    ("controller.stepsize=0.1,0.2", "error: --grid controller.stepsize: 0.1: not a key of "
                                    "controller; allowed: period, "),
    ("controller.step_size=0.1,abc", "error: --grid controller.step_size: abc: a number"),
    ("object.radius=0.04,-0.01", "error: --grid object.radius: -0.01: must be a "
                                   "positive number (at grid point 1: "),
    ("object.position=[0, 0]", "error: --grid object.position: [0.0, 0.0]: must be 3 "
                                 "numbers"),
    ("model_url={tmp}/no_such_model.sdf", "error: --grid model_url: {tmp}/no_such_model.sdf:"
                                          " a model file that exists and parses"),
    ("controller.step_size=", "error: --grid controller.step_size: '': a YAML value"),
])
def test_a_bad_field_or_value_is_one_line_exit_2_nothing_written(tmp_path, capsys, option,
                                                                  start):
    """A bad grid field or value: exit 2, one line naming it, nothing written."""
    out_dir = tmp_path / "out"
    option, start = option.replace("{tmp}", str(tmp_path)), start.replace("{tmp}",
                                                                          str(tmp_path))
    status = cli.main([*TINY, "--grid", "seed=0,1", "--grid", option, "--out", str(out_dir)])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2 and len(lines) == 1, captured.err
    assert lines[0].startswith(start), lines[0]
    assert not out_dir.exists() and captured.out == ""


# --- With a fake simulation. -----------------------------------------------------------


class FakeRunner:
    """Deterministic in the scenario and the trial; Ctrl-C after `stop_after` trials in
    all; the jobs in `fail` fail. Its rows and physics are the real ones' fields
    (`fakes`), each probe in the space the real schedule gives it."""

    def __init__(self, scenario, calls: list, stop_after, fail):
        self.scenario, self._calls = scenario, calls
        self._stop_after, self._fail = stop_after, fail

    def run(self, experiment, trial):
        if self._stop_after is not None and len(self._calls) >= self._stop_after:
            raise KeyboardInterrupt
        self._calls.append((experiment, trial))
        step = self.scenario.controller.step_size
        rng = np.random.default_rng([self.scenario.seed, int(1000 * step),
                                     EXPERIMENTS.index(experiment), trial])
        rows = []
        for probe in range(1, self.scenario.experiment.probes + 1):
            space = fakes.space_of_probe(self.scenario, experiment, probe)
            complete = rng.random() < 0.8
            contacts, missing = fakes.touching(space, rng, complete=complete)
            # An incomplete probe holds (no step), as with no best grasp to go back to.
            rows.append(fakes.probe_row(
                probe, space.name, contacts=contacts, missing=missing,
                net_force=2.0 * step * math.exp(-probe / 3) + rng.random(),
                net_moment=0.1 * rng.random(), complete=int(complete),
                decision="step" if complete else "hold",
                step_length=step if complete else 0.0, sim_time=0.1 * probe))
        failed = (experiment, trial) in self._fail
        return fakes.result(self.scenario, experiment, trial, rows,
                            status="failed" if failed else "ok",
                            message="it diverged" if failed else "",
                            max_penetration_m=0.002 * rng.random(),
                            min_joint_limit_margin_rad=0.1 * rng.random())


class FakeRunners:
    """A runner factory of FakeRunner, with no simulation check."""

    def __init__(self, stop_after=None, fail=()):
        self.calls, self.stop_after, self.fail = [], stop_after, set(fail)

    def __call__(self, scenario_yaml):
        return FakeRunner(load_scenario(text=scenario_yaml, experiments=()), self.calls,
                          self.stop_after, self.fail)

    def check(self, scenario, experiments):
        return None


FAKE = ["all", "--trials", "2", "--probes", "4", "--workers", "1",
        "--grid", "controller.step_size=0.25,0.5"]


def test_an_interrupted_sweep_resumes_to_the_same_table(tmp_path, capsys):
    """Ctrl-C in the second point: exit 130, the first point's row kept, a
    resume command shown; --resume runs only the trials not done and gives the
    uninterrupted sweep's sweep.csv."""
    reference, out_dir = tmp_path / "reference", tmp_path / "out"
    assert cli.main([*FAKE, "--out", str(reference)], runner_factory=FakeRunners()) == 0
    interrupted = FakeRunners(stop_after=6 + 2)
    assert cli.main([*FAKE, "--out", str(out_dir)], runner_factory=interrupted) == 130
    err = capsys.readouterr().err
    assert "sweep interrupted by SIGINT: 1 of 2 points complete" in err
    assert "--resume" in err.strip().splitlines()[-1]
    assert [row["point"] for row in read_rows(out_dir / "sweep.csv")] == ["0"]
    resumed = FakeRunners()
    assert cli.main([*FAKE, "--out", str(out_dir), "--resume"], runner_factory=resumed) == 0
    assert len(resumed.calls) == 2 * 6 - 8  # only the trials not done
    assert untimed(out_dir / "sweep.csv") == untimed(reference / "sweep.csv")
    rows = read_rows(out_dir / "sweep.csv")
    assert all(row[f"C{i}_verdict"] in ("holds", "fails") for row in rows for i in range(1, 7))
    assert all(0.0 <= float(row[f"complete_{name}"]) <= 1.0
               for row in rows for name in EXPERIMENTS)


def test_failed_trials_are_counted_and_exit_1(tmp_path, capsys):
    """A failed trial: the sweep completes, counts it in its point's row, exits 1."""
    fake = FakeRunners(fail={("thumb-fingers", 1)})
    out_dir = tmp_path / "out"
    assert cli.main([*FAKE, "--out", str(out_dir)], runner_factory=fake) == 1
    assert [row["trials_failed"] for row in read_rows(out_dir / "sweep.csv")] == ["1"] * 2
    assert "2 trials failed" in capsys.readouterr().err.strip().splitlines()[-1]


def test_the_figure_draws_fifty_points(tmp_path):
    """sweep.png for a 50-point grid (an axis labelled by index), a claim not tested."""
    points = grid.grid_points([grid.parse_axis("seed=" + ",".join(map(str, range(25)))),
                               grid.parse_axis("cylinder.radius=0.03,0.05")])
    rng = np.random.default_rng(0)
    rows = {}
    for point in points:
        row = {column: float(rng.random()) for column in table.sweep_columns([])}
        row.update({f"{claim}_verdict": bool(rng.random() < 0.5) for claim in table.CLAIM_IDS},
                   C6_verdict=None, trials_failed=int(rng.random() < 0.1))
        rows[point.index] = row
    path = tmp_path / "sweep.png"
    figure.write_figure(path, points=points, rows=rows, max_penetration_m=0.003)
    assert path.read_bytes().startswith(PNG_MAGIC) and path.stat().st_size > 20000
