"""The analysis of a run's rows: the claims on hand-made rows whose answers are
known, the statistics, the physics summary; none of it needs drake."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest

from drake_wbgrasp.experiments import analysis, columns, report
from drake_wbgrasp.experiments.claims import CLAIMS, compute_claims, describe_claims
from drake_wbgrasp.trial.result import PHYSICS_KEYS

# --- Hand-made rows. -----------------------------------------------------------------


PALM_PADS = "palm_thumb_base;palm_finger_base"


def make_rows(experiment, forces, moments, contacts=None):
    """Probe rows as read from probes.csv (strings), one trial per list entry."""
    rows = []
    for trial, (force_row, moment_row) in enumerate(zip(forces, moments)):
        for k, (force, moment) in enumerate(zip(force_row, moment_row)):
            rows.append({
                "experiment": experiment, "trial": str(trial), "probe": str(k + 1),
                "opposition_space": "palmar", "net_force": repr(float(force)),
                "net_moment": repr(float(moment)), "n_contacts": "4",
                "contacts": (contacts or {}).get((trial, k + 1), PALM_PADS),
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
    contacts = {(5, PROBES): "palm_thumb_base;index_distal;ring_proximal"}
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
    claims = by_id(compute_claims(paper_like_rows(), probes=PROBES,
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
    assert claims["C4"]["example_final_contacts"] == "palm_thumb_base;index_distal;ring_proximal"
    assert claims["C5"]["holds_force"] and claims["C5"]["holds_moment"]
    assert claims["C5"]["moment_ratio"] == pytest.approx(0.25)
    assert claims["C6"]["success_share"]["proximal-distal"] == 1.0
    assert claims["C6"]["success_share"]["palmar"] == 0.0  # 0.04 is not < median 0.04
    for claim in claims.values():
        assert claim["statement"] and claim["paper"] and claim["rule"]
        assert any(ch.isdigit() for ch in claim["measured"])


def test_claims_fail_on_failing_rows():
    """Every claim fails on rows built against the paper."""
    claims = by_id(compute_claims(failing_rows(), probes=PROBES,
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
    claims = by_id(compute_claims(palmar_only, probes=PROBES, switch_probe=SWITCH))
    assert claims["C1"]["holds"] is True and claims["C2"]["holds"] is True
    for claim_id in ("C3", "C4", "C5", "C6"):
        assert claims[claim_id]["holds"] is None
        assert "not run" in claims[claim_id]["measured"]

    combined_only = [row for row in paper_like_rows()
                     if row["experiment"] == "proximal-distal"]
    claims = by_id(compute_claims(combined_only, probes=PROBES,
                                           switch_probe=SWITCH))
    assert claims["C5"]["holds_moment"] is True and claims["C5"]["holds"] is None
    flat = [row for row in failing_rows() if row["experiment"] == "proximal-distal"]
    claims = by_id(compute_claims(flat, probes=PROBES, switch_probe=SWITCH))
    assert claims["C5"]["holds"] is False  # (b) fails, so palmar's absence is moot


def test_claims_from_csv_match_claims_from_rows(tmp_path):
    """Rows read back from a CSV give the same claims; the switch probe is checked."""
    rows = paper_like_rows()
    path = tmp_path / "probes.csv"
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns.PROBE_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    dut = compute_claims(analysis.read_csv(path), probes=PROBES,
                                  switch_probe=SWITCH)
    assert dut == compute_claims(rows, probes=PROBES, switch_probe=SWITCH)
    with pytest.raises(ValueError, match="switch_probe"):
        compute_claims(rows, probes=PROBES, switch_probe=PROBES + 1)


def test_paired_t():
    """The paired t statistic matches a hand computation and its edge cases."""
    t_statistic, n = analysis.paired_t(np.array([1.0, 2.0, 3.0]), np.zeros(3))
    assert n == 3 and t_statistic == pytest.approx(2.0 / (1.0 / math.sqrt(3.0)))
    assert math.isnan(analysis.paired_t(np.array([1.0]), np.array([0.0]))[0])
    assert analysis.paired_t(np.ones(3), np.zeros(3))[0] == math.inf
    assert analysis.paired_t(np.ones(3), np.ones(3))[0] == 0.0


def test_physics_summary():
    """max_* keys take the maximum, min_* the minimum, counts are summed; the report
    describes every physics key the runner writes (`trial.result.PHYSICS_KEYS`)."""
    trial_rows = [
        {"experiment": "palmar", "trial": "0", "max_penetration_m": "0.001",
         "min_joint_limit_margin_rad": "0.2", "untracked_contacts": "1"},
        {"experiment": "palmar", "trial": "1", "max_penetration_m": "0.003",
         "min_joint_limit_margin_rad": "0.05", "untracked_contacts": "2"},
        {"experiment": "palmar", "trial": "2", "max_penetration_m": "",
         "min_joint_limit_margin_rad": "", "untracked_contacts": ""},
    ]
    assert tuple(report.PHYSICS_DESCRIPTIONS) == PHYSICS_KEYS
    dut = {entry["key"]: entry for entry in report.physics_summary(trial_rows, PHYSICS_KEYS)}
    assert dut["max_penetration_m"]["value"] == 0.003
    assert dut["max_penetration_m"]["worst_trial"] == "palmar/1"
    assert dut["min_joint_limit_margin_rad"]["value"] == 0.05
    assert dut["untracked_contacts"]["value"] == 3.0
    assert dut["untracked_contacts"]["n_trials"] == 2
    assert dut["untracked_contacts"]["n_nonzero"] == 2
    assert "penetration" in dut["max_penetration_m"]["description"]
    assert "not a tactile region" in dut["untracked_contacts"]["description"]


def test_the_registry_words_every_claim_and_is_what_runs():
    """C1..C6 in order, each with the paper's words, thresholds and a rule; the
    claims computed are the registry's, and its markdown lists them all."""
    assert list(CLAIMS) == ["C1", "C2", "C3", "C4", "C5", "C6"]
    computed = compute_claims(paper_like_rows(), probes=PROBES, switch_probe=SWITCH)
    table = describe_claims()
    for entry, claim in zip(CLAIMS.values(), computed, strict=True):
        assert entry.statement and entry.paper and entry.thresholds and entry.needs
        assert (claim["id"], claim["statement"], claim["paper"]) == (
            entry.id, entry.statement, entry.paper)
        assert claim["rule"] == entry.rule(PROBES, SWITCH)
        assert f"| {entry.id} | {entry.experiment} | {entry.statement} |" in table
        for name in entry.thresholds:
            assert name in table


@pytest.mark.slow
@pytest.mark.slow
def test_the_analysis_needs_no_drake():
    """The analysis modules and the compare command import without pydrake."""
    code = ("import sys; import drake_wbgrasp.experiments.compare, "
            "drake_wbgrasp.experiments.claims, drake_wbgrasp.experiments.report, "
            "drake_wbgrasp.experiments.figures, drake_wbgrasp.experiments.records; "
            "assert 'pydrake' not in sys.modules, sorted(m for m in sys.modules "
            "if m.startswith('pydrake'))[:3]")
    completed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
