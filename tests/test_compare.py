"""`python -m drake_wbgrasp.experiments.compare A B`: the largest differences per
column, and whether every claim's verdict agrees (exit 0, else 1; 2 bad input)."""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys

import pytest
import yaml
from test_experiments_command import ARGS, FakeRunners

from drake_wbgrasp.experiments import cli, compare
from drake_wbgrasp.experiments.columns import PROBE_COLUMNS


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A results folder of a fake run (no simulation)."""
    out_dir = tmp_path_factory.mktemp("compare") / "a"
    cli.main([*ARGS, "--workers", "1", "--out", str(out_dir)], runner_factory=FakeRunners())
    return out_dir


def _edit_csv(path, row_index, column, change):
    with open(path, newline="") as stream:
        rows = list(csv.DictReader(stream))
    rows[row_index][column] = change(rows[row_index][column])
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    return rows[row_index]


def test_a_folder_against_its_copy_is_identical(results, tmp_path, capsys):
    """Everything identical (timings aside), every verdict agrees: exit 0."""
    copy = tmp_path / "b"
    shutil.copytree(results, copy)
    summary = json.loads((copy / "summary.json").read_text())
    summary["wall_s"] += 100.0  # timings are not compared
    (copy / "summary.json").write_text(json.dumps(summary))
    _edit_csv(copy / "trials.csv", 0, "wall_s", lambda cell: str(float(cell) + 5))
    assert compare.main([str(results), str(copy)]) == 0
    out = capsys.readouterr().out
    counts = re.findall(r"^(\d+) of (\d+) columns identical$", out, re.MULTILINE)
    assert len(counts) == 3 and all(same == total for same, total in counts), counts
    # probes.csv: every column but the key
    probe_columns = str(len(PROBE_COLUMNS) - len(compare.TABLE_KEYS["probes.csv"]))
    assert counts[0] == (probe_columns, probe_columns)
    assert "Every claim's verdict agrees: yes" in out


def test_the_largest_differences_are_reported_with_where(results, tmp_path, capsys):
    """A cell changed in the last digits shows as the column's largest difference."""
    copy = tmp_path / "b"
    shutil.copytree(results, copy)
    row = _edit_csv(copy / "probes.csv", 7, "net_force",
                    lambda cell: "%.9g" % (float(cell) * (1 + 1e-7)))
    _edit_csv(copy / "probes.csv", 3, "contacts", lambda cell: cell + ";ring_distal")
    assert compare.main([str(results), str(copy)]) == 0
    out = capsys.readouterr().out
    where = f"{row['experiment']}/{row['trial']}/{row['probe']}"
    line = next(line for line in out.splitlines() if line.startswith("| net_force |"))
    cells = [cell.strip() for cell in line.split("|")[1:-1]]
    assert cells[1] == "1 of 50" and cells[3] == where and cells[5] == where
    assert float(cells[4]) == pytest.approx(1e-7, rel=0.05)
    assert "| contacts | 1 of 50 | (text) |" in out


def test_a_differing_verdict_exits_1(results, tmp_path, capsys):
    copy = tmp_path / "b"
    shutil.copytree(results, copy)
    summary = json.loads((copy / "summary.json").read_text())
    summary["claims"][0]["holds"] = not summary["claims"][0]["holds"]
    (copy / "summary.json").write_text(json.dumps(summary))
    assert compare.main([str(results), str(copy)]) == 1
    out = capsys.readouterr().out
    assert "| C1 |" in out and "| NO |" in out
    assert "claims[C1].holds" in out
    assert "Every claim's verdict agrees: no" in out


@pytest.mark.slow
@pytest.mark.slow
def test_a_missing_folder_is_bad_input(results, tmp_path):
    completed = subprocess.run(
        [sys.executable, "-m", "drake_wbgrasp.experiments.compare", str(results),
         str(tmp_path / "none")], capture_output=True, text=True)
    assert completed.returncode == 2
    assert completed.stderr.startswith(f"error: folder: {tmp_path / 'none'}: ")
    assert completed.stdout == ""


def test_a_compressed_probes_file_is_read_as_the_plain_one(results, tmp_path, capsys):
    """A folder keeping probes.csv as probes.csv.gz (as docs/results does)
    compares identical to its plain copy."""
    import gzip

    copy = tmp_path / "b"
    shutil.copytree(results, copy)
    plain = copy / "probes.csv"
    with open(plain, "rb") as source, gzip.open(copy / "probes.csv.gz", "wb") as target:
        target.write(source.read())
    plain.unlink()
    assert compare.main([str(results), str(copy)]) == 0
    out = capsys.readouterr().out
    counts = re.findall(r"^(\d+) of (\d+) columns identical$", out, re.MULTILINE)
    assert len(counts) == 3 and all(same == total for same, total in counts), counts


def test_the_committed_results_are_a_default_run_compare_can_check(tmp_path, capsys):
    """docs/results holds a default run's files (probes.csv compressed, no
    hold test): compare reads them, and against their own decompressed copy
    finds every column identical and every verdict agreeing."""
    import gzip
    from pathlib import Path

    committed = Path(__file__).resolve().parent.parent / "docs" / "results"
    summary = json.loads((committed / "summary.json").read_text())
    scenario = yaml.safe_load((committed / "scenario.yaml").read_text())
    assert scenario["hold_test"]["enabled"] is False and summary["world"] == "hydroelastic"
    assert summary["trials_total"] == 120 and summary["trials_failed"] == 0
    copy = tmp_path / "plain"
    copy.mkdir()
    for name in ("trials.csv", "summary.json"):
        shutil.copy(committed / name, copy / name)
    with gzip.open(committed / "probes.csv.gz", "rb") as source:
        (copy / "probes.csv").write_bytes(source.read())
    assert compare.main([str(committed), str(copy)]) == 0
    out = capsys.readouterr().out
    assert "only in A: 0, only in B: 0" in out
    assert "Every claim's verdict agrees: yes" in out
