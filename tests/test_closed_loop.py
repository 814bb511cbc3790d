"""Closed loop on fixed seeds: what the method guarantees on real trials, whatever grasp
it finds. Every trial run here also asserts the physics invariants and the line search's
bookkeeping (`guarantees`).

(Whether palmar lowers the net force, or thumb-fingers the moment, is what claims C1-C6
of the claims table measure on 40 trials; a test does not make it a pass condition.)
"""

import itertools

import numpy as np
import pytest
from guarantees import assert_physics, assert_search

from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial.runner import TrialRunner
from drake_wbgrasp.trial.starts import sample_initial_condition

pytestmark = pytest.mark.slow

# Trials 4 and 7 of seed 0 (palmar, 10 probes): besides new bests, each has probes within
# the palmar space's re-grasp noise of its best, which step on without a new best.
PALMAR_TRIALS = (4, 7)
# Trial 5 of seed 0, proximal-distal (10 palmar probes, then 6 thumb-fingers).
SWITCH_TRIAL = 5


@pytest.fixture(scope="module")
def palmar_trials():
    """(runner, {trial: result}) of 10 palmar probes from each of PALMAR_TRIALS."""
    runner = TrialRunner(load_scenario(text="experiment: {probes: 10, switch_probe: 10}"))
    return runner, {trial: runner.run("palmar", trial) for trial in PALMAR_TRIALS}


@pytest.fixture(scope="module")
def switch_trial():
    """(runner, result) of the proximal-distal trial SWITCH_TRIAL."""
    runner = TrialRunner(load_scenario(text="experiment: {probes: 16, switch_probe: 10}"))
    return runner, runner.run("proximal-distal", SWITCH_TRIAL)


def test_the_palmar_search_keeps_its_best_grasp(palmar_trials):
    """On every trial: physics sane; the best error is the least complete error so far,
    never rising and never above the first complete probe's; a new best restores the full
    step and a probe within the noise steps on from where it is (`guarantees`)."""
    runner, results = palmar_trials
    seen = {"new_best": 0, "step": 0}
    for trial, result in results.items():
        assert_physics(result, runner.scenario)
        rows = result.probes
        assert len(rows) == 10 and {r["opposition_space"] for r in rows} == {"palmar"}
        counts = assert_search(rows, runner.scenario)
        bests = [r["best_error"] for r in rows if r["best_probe"]]
        assert all(b <= a for a, b in itertools.pairwise(bests)), (trial, bests)
        first = next(r["error"] for r in rows if r["complete"])
        assert bests[-1] <= first, trial
        for key in seen:
            seen[key] += counts[key]
    # Both rules were exercised: new bests after the first probe, and steps without one.
    assert seen["new_best"] > len(PALMAR_TRIALS) and seen["step"] > seen["new_best"], seen


def test_the_switch_to_thumb_fingers_starts_a_new_search(switch_trial):
    """Physics sane; the first thumb-fingers probe is a new search's best, at full step,
    whatever the palmar search's best was (the spaces' errors are not comparable);
    each space's search keeps its best."""
    runner, result = switch_trial
    assert_physics(result, runner.scenario)
    rows = result.probes
    assert [r["opposition_space"] for r in rows] == ["palmar"] * 10 + ["thumb_fingers"] * 6
    assert_search(rows, runner.scenario)
    first = rows[10]
    assert first["complete"] == 1 and first["decision"] == "step"
    assert (first["best_probe"], first["step_scale"]) == (11, 1.0)
    assert first["best_error"] == first["error"]
    assert all(r["best_probe"] >= 11 for r in rows[10:])


def test_a_start_inside_the_object_is_raised_clear_and_others_are_untouched():
    """Seed 1's trial 26 samples a start whose thumb-side palm pad is 4 mm inside the
    cylinder: the palm is raised along its normal by the depth plus the margin and nothing
    intersects; seed 0's trial 0 starts clear and is not moved. The raise is recorded."""
    from drake_wbgrasp.trial import starts
    def start(seed, index):
        runner = TrialRunner(load_scenario(text=f"seed: {seed}"))
        grasp = runner.diagram("palmar")
        context = grasp.diagram.CreateDefaultContext()
        qa, raised = runner.start_configuration(
            grasp, sample_initial_condition(runner.scenario, index), context)
        scene_graph = grasp.scene.scene_graph
        query = scene_graph.get_query_output_port().Eval(
            scene_graph.GetMyContextFromRoot(context))
        depth = max((p.depth for p in query.ComputePointPairPenetration()), default=0.0)
        return qa, raised, depth, runner, grasp

    _, raised, depth, _, _ = start(1, 26)
    assert depth == 0.0
    assert 0.0035 + starts.START_MARGIN < raised < 0.0045 + 2 * starts.START_MARGIN
    # Its first probe (which failed the penetration bound at 3.98 mm, from the start) now
    # keeps it, and the trial records the raise.
    runner = TrialRunner(load_scenario(
        text="seed: 1\nexperiment: {trials: 27, probes: 1, switch_probe: 1}"))
    result = runner.run("palmar", 26)
    assert result.status == "ok", result.message
    assert result.physics["max_penetration_m"] < runner.scenario.max_penetration
    assert result.initial_condition["start_raise_m"] == pytest.approx(raised)

    qa, raised, depth, runner, grasp = start(0, 0)
    assert raised == 0.0 and depth == 0.0
    np.testing.assert_array_equal(
        qa, runner.start_configuration(grasp, sample_initial_condition(runner.scenario, 0),
                                       grasp.diagram.CreateDefaultContext())[0])
