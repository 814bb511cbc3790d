"""The real command end to end at small scale: `python -m drake_wbgrasp.experiments
all --trials 2 --probes 6 --switch-probe 3 --workers 2`, in a subprocess, on the
real simulation. Checks the files, their columns, and that every claim of the
paper is computed (held or not, but not "not run").
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

from drake_wbgrasp.experiments import analysis, cli

REPO = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_the_command_end_to_end(tmp_path):
    out_dir = tmp_path / "results"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    completed = subprocess.run(
        [sys.executable, "-m", "drake_wbgrasp.experiments", "all", "--trials", "2",
         "--probes", "6", "--switch-probe", "3", "--workers", "2", "--out", str(out_dir)],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout == ""
    last = completed.stderr.strip().splitlines()[-1]
    assert last.startswith("6 trials in ") and "claims: C1=" in last, completed.stderr

    assert {path.name for path in out_dir.iterdir()} == {*cli.OUTPUT_FILES, cli.RECORD_DIR}
    for name in ("fig3a.png", "fig3b.png", "fig4a.png", "fig4b.png", "compare.png"):
        data = (out_dir / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, name

    # probes.csv: its columns, 3 experiments x 2 trials x 6 probes, sorted, and
    # the opposition space of each probe as the experiment schedules it.
    with open(out_dir / "probes.csv", newline="") as stream:
        assert tuple(next(csv.reader(stream))) == analysis.PROBE_COLUMNS
    probe_rows = analysis.read_csv(out_dir / "probes.csv")
    keys = [(analysis.EXPERIMENTS.index(row["experiment"]), int(row["trial"]),
             int(row["probe"])) for row in probe_rows]
    assert keys == [(e, t, p) for e in range(3) for t in range(2) for p in range(1, 7)]
    for row in probe_rows:
        expected = {"palmar": "palmar", "thumb-fingers": "thumb_fingers",
                    "proximal-distal": "palmar" if int(row["probe"]) <= 3
                    else "thumb_fingers"}[row["experiment"]]
        assert row["opposition_space"] == expected, row
        assert float(row["net_force"]) >= 0 and float(row["net_moment"]) >= 0
        assert 0 <= float(row["max_penetration"]) <= 0.003

    # trials.csv: leading columns, the random start, the physics checks, wall_s.
    with open(out_dir / "trials.csv", newline="") as stream:
        header = next(csv.reader(stream))
    assert header == [*cli.TRIAL_LEADING_COLUMNS, "yaw_deg", "tilt_x_deg", "tilt_y_deg",
                      "offset_along_m", "offset_across_m", "start_raise_m", "max_penetration_m",
                      "min_joint_limit_margin_rad", "untracked_contacts", "wall_s"]
    trial_rows = analysis.read_csv(out_dir / "trials.csv")
    assert [(row["experiment"], row["trial"], row["status"]) for row in trial_rows] == [
        (name, str(trial), "ok") for name in analysis.EXPERIMENTS for trial in range(2)]
    # A trial's start depends on (seed, trial) alone: the same in every experiment.
    starts = {row["trial"]: row["yaw_deg"] for row in trial_rows
              if row["experiment"] == "palmar"}
    assert all(row["yaw_deg"] == starts[row["trial"]] for row in trial_rows)

    # Every claim is computed from the run: held or not, with numbers.
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["scenario"] == {"seed": 0, "trials": 2, "probes": 6, "switch_probe": 3,
                                   "cylinder_radius_m": 0.04}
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
