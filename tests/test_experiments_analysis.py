"""Tests of `python -m drake_wbgrasp.experiments` apart from the simulation.

The claims are checked on hand-made rows whose answers are known; the command
line and the writing path run against a fake scenario and a fake TrialRunner
monkeypatched into drake_wbgrasp.experiments.cli, so no drake is needed.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import random
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from drake_wbgrasp.experiments import analysis, cli

EXPERIMENTS = analysis.EXPERIMENTS


# --- Hand-made rows. -----------------------------------------------------------------


def make_rows(experiment, forces, moments, contacts=None):
    """Probe rows as read from probes.csv (strings), one trial per list entry."""
    rows = []
    for trial, (force_row, moment_row) in enumerate(zip(forces, moments)):
        for k, (force, moment) in enumerate(zip(force_row, moment_row)):
            rows.append({
                "experiment": experiment, "trial": str(trial), "probe": str(k + 1),
                "opposition_space": "palmar", "net_force": repr(float(force)),
                "net_moment": repr(float(moment)), "n_contacts": "4",
                "contacts": (contacts or {}).get((trial, k + 1), "palm_thenar;palm_base"),
                "space_net_force": "", "space_net_moment": "", "error": "",
                "sim_time": "",
            })
    return rows


PROBES, SWITCH = 4, 2


def paper_like_rows():
    """Rows on which every claim holds (40 trials, 4 probes, switch after 2)."""
    palmar_force = [[3.0, 1.0, 1.0, 1.0]] * 39 + [[3.0, 2.0, 2.0, 2.0]]
    # Same mean at probes 1 and 2, trial-to-trial jitter: no reduction.
    palmar_moment = [[0.04 + 0.001 * (t % 3 - 1), 0.04 + 0.001 * ((t + 1) % 3 - 1),
                      0.04, 0.04] for t in range(40)]
    distal_force = [[3.0, 2.5, 2.2, 2.1] if t in (5, 7) else [3.0, 1.8, 1.2, 0.9]
                    for t in range(40)]
    distal_moment = [[0.04, 0.03, 0.02, 0.015]] * 40
    combined_force = [[3.0, 1.0, 0.95, 0.9]] * 40
    combined_moment = [[0.04, 0.04, 0.02, 0.01]] * 40
    contacts = {(5, PROBES): "palm_thenar;index_tip;ring_proximal"}
    return (make_rows("palmar", palmar_force, palmar_moment)
            + make_rows("thumb-fingers", distal_force, distal_moment, contacts)
            + make_rows("proximal-distal", combined_force, combined_moment))


def failing_rows():
    """Rows on which every claim fails."""
    palmar_force = [[3.0, 1.0, 1.0, 1.0]] * 38 + [[3.0, 2.0, 2.0, 2.0]] * 2
    # Moment halves in every trial, with jitter: a large, significant reduction.
    palmar_moment = [[0.04 + 0.001 * (t % 3), 0.02 + 0.001 * (t % 2), 0.02, 0.02]
                     for t in range(40)]
    distal_force = [[3.0, 2.5, 2.2, 2.1] if t == 3 else [3.0, 1.8, 1.2, 0.9]
                    for t in range(40)]
    distal_moment = [[0.04, 0.03, 0.02, 0.015]] * 40
    combined_force = [[3.0, 3.0, 3.0, 3.0]] * 40
    combined_moment = [[0.04, 0.04, 0.04, 0.04]] * 40
    return (make_rows("palmar", palmar_force, palmar_moment)
            + make_rows("thumb-fingers", distal_force, distal_moment)
            + make_rows("proximal-distal", combined_force, combined_moment))


def by_id(claims):
    return {claim["id"]: claim for claim in claims}


def test_claims_hold_on_paper_like_rows():
    """Every claim holds on rows built to match the paper, with the right numbers."""
    claims = by_id(analysis.compute_claims(paper_like_rows(), probes=PROBES,
                                           switch_probe=SWITCH))
    assert list(claims) == ["C1", "C2", "C3", "C4", "C5", "C6"]
    assert {claim_id: claim["holds"] for claim_id, claim in claims.items()} == dict.fromkeys(
        claims, True)
    assert claims["C1"]["n_below"] == 39 and claims["C1"]["fraction"] == 39 / 40
    assert claims["C1"]["not_below_trials"] == [39]
    assert abs(claims["C2"]["relative_reduction"]) < 0.01
    assert abs(claims["C2"]["paired_t"]) < 2.0
    assert claims["C3"]["ratio"] == pytest.approx(0.015 / 0.04)
    assert claims["C4"]["stuck_trials"] == [5, 7]
    assert claims["C4"]["example_final_contacts"] == "palm_thenar;index_tip;ring_proximal"
    assert claims["C5"]["holds_force"] and claims["C5"]["holds_moment"]
    assert claims["C5"]["moment_ratio"] == pytest.approx(0.25)
    assert claims["C6"]["success_share"]["proximal-distal"] == 1.0
    assert claims["C6"]["success_share"]["palmar"] == 0.0  # 0.04 is not < median 0.04
    for claim in claims.values():
        assert claim["statement"] and claim["paper"] and claim["rule"]
        assert any(ch.isdigit() for ch in claim["measured"])


def test_claims_fail_on_failing_rows():
    """Every claim fails on rows built against the paper."""
    claims = by_id(analysis.compute_claims(failing_rows(), probes=PROBES,
                                           switch_probe=SWITCH))
    assert {claim_id: claim["holds"] for claim_id, claim in claims.items()} == dict.fromkeys(
        claims, False)
    assert claims["C1"]["n_below"] == 38
    assert claims["C2"]["relative_reduction"] > 0.25 and claims["C2"]["paired_t"] > 2.0
    assert claims["C4"]["stuck_trials"] == [3]
    assert not claims["C5"]["holds_force"] and not claims["C5"]["holds_moment"]


def test_claims_of_experiments_not_run_are_none():
    """A claim whose experiment is absent is None; C5 without palmar is three-valued."""
    palmar_only = [row for row in paper_like_rows() if row["experiment"] == "palmar"]
    claims = by_id(analysis.compute_claims(palmar_only, probes=PROBES, switch_probe=SWITCH))
    assert claims["C1"]["holds"] is True and claims["C2"]["holds"] is True
    for claim_id in ("C3", "C4", "C5", "C6"):
        assert claims[claim_id]["holds"] is None
        assert "not run" in claims[claim_id]["measured"]

    combined_only = [row for row in paper_like_rows()
                     if row["experiment"] == "proximal-distal"]
    claims = by_id(analysis.compute_claims(combined_only, probes=PROBES,
                                           switch_probe=SWITCH))
    assert claims["C5"]["holds_moment"] is True and claims["C5"]["holds"] is None
    flat = [row for row in failing_rows() if row["experiment"] == "proximal-distal"]
    claims = by_id(analysis.compute_claims(flat, probes=PROBES, switch_probe=SWITCH))
    assert claims["C5"]["holds"] is False  # (b) fails, so palmar's absence is moot


def test_claims_from_csv_match_claims_from_rows(tmp_path):
    """Rows read back from a CSV give the same claims; the switch probe is checked."""
    rows = paper_like_rows()
    path = tmp_path / "probes.csv"
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=analysis.PROBE_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    dut = analysis.compute_claims(analysis.read_csv(path), probes=PROBES,
                                  switch_probe=SWITCH)
    assert dut == analysis.compute_claims(rows, probes=PROBES, switch_probe=SWITCH)
    with pytest.raises(ValueError, match="switch_probe"):
        analysis.compute_claims(rows, probes=PROBES, switch_probe=PROBES + 1)


def test_paired_t():
    """The paired t statistic matches a hand computation and its edge cases."""
    t_statistic, n = analysis.paired_t(np.array([1.0, 2.0, 3.0]), np.zeros(3))
    assert n == 3 and t_statistic == pytest.approx(2.0 / (1.0 / math.sqrt(3.0)))
    assert math.isnan(analysis.paired_t(np.array([1.0]), np.array([0.0]))[0])
    assert analysis.paired_t(np.ones(3), np.zeros(3))[0] == math.inf
    assert analysis.paired_t(np.ones(3), np.ones(3))[0] == 0.0


def test_physics_summary():
    """max_* keys take the maximum, min_* the minimum, counts are summed."""
    trial_rows = [
        {"experiment": "palmar", "trial": "0", "max_penetration_m": "0.001",
         "min_joint_limit_margin_rad": "0.2", "non_tactile_contacts": "1"},
        {"experiment": "palmar", "trial": "1", "max_penetration_m": "0.003",
         "min_joint_limit_margin_rad": "0.05", "non_tactile_contacts": "2"},
        {"experiment": "palmar", "trial": "2", "max_penetration_m": "",
         "min_joint_limit_margin_rad": "", "non_tactile_contacts": ""},
    ]
    dut = {entry["key"]: entry for entry in analysis.physics_summary(
        trial_rows, ["max_penetration_m", "min_joint_limit_margin_rad",
                     "non_tactile_contacts"])}
    assert dut["max_penetration_m"]["value"] == 0.003
    assert dut["max_penetration_m"]["worst_trial"] == "palmar/1"
    assert dut["min_joint_limit_margin_rad"]["value"] == 0.05
    assert dut["non_tactile_contacts"]["value"] == 3.0
    assert dut["non_tactile_contacts"]["n_trials"] == 2
    assert dut["non_tactile_contacts"]["n_nonzero"] == 2
    assert "penetration" in dut["max_penetration_m"]["description"]


# --- A fake scenario and a fake TrialRunner. ------------------------------------------


@dataclass(kw_only=True)
class FakeExperimentConfig:
    trials: int = 3
    probes: int = 6
    switch_probe: int = 3


@dataclass(kw_only=True)
class FakeCylinderConfig:
    radius: float = 0.04


@dataclass(kw_only=True)
class FakeScenario:
    seed: int = 0
    experiment: FakeExperimentConfig = field(default_factory=FakeExperimentConfig)
    cylinder: FakeCylinderConfig = field(default_factory=FakeCylinderConfig)


_FAKE_FIELDS = {"seed": ("seed",), "trials": ("experiment", "trials"),
                "probes": ("experiment", "probes"),
                "switch_probe": ("experiment", "switch_probe"),
                "radius": ("cylinder", "radius")}


def fake_scenario_to_yaml(scenario):
    return (f"seed: {scenario.seed}\ntrials: {scenario.experiment.trials}\n"
            f"probes: {scenario.experiment.probes}\n"
            f"switch_probe: {scenario.experiment.switch_probe}\n"
            f"radius: {scenario.cylinder.radius!r}\n")


def _fake_apply(scenario, text):
    for line in text.splitlines():
        if not line.strip():
            continue
        key, _, value = (part.strip() for part in line.partition(":"))
        if key not in _FAKE_FIELDS:
            raise ValueError(f"{key}: unknown key")
        try:
            parsed = float(value) if key == "radius" else int(value)
        except ValueError:
            raise ValueError(f"{'.'.join(_FAKE_FIELDS[key])}: {value!r}: a number") from None
        path = _FAKE_FIELDS[key]
        if len(path) == 1:
            scenario = dataclasses.replace(scenario, seed=parsed)
        else:
            inner = dataclasses.replace(getattr(scenario, path[0]), **{path[1]: parsed})
            scenario = dataclasses.replace(scenario, **{path[0]: inner})
    return scenario


def fake_load_scenario(*, filename=None, text=None):
    """Defaults, then the file, then the text; no range checks (the CLI's job)."""
    scenario = FakeScenario()
    if filename is not None:
        scenario = _fake_apply(scenario, Path(filename).read_text())
    if text is not None:
        scenario = _fake_apply(scenario, text)
    return scenario


@dataclass
class FakeTrialResult:
    experiment: str
    trial: int
    status: str
    message: str
    wall_s: float
    initial_condition: dict
    physics: dict
    probes: list


FAILED_JOB = ("thumb-fingers", 1)
FAILED_FORCE = 99.0  # only the failed trial has it: must not reach the figures


class FakeTrialRunner:
    """Deterministic in (seed, experiment, trial); thumb-fingers trial 1 fails."""

    instances = 0

    def __init__(self, scenario):
        FakeTrialRunner.instances += 1
        self.scenario = scenario

    def run(self, experiment, trial):
        rng = np.random.default_rng(
            [self.scenario.seed, EXPERIMENTS.index(experiment), trial])
        probes = self.scenario.experiment.probes
        switch = self.scenario.experiment.switch_probe
        rows = []
        for probe in range(1, probes + 1):
            force = 2.0 * math.exp(-probe / 2.0) + 0.3 * rng.random()
            moment = 0.05 * (0.4 if experiment != "palmar" and probe > switch else 1.0)
            rows.append({
                "probe": probe,
                "opposition_space": ("palmar" if experiment == "palmar" or (
                    experiment == "proximal-distal" and probe <= switch)
                    else "thumb-fingers"),
                "net_force": force, "net_moment": moment * (1 + 0.1 * rng.random()),
                "contacts": "palm_thenar;palm_base;thumb_tip", "n_contacts": 3,
                "space_net_force": force / 2, "space_net_moment": moment / 2,
                "error": force**2 + moment**2, "sim_time": 0.5 * probe,
            })
        status, message = "ok", ""
        if (experiment, trial) == FAILED_JOB:
            status, message = "failed", "simulation diverged at probe 3"
            rows = rows[:2]
            for row in rows:
                row["net_force"] = FAILED_FORCE
        return FakeTrialResult(
            experiment=experiment, trial=trial, status=status, message=message,
            wall_s=float(rng.random()),
            initial_condition={"yaw_deg": 360 * rng.random(),
                               "tilt_x_deg": 10 * rng.random(), "tilt_y_deg": 0.0},
            physics={"max_penetration_m": 0.001 * rng.random(),
                     "min_joint_limit_margin_rad": 0.1 + rng.random(),
                     "non_tactile_contacts": int(rng.integers(0, 3))},
            probes=rows)


@pytest.fixture
def fake_simulation(monkeypatch):
    """Replaces the scenario functions and the TrialRunner in cli."""
    FakeTrialRunner.instances = 0
    monkeypatch.setattr(cli, "_load_scenario", fake_load_scenario)
    monkeypatch.setattr(cli, "_scenario_to_yaml", fake_scenario_to_yaml)
    monkeypatch.setattr(
        cli, "_make_runner",
        lambda scenario_yaml: FakeTrialRunner(fake_load_scenario(text=scenario_yaml)))
    monkeypatch.setattr(cli, "_check_simulation", lambda scenario, experiments: None)
    return FakeTrialRunner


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
    (["--scenario-text", "probes: 4\nswitch_probe: 9"], "experiment.switch_probe"),
    (["--scenario", "no/such/file.yaml"], "--scenario"),
]


@pytest.mark.parametrize("argv, field_name", BAD_ARGUMENTS)
def test_bad_arguments_exit_2_with_one_line(argv, field_name, tmp_path, capsys,
                                           fake_simulation, monkeypatch):
    """Bad input: exit 2, one stderr line naming the field, nothing written."""
    monkeypatch.setattr(cli, "run", lambda **kwargs: pytest.fail("run was called"))
    out_dir = tmp_path / "out"
    status = cli.main([*argv, "--out", str(out_dir)])
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"error: {field_name}: "), lines[0]
    assert captured.out == ""
    assert not out_dir.exists()
    assert fake_simulation.instances == 0


def test_out_path_that_is_a_file_is_rejected(tmp_path, capsys, fake_simulation, monkeypatch):
    """--out naming an existing file, or a path under one, is bad input."""
    monkeypatch.setattr(cli, "run", lambda **kwargs: pytest.fail("run was called"))
    existing = tmp_path / "results"
    existing.write_text("keep me")
    for out in (existing, existing / "sub"):
        assert cli.main(["--out", str(out)]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: --out: ")
    assert existing.read_text() == "keep me"


def test_overrides_file_then_text_then_options(tmp_path, fake_simulation, monkeypatch):
    """The scenario file, then --scenario-text, then the options, in that order."""
    captured = {}
    monkeypatch.setattr(cli, "run", lambda **kwargs: captured.update(kwargs) or 0)
    scenario_file = tmp_path / "scenario.yaml"
    scenario_file.write_text("seed: 7\ntrials: 5\nprobes: 8\nradius: 0.05\n")
    status = cli.main(["thumb-fingers", "palmar", "palmar",
                       "--scenario", str(scenario_file),
                       "--scenario-text", "probes: 6\nradius: 0.06",
                       "--trials", "2", "--switch-probe", "4", "--radius", "0.03",
                       "--workers", "3", "--out", str(tmp_path / "out")])
    assert status == 0
    scenario = captured["scenario"]
    assert (scenario.seed, scenario.experiment.trials, scenario.experiment.probes,
            scenario.experiment.switch_probe, scenario.cylinder.radius) == (
                7, 2, 6, 4, 0.03)
    assert captured["experiments"] == ["palmar", "thumb-fingers"]
    assert captured["workers"] == 3
    assert captured["out_dir"] == tmp_path / "out"

    assert cli.main(["--out", str(tmp_path / "out")]) == 0
    assert captured["experiments"] == list(EXPERIMENTS)
    assert captured["workers"] >= 1


# --- The writing path. -------------------------------------------------------------------


PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ARGS = ["--trials", "3", "--probes", "6", "--switch-probe", "3", "--seed", "11"]


def test_run_writes_every_output(tmp_path, capsys, fake_simulation, monkeypatch):
    """All files with their columns; a failed trial is recorded, left out, and fails."""
    seen_by_figures = []
    real_write_figures = analysis.write_figures

    def spy_write_figures(rows, **kwargs):
        rows = list(rows)
        seen_by_figures.extend(rows)
        return real_write_figures(rows, **kwargs)

    monkeypatch.setattr(analysis, "write_figures", spy_write_figures)
    out_dir = tmp_path / "out"
    status = cli.main([*ARGS, "--workers", "1", "--out", str(out_dir)])
    err = capsys.readouterr().err
    assert status == 1
    assert "error: 1 of 9 trials failed" in err and "diverged" in err
    assert fake_simulation.instances == 1  # one runner, reused for every trial

    names = {path.name for path in out_dir.iterdir()}
    assert names == {*cli.OUTPUT_FILES, cli.RECORD_DIR}  # and no temporary files
    assert sorted(path.name for path in (out_dir / cli.RECORD_DIR).iterdir()) == sorted(
        [cli.LOCK, cli.MANIFEST] + [f"{e}-{t:05d}.json" for e in EXPERIMENTS for t in range(3)])
    for name in ("fig3a.png", "fig3b.png", "fig4a.png", "fig4b.png", "compare.png"):
        data = (out_dir / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, name

    probe_rows = analysis.read_csv(out_dir / "probes.csv")
    with open(out_dir / "probes.csv", newline="") as stream:
        assert tuple(next(csv.reader(stream))) == analysis.PROBE_COLUMNS
    assert len(probe_rows) == 8 * 6 + 2  # the failed trial's two probes are kept
    keys = [(EXPERIMENTS.index(row["experiment"]), int(row["trial"]), int(row["probe"]))
            for row in probe_rows]
    assert keys == sorted(keys)

    with open(out_dir / "trials.csv", newline="") as stream:
        header = next(csv.reader(stream))
    assert header == ["experiment", "trial", "status", "message", "yaw_deg",
                      "tilt_x_deg", "tilt_y_deg", "max_penetration_m",
                      "min_joint_limit_margin_rad", "non_tactile_contacts", "wall_s"]
    trial_rows = analysis.read_csv(out_dir / "trials.csv")
    assert len(trial_rows) == 9
    failed = [row for row in trial_rows if row["status"] != "ok"]
    assert [(row["experiment"], row["trial"], row["status"]) for row in failed] == [
        ("thumb-fingers", "1", "failed")]
    assert failed[0]["message"] == "simulation diverged at probe 3"

    assert seen_by_figures and all(
        (row["experiment"], int(row["trial"])) != FAILED_JOB for row in seen_by_figures)

    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["trials_failed"] == 1
    assert summary["experiments"]["thumb-fingers"]["trials_ok"] == 2
    assert max(summary["experiments"]["thumb-fingers"]["per_probe"]["net_force_mean"]) < 3
    assert [claim["id"] for claim in summary["claims"]] == [
        "C1", "C2", "C3", "C4", "C5", "C6"]
    assert summary["scenario"] == {"seed": 11, "trials": 3, "probes": 6,
                                   "switch_probe": 3, "cylinder_radius_m": 0.04}

    report = (out_dir / "report.md").read_text()
    for text in ("| claim | paper's words | paper reports | measured | holds |",
                 "N·in", "simulation diverged at probe 3", "max_penetration_m",
                 "(fig3a.png)", "(compare.png)", "```yaml\nseed: 11\n"):
        assert text in report, text
    assert (out_dir / "scenario.yaml").read_text() == fake_scenario_to_yaml(
        fake_load_scenario(text="seed: 11\ntrials: 3\nprobes: 6\nswitch_probe: 3"))


def test_probes_csv_does_not_depend_on_arrival_order(tmp_path, fake_simulation,
                                                    monkeypatch, capsys):
    """probes.csv is byte-identical for workers=1 and a shuffled multi-worker order,
    and rows are on disk as soon as their trial finishes."""
    assert cli.main([*ARGS, "--workers", "1", "--out", str(tmp_path / "one")]) == 1
    shuffled_order = []

    def shuffled_pool(jobs, scenario_yaml, workers):
        assert workers == 4
        jobs = list(jobs)
        random.Random(3).shuffle(jobs)
        shuffled_order.extend(jobs)
        for done, result in enumerate(cli._iter_results_in_process(jobs, scenario_yaml)):
            on_disk = analysis.read_csv(tmp_path / "many" / "probes.csv")
            assert len({analysis.trial_key(row) for row in on_disk}) == done
            yield result

    monkeypatch.setattr(cli, "_iter_results_in_pool", shuffled_pool)
    assert cli.main([*ARGS, "--workers", "4", "--out", str(tmp_path / "many")]) == 1
    capsys.readouterr()
    assert shuffled_order != sorted(shuffled_order, key=lambda job: (
        EXPERIMENTS.index(job[0]), job[1]))
    one = (tmp_path / "one" / "probes.csv").read_bytes()
    assert one == (tmp_path / "many" / "probes.csv").read_bytes()
    assert b"99" in one  # the failed trial's probes are recorded
    for name in ("trials.csv", "summary.json"):
        assert (tmp_path / "many" / name).exists()


def test_run_one_experiment_skips_other_figures(tmp_path, fake_simulation, capsys):
    """Only the chosen experiment's figures; claims needing others are not run;
    a folder holding other files is refused, and --overwrite replaces only the
    command's own files."""
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "fig4a.png").write_bytes(b"stale")
    (out_dir / "notes.txt").write_text("not ours")
    scenario = fake_load_scenario(text="trials: 2\nprobes: 4\nswitch_probe: 2")
    with pytest.raises(cli.InputError, match="--overwrite"):
        cli.run(scenario=scenario, experiments=["palmar"], out_dir=out_dir, workers=1)
    assert sorted(path.name for path in out_dir.iterdir()) == ["fig4a.png", "notes.txt"]
    status = cli.run(scenario=scenario, experiments=["palmar"], out_dir=out_dir, workers=1,
                     progress=False, overwrite=True)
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
    assert cli._result_problem(result, 3) == ""
    assert cli._result_problem({**result, "probes": probes[:2]}, 3) == (
        "returned 2 probe rows numbered [1, 2], expected 1..3")
    bad = [dict(probe) for probe in probes]
    bad[2]["net_moment"] = math.inf
    assert cli._result_problem({**result, "probes": bad}, 3) == (
        "inf in net_moment at probe 3")
    assert cli._result_problem({**result, "physics": {"max_penetration_m": math.nan}}, 3) == (
        "nan in physics check max_penetration_m")


def test_resume_keeps_finished_trials_and_gives_the_same_files(tmp_path, fake_simulation,
                                                               monkeypatch, capsys):
    """A run stopped after 4 trials and resumed writes what one run writes,
    running only the trials that were not finished."""
    assert cli.main([*ARGS, "--workers", "1", "--out", str(tmp_path / "one")]) == 1
    real_run = FakeTrialRunner.run
    calls = []

    def stop_after_four(self, experiment, trial):
        if len(calls) == 4:
            raise KeyboardInterrupt
        calls.append((experiment, trial))
        return real_run(self, experiment, trial)

    monkeypatch.setattr(FakeTrialRunner, "run", stop_after_four)
    out_dir = tmp_path / "resumed"
    assert cli.main([*ARGS, "--workers", "1", "--out", str(out_dir)]) == 130
    assert "interrupted by SIGINT: 4 of 9 trials finished" in capsys.readouterr().err
    assert len(analysis.read_csv(out_dir / "trials.csv")) == 4
    monkeypatch.setattr(FakeTrialRunner, "run", lambda self, experiment, trial: (
        calls.append((experiment, trial)), real_run(self, experiment, trial))[1])
    assert cli.main([*ARGS, "--workers", "1", "--out", str(out_dir), "--resume"]) == 1
    assert len(calls) == 9  # 4 before, 5 after: none twice
    for name in ("probes.csv", "trials.csv"):
        assert (out_dir / name).read_bytes() == (tmp_path / "one" / name).read_bytes()
