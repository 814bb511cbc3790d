"""The real command end to end at small scale, in a subprocess, on the real
simulation: the newcomer's `--scenario-name smoke` on 2 workers (every
experiment, 2 trials x 4 probes, the switch at half the probes: the files,
their columns, every claim of the paper computed, held or not but not "not
run", a progress bar); and experiments that do not switch, without
--switch-probe. (How long the smoke run takes is the bench's to measure, not
a test's: `python -m drake_wbgrasp.bench --smoke`, docs/performance.md.)
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from drake_wbgrasp.experiments import analysis, columns, records
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial import outcome

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_command(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.run([sys.executable, "-m", "drake_wbgrasp.experiments", *args],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


def test_the_command_end_to_end(tmp_path):
    """`all --scenario-name smoke --workers 2`: exit 0, nothing on stdout, a progress
    bar on stderr that ends with every trial done, then the closing line; every file."""
    out_dir = tmp_path / "results"
    completed = run_command("all", "--scenario-name", "smoke", "--workers", "2",
                            "--out", str(out_dir))
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout == ""
    last = completed.stderr.strip().splitlines()[-1]
    assert last.startswith("6 trials in ") and "claims: C1=" in last, completed.stderr
    bar = [line for line in completed.stderr.replace("\r", "\n").splitlines()
           if line.startswith("trials:")]
    assert bar and "6/6" in bar[-1] and "100%" in bar[-1], completed.stderr

    assert {path.name for path in out_dir.iterdir()} == {*records.OUTPUT_FILES, records.RECORD_DIR}
    for name in ("fig3a.png", "fig3b.png", "fig4a.png", "fig4b.png", "compare.png"):
        data = (out_dir / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, name

    # probes.csv: its columns, 3 experiments x 2 trials x 4 probes, sorted, and
    # the opposition space of each probe as the experiment schedules it.
    with open(out_dir / "probes.csv", newline="") as stream:
        assert tuple(next(csv.reader(stream))) == columns.PROBE_COLUMNS
    probe_rows = analysis.read_csv(out_dir / "probes.csv")
    keys = [(EXPERIMENTS.index(row["experiment"]), int(row["trial"]),
             int(row["probe"])) for row in probe_rows]
    assert keys == [(e, t, p) for e in range(3) for t in range(2) for p in range(1, 5)]
    for row in probe_rows:
        expected = {"palmar": "palmar", "thumb-fingers": "thumb_fingers",
                    "proximal-distal": "palmar" if int(row["probe"]) <= 2
                    else "thumb_fingers"}[row["experiment"]]
        assert row["opposition_space"] == expected, row
        assert float(row["net_force"]) >= 0 and float(row["net_moment"]) >= 0
        assert 0 <= float(row["max_penetration"]) <= 0.003

    # trials.csv: leading columns, the random start, the physics checks, the
    # trial's outcome (drake_wbgrasp.trial.outcome), wall_s.
    with open(out_dir / "trials.csv", newline="") as stream:
        header = next(csv.reader(stream))
    assert header == [*columns.TRIAL_LEADING_COLUMNS, "yaw_deg", "tilt_x_deg", "tilt_y_deg",
                      "offset_along_m", "offset_across_m", "start_raise_m", "max_penetration_m",
                      "min_joint_limit_margin_rad", "untracked_contacts",
                      *outcome.OUTCOME_KEYS, "wall_s"]
    trial_rows = analysis.read_csv(out_dir / "trials.csv")
    assert [(row["experiment"], row["trial"], row["status"]) for row in trial_rows] == [
        (name, str(trial), "ok") for name in EXPERIMENTS for trial in range(2)]
    # A trial's start depends on (seed, trial) alone: the same in every experiment.
    starts = {row["trial"]: row["yaw_deg"] for row in trial_rows
              if row["experiment"] == "palmar"}
    assert all(row["yaw_deg"] == starts[row["trial"]] for row in trial_rows)

    # Every claim is computed from the run: held or not, with numbers.
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["scenario"] == {"seed": 0, "trials": 2, "probes": 4, "switch_probe": 2,
                                   "object": "cylinder, radius 4 cm, length 30 cm",
                                   "metric_regions": list(load_scenario().metric_regions)}
    assert summary["trials_total"] == 6 and summary["trials_failed"] == 0
    claims = summary["claims"]
    assert [claim["id"] for claim in claims] == ["C1", "C2", "C3", "C4", "C5", "C6"]
    for claim in claims:
        assert claim["holds"] in (True, False), claim
        assert "not run" not in claim["measured"] and any(
            ch.isdigit() for ch in claim["measured"]), claim
    assert [entry["key"] for entry in summary["physics"]] == [
        "max_penetration_m", "min_joint_limit_margin_rad", "untracked_contacts"]

    report = (out_dir / "report.md").read_text()
    for text in ("| claim | paper's words | paper reports | measured | holds |",
                 "## Physics sanity", "## Failed trials\n\nNone.", "(fig3b.png)",
                 "```yaml\nseed: 0\n"):
        assert text in report, text
    assert (out_dir / "scenario.yaml").read_text() in report


def test_experiments_that_do_not_switch_need_no_switch_probe(tmp_path):
    """`palmar thumb-fingers --probes 4` runs without --switch-probe (it defaults to
    half the probes, and only proximal-distal switches)."""
    out_dir = tmp_path / "results"
    completed = run_command("palmar", "thumb-fingers", "--trials", "1", "--probes", "4",
                            "--workers", "2", "--out", str(out_dir))
    assert completed.returncode == 0, completed.stderr
    trial_rows = analysis.read_csv(out_dir / "trials.csv")
    assert [(row["experiment"], row["status"]) for row in trial_rows] == [
        ("palmar", "ok"), ("thumb-fingers", "ok")]
    assert len(analysis.read_csv(out_dir / "probes.csv")) == 2 * 4
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["scenario"]["probes"] == 4 and summary["scenario"]["switch_probe"] == 2
