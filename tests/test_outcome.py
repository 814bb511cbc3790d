"""A trial's outcome: the best and last grasp from the probe rows, the true
contacts on the object, and the quality of a final grasp that once ended the
whole process inside Qhull."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial import outcome

# The sensed contacts of a thumb-fingers final grasp (seed 0, trial 4, step
# size 0, 12 probes): every normal square to the cylinder's axis. Qhull's
# incremental mode ended the process on them (exit status 7) while the
# L-infinity epsilon grew its hull.
POSITIONS = [[-0.04366978514471993, 0.008883312974609339, 0.0387487734206548],
             [0.028318715465017345, 0.0007739950552972975, 0.03977460416635522],
             [-0.01973534458171762, 0.039645101890751336, 0.0028347740631685064],
             [0.10667131203518712, -0.03627430361819657, 0.016330268653143905],
             [0.055489280048358666, -0.0396807894878403, 0.004604473079207801],
             [0.04779786288036157, -0.03948269108926557, -0.005711894657677908],
             [0.024640983466144847, -0.039686837596822254, -0.001661382834665401],
             [0.013165933876242503, -0.0388203799759311, -0.008424123355750221]]
NORMALS = [[-4.770287797957486e-16, -0.2203398321192919, -0.9754231688767917],
           [-1.6755109891046e-16, -0.03216506076636931, -0.9994825705663385],
           [-4.0465648856390943e-16, -0.9981074054234883, -0.06149477407709151],
           [5.165339446803046e-16, 0.8854560256532102, -0.4647231720437678],
           [-2.5211878741976612e-15, 0.9959789528814806, -0.08958752936156596],
           [1.8363462272290137e-16, 0.9771995074693797, 0.21232315606546986],
           [-2.6507381053253543e-16, 0.9995661818656317, 0.02945247138294288],
           [-1.9175499147408333e-16, 0.9709418174260521, 0.23931566428755746]]


@pytest.mark.slow
def test_quality_of_a_grasp_that_crashed_qhull_runs_and_is_in_force_closure():
    """The grasp's quality is computed in a child process that exits normally,
    in force closure with 0 < eps_1 <= eps_inf (a crash would end the child,
    not the tests)."""
    code = (
        "import json, numpy as np\n"
        "from drake_wbgrasp.grasp import grasp_quality as q\n"
        f"r = q.quality_from_contacts(np.array({POSITIONS}), np.array({NORMALS}), mu=1.0,"
        " center=np.zeros(3), length=0.04)\n"
        "print(json.dumps(r))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, (done.returncode, done.stderr[-500:])
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["force_closure"]
    assert 0.0 < result["epsilon_l1"] <= result["epsilon_linf"]


def test_true_contacts_lie_on_the_cylinder_with_inward_normals():
    """Points near the side project onto it with the radial inward normal;
    a point beyond an end cap projects onto the cap with the axial normal."""
    scenario = load_scenario()
    c = scenario.object  # axis along the world's x (rpy 0, 90, 0), centre at the origin
    sensed = np.array([[0.05, 0.0, 0.045], [0.0, -0.041, 0.0], [0.16, 0.0, 0.01]])
    points, normals = outcome.true_contacts(scenario, sensed)
    np.testing.assert_allclose(np.hypot(points[:2, 1], points[:2, 2]), c.radius, atol=1e-12)
    np.testing.assert_allclose(normals[0], [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(normals[1], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(points[2, 0], c.length / 2, atol=1e-12)
    np.testing.assert_allclose(normals[2], [-1.0, 0.0, 0.0], atol=1e-12)


def test_search_outcome_reads_the_best_and_the_last_probe():
    """The best grasp is the row of the last row's best_probe; the last is the last row."""
    rows = [dict(probe=p, net_force=f, net_moment=m, error=e, best_probe=b)
            for p, f, m, e, b in [(1, 2.0, 0.10, 4.0, 1), (2, 1.5, 0.08, 2.3, 2),
                                  (3, 1.9, 0.09, 3.6, 2)]]
    result = outcome.search_outcome(rows)
    assert result["best_probe"] == 2
    assert (result["best_net_force"], result["best_error"]) == (1.5, 2.3)
    assert (result["last_net_force"], result["last_net_moment"]) == (1.9, 0.09)
    assert all(math.isnan(v) for v in outcome.search_outcome([]).values())


def test_quality_outcome_of_no_contacts_is_not_a_number():
    """A probe with no contact has no quality (NaN), not a made-up zero."""
    assert outcome.quality_outcome(load_scenario(), None) == pytest.approx(
        dict.fromkeys(outcome.OUTCOME_KEYS[7:], math.nan), nan_ok=True)


def test_a_hull_qhull_cannot_build_gives_nan_not_a_failed_trial(monkeypatch):
    """Where Qhull raises (a topology error on nearly degenerate wrenches, seen on a
    proximal-distal final grasp), the quality is NaN and no exception leaves the outcome."""
    from scipy.spatial import QhullError

    from drake_wbgrasp.controller.probe import ProbeSnapshot
    from drake_wbgrasp.grasp import grasp_quality

    def raises(*args, **kwargs):
        raise QhullError("QH6271 qhull topology error")

    monkeypatch.setattr(grasp_quality, "quality_from_contacts", raises)
    snapshot = ProbeSnapshot(probe=1, time=0.0, space_index=0, regions=("a", "b"),
                             positions=np.array(POSITIONS[:2]), normals=np.array(NORMALS[:2]),
                             forces=np.ones(2), displacements=np.zeros((2, 3)))
    result = outcome.quality_outcome(load_scenario(), snapshot)
    assert all(math.isnan(result[key]) for key in ("force_closure", "epsilon_l1",
                                                   "epsilon_linf_true"))
    assert math.isfinite(result["sensing_position_error_m"])


def _trial(experiment, force, slip, hold_status="ok", status="ok"):
    return {"experiment": experiment, "status": status, "hold_status": hold_status,
            "last_net_force": str(force), "last_net_moment": str(0.1 * force),
            "epsilon_l1": str(1.0 / force), "epsilon_linf": "nan",
            "max_hold_force_min_n": str(slip)}


def test_hold_predictors_rank_each_measure_against_the_least_slip_force():
    """Slip force falling with the net force: rho -1 for force and moment,
    +1 for eps L1 = 1 / force, pooled and per experiment; a failed trial, a
    failed hold test, an experiment that did not run and a NaN measure are
    left out."""
    from drake_wbgrasp.experiments.outcomes import POOLED, hold_predictors, predictor_lines

    rows = [_trial("palmar", 1.0, 30.0), _trial("thumb-fingers", 2.0, 20.0),
            _trial("palmar", 3.0, 10.0), _trial("palmar", 4.0, 5.0),
            _trial("palmar", 0.5, 1.0, hold_status="failed"),
            _trial("palmar", 0.5, 1.0, status="failed"),
            _trial("proximal-distal", 0.5, 1.0)]
    got = hold_predictors(rows, ["palmar", "thumb-fingers"])
    assert list(got) == [POOLED, "palmar", "thumb-fingers"]
    pooled = got[POOLED]
    assert pooled["last_net_force"] == {"rho": pytest.approx(-1.0), "n": 4}
    assert pooled["last_net_moment"]["rho"] == pytest.approx(-1.0)
    assert pooled["epsilon_l1"]["rho"] == pytest.approx(1.0)
    assert pooled["epsilon_linf"]["n"] == 0 and math.isnan(pooled["epsilon_linf"]["rho"])
    assert got["palmar"]["last_net_force"] == {"rho": pytest.approx(-1.0), "n": 3}
    # One thumb-fingers trial: too few for a rho.
    assert got["thumb-fingers"]["last_net_force"]["n"] == 1
    assert math.isnan(got["thumb-fingers"]["last_net_force"]["rho"])
    # The report's table: a row per measure, a column per group.
    lines = predictor_lines(got)
    assert "| final net force | -1 (4) | -1 (3) | n/a (1) |" in lines
    # A constant slip force gives no rho; no hold test, no table.
    flat = [_trial("palmar", f, 7.0) for f in (1.0, 2.0, 3.0)]
    assert math.isnan(hold_predictors(flat, ["palmar"])[POOLED]["last_net_force"]["rho"])
    assert hold_predictors(rows, []) == {} and predictor_lines({}) == []


def _probe(probe, force, contacts, trial=0):
    return {"experiment": "palmar", "trial": str(trial), "probe": str(probe),
            "net_force": str(force), "contacts": contacts, "complete": "1",
            "attempts": "0", "decision": "step", "step_length": "0.01",
            "moment_share": "0.1", "opposition_space": "palmar"}


def test_the_jump_splits_into_pairs_whose_touching_set_changed():
    """After probe 10, the pairs whose net-force regions in touch changed
    carry their share of the jump; a region outside the net force
    (palm_ulnar) changing does not count, unless no regions are given."""
    from drake_wbgrasp.experiments.outcomes import search_summary

    metric = ("pad_a", "pad_b", "tip")
    rows = [_probe(p, 1.0, "pad_a;pad_b") for p in range(1, 11)]
    rows += [_probe(11, 1.1, "pad_a;pad_b"),            # same set: 0.1
             _probe(12, 1.3, "pad_a;pad_b;palm_ulnar"),  # same net-force set: 0.2
             _probe(13, 0.3, "pad_a;pad_b;tip")]         # changed: 1.0
    got = search_summary(rows, "palmar", metric)
    assert got["net_force_jump_mean"] == pytest.approx(1.3 / 3)
    assert got["contact_set_changed_share"] == pytest.approx(1 / 3)
    assert got["jump_share_from_changed_sets"] == pytest.approx(1.0 / 1.3)
    assert got["jump_mean_same_set"] == pytest.approx(0.15)
    # Every region counts when the run names none.
    assert search_summary(rows, "palmar")["contact_set_changed_share"] == pytest.approx(2 / 3)


def test_the_search_table_renders_from_a_summary_read_back_from_json(tmp_path):
    """A run with no step (step size 0) has NaN medians, which summary.json
    stores as null: the table renders them as n/a, and no pairs give n/a."""
    import json

    from drake_wbgrasp.experiments.outcomes import search_lines, search_summary
    from drake_wbgrasp.experiments.report import write_summary

    rows = [{**_probe(p, 1.0, "pad_a;pad_b"), "step_length": "0"} for p in range(1, 4)]
    summary = {"search": {"palmar": search_summary(rows, "palmar", ("pad_a", "pad_b"))}}
    write_summary(tmp_path / "summary.json", summary)
    back = json.loads((tmp_path / "summary.json").read_text())
    assert back["search"]["palmar"]["step_length_median_m"] is None
    row = next(line for line in search_lines(back) if line.startswith("| palmar"))
    assert row.endswith("| n/a | n/a | n/a / n/a | n/a |"), row


def test_the_search_error_table_gives_first_best_last_and_the_reductions():
    """Per active space (proximal-distal's two stages apart), each trial's
    first, least and last complete error; the medians of the relative
    reductions; the share of trials whose error fell. An incomplete probe
    is left out."""
    from drake_wbgrasp.experiments.outcomes import error_lines, error_summary

    def row(trial, probe, space, error, complete="1"):
        return {"experiment": "proximal-distal", "trial": str(trial), "probe": str(probe),
                "opposition_space": space, "error": str(error), "complete": complete}

    rows = [row(0, 1, "palmar", 4.0), row(0, 2, "palmar", 2.0), row(0, 3, "palmar", 3.0),
            row(0, 4, "thumb_fingers", 1.0, complete="0"), row(0, 5, "thumb_fingers", 2.0),
            row(0, 6, "thumb_fingers", 1.5),
            row(1, 1, "palmar", 2.0), row(1, 2, "palmar", 2.5), row(1, 3, "palmar", 2.5),
            row(1, 4, "thumb_fingers", 1.0), row(1, 5, "thumb_fingers", 0.5),
            row(1, 6, "thumb_fingers", 0.25)]
    got = error_summary(rows, "proximal-distal")
    palmar, distal = got["palmar"], got["thumb_fingers"]
    assert palmar["trials"] == 2
    assert (palmar["error_first_median"], palmar["error_best_median"],
            palmar["error_last_median"]) == (3.0, 2.0, 2.75)
    # Trial 0: 4 -> 2 (0.5) and 4 -> 3 (0.25); trial 1: 2 -> 2 (0) and 2 -> 2.5 (-0.25).
    assert palmar["reduction_to_best_median"] == pytest.approx(0.25)
    assert palmar["reduction_to_last_median"] == pytest.approx(0.0)
    assert palmar["fell_share"] == 0.5
    # Trial 0's thumb-fingers stage starts at its first complete probe (2.0).
    assert distal["reduction_to_last_median"] == pytest.approx((0.25 + 0.75) / 2)
    assert distal["fell_share"] == 1.0
    lines = error_lines({"errors": {"proximal-distal": got}})
    assert any(line.startswith("| proximal-distal | thumb_fingers | 2 |") for line in lines)
