"""The line search across probes (search.judge_probe, search.remember), as pure functions.

docs/method.md, "Steps that converge": keep the best complete grasp; a new best restores
the full step; a rise above the space's re-grasp noise goes back to the best grasp with the
step halved (down to min_scale); a rise within the noise steps on from here; an incomplete
probe is a rise (or a hold when there is no best grasp); a new space starts a new search.
"""

import dataclasses

import pytest

from drake_wbgrasp.grasp.search import BestGrasp, Decision, SearchState, judge_probe, remember

NOISE, SHRINK, MIN_SCALE = 0.1, 0.5, 0.125


def judge(search, probe, error, *, complete=True, space_index=0, noise=NOISE,
          min_scale=MIN_SCALE):
    return judge_probe(search, probe=probe, error=error, complete=complete,
                       space_index=space_index, noise=noise, shrink=SHRINK,
                       min_scale=min_scale)


def searching(best_error=1.0, best_probe=3, scale=1.0, space_index=0, backtracks=0):
    return SearchState(best=BestGrasp(probe=best_probe, error=best_error,
                                      space_index=space_index),
                       scale=scale, space_index=space_index, backtracks=backtracks)


def test_the_first_complete_probe_is_the_best_and_steps():
    """With no best grasp yet, a complete probe becomes the best and steps at full size."""
    decision, dut = judge(SearchState(), 1, 2.5)
    assert decision is Decision.STEP
    assert dut.best == BestGrasp(probe=1, error=2.5, space_index=0)
    assert dut.scale == 1.0 and dut.space_index == 0 and dut.backtracks == 0


def test_a_new_best_is_kept_and_restores_the_full_step():
    """An error below the best's becomes the best and the step returns to full size."""
    decision, dut = judge(searching(best_error=1.0, scale=0.25, backtracks=2), 7, 0.9)
    assert decision is Decision.STEP
    assert (dut.best.probe, dut.best.error) == (7, 0.9)
    assert dut.scale == 1.0
    assert dut.backtracks == 2  # a count of what happened, not reset


def test_a_rise_above_the_noise_backtracks_and_halves_the_step():
    """An error above best + noise goes back to the best grasp (kept) with half the step."""
    before = searching(best_error=1.0, best_probe=3)
    decision, dut = judge(before, 8, 1.0 + NOISE + 1e-6)
    assert decision is Decision.BACKTRACK
    assert dut.best == before.best
    assert dut.scale == 0.5 and dut.backtracks == 1


def test_the_step_halves_down_to_min_scale_and_never_below():
    """Backtrack after backtrack the scale goes 1/2, 1/4, 1/8 and then stays at min_scale."""
    search, scales = searching(best_error=1.0), []
    for probe in range(4, 10):
        decision, search = judge(search, probe, 5.0)
        assert decision is Decision.BACKTRACK
        scales.append(search.scale)
    assert scales == [0.5, 0.25, 0.125, 0.125, 0.125, 0.125]
    assert search.backtracks == 6
    # A min_scale that is no power of the shrink factor is reached exactly, not passed.
    _, dut = judge(searching(scale=0.25), 4, 5.0, min_scale=0.2)
    assert dut.scale == 0.2


def test_a_rise_within_the_noise_steps_on_from_here():
    """An error above the best but within its noise steps from here at the current scale."""
    before = searching(best_error=1.0, scale=0.25)
    for error in (1.0, 1.0 + 0.5 * NOISE, 1.0 + NOISE):
        decision, dut = judge(before, 9, error)
        assert decision is Decision.STEP
        assert dut == before  # the best and the scale unchanged


def test_with_zero_noise_any_rise_backtracks():
    """With a noise of 0 the smallest rise above the best is a backtrack."""
    decision, _ = judge(searching(best_error=1.0), 4, 1.0 + 1e-12, noise=0.0)
    assert decision is Decision.BACKTRACK


@pytest.mark.parametrize("error", [0.01, 5.0])
def test_an_incomplete_probe_backtracks_when_there_is_a_best(error):
    """An incomplete probe goes back to the best grasp with half the step, however small its
    error: it is no grasp of the space."""
    before = searching(best_error=1.0, scale=0.5)
    decision, dut = judge(before, 5, error, complete=False)
    assert decision is Decision.BACKTRACK
    assert dut.best == before.best and dut.scale == 0.25 and dut.backtracks == 1


def test_a_non_finite_error_of_a_complete_probe_is_no_best():
    """A complete probe with a non-finite error is treated as incomplete, never the best."""
    decision, dut = judge(searching(best_error=1.0), 5, float("inf"))
    assert decision is Decision.BACKTRACK and dut.best.error == 1.0
    decision, dut = judge(SearchState(space_index=0), 1, float("nan"))
    assert decision is Decision.HOLD and dut.best is None


def test_an_incomplete_probe_holds_when_there_is_no_best():
    """With no best grasp an incomplete probe holds: no step, the search unchanged."""
    decision, dut = judge(SearchState(space_index=0), 1, 0.3, complete=False)
    assert decision is Decision.HOLD
    assert dut == SearchState(space_index=0)


def test_a_new_opposition_space_starts_a_new_search():
    """A probe in another space forgets the old best and scale: it is the new space's best."""
    before = searching(best_error=0.2, scale=0.125, space_index=0, backtracks=3)
    decision, dut = judge(before, 11, 1.7, space_index=1)
    assert decision is Decision.STEP
    assert dut == SearchState(best=BestGrasp(probe=11, error=1.7, space_index=1),
                              scale=1.0, space_index=1, backtracks=0)
    # An incomplete first probe in the new space holds (the old best is not gone back to).
    decision, dut = judge(before, 11, 0.1, complete=False, space_index=1)
    assert decision is Decision.HOLD and dut == SearchState(space_index=1)


def test_remember_fills_in_the_best_grasp_only_for_its_own_probe():
    """remember() adds the lift's data to the best grasp if the probe is the best one, and
    returns the search unchanged (the same object) for any other probe or no best."""
    search = searching(best_probe=3)
    dut = remember(search, 3, q_lift="q", pending=("targets",))
    assert dut.best == dataclasses.replace(search.best, q_lift="q", pending=("targets",))
    assert (dut.scale, dut.space_index) == (search.scale, search.space_index)
    assert remember(search, 4, q_lift="q") is search
    empty = SearchState()
    assert remember(empty, 1, q_lift="q") is empty
    # Filling in twice keeps what the first call gave.
    again = remember(dut, 3, lift_opening="o")
    assert (again.best.q_lift, again.best.pending, again.best.lift_opening) == (
        "q", ("targets",), "o")


def test_the_real_trials_checker_follows_the_search():
    """guarantees.assert_search, which checks the rows of every real trial the tests run,
    accepts rows the search itself decided (a new best, a step within the noise, a rise,
    an incomplete probe, a new best again) and rejects each kind of broken bookkeeping: a
    new best that keeps a shrunk step, a best that rises, a backtrack at full step."""
    from guarantees import assert_search

    from drake_wbgrasp.scenario.schema import load_scenario

    scenario = load_scenario()
    config = scenario.controller
    noise = scenario.opposition_spaces[0].regrasp_noise
    full = 0.01  # the step's length at full scale, m
    search, rows = SearchState(), []
    for probe, (error, complete) in enumerate(
            [(2.0, True), (1.9, True), (1.9 + noise / 2, True), (2.5, True), (0.5, False),
             (1.8, True)], start=1):
        decision, search = judge_probe(
            search, probe=probe, error=error, complete=complete, space_index=0, noise=noise,
            shrink=config.backtrack_shrink, min_scale=config.min_step_scale)
        rows.append({
            "probe": probe, "opposition_space": scenario.opposition_spaces[0].name,
            "complete": int(complete), "error": error, "decision": decision.value,
            "attempts": 0 if complete else config.max_reacquire,
            "step_scale": search.scale, "step_length": full * search.scale,
            "best_probe": search.best.probe, "best_error": search.best.error})
    assert [row["decision"] for row in rows] == [
        "step", "step", "step", "backtrack", "backtrack", "step"]
    assert assert_search(rows, scenario) == {"new_best": 3, "step": 4, "backtrack": 2,
                                             "hold": 0}
    for probe, field, value in ((6, "step_scale", 0.25), (4, "best_error", 2.5),
                                (4, "step_length", full)):
        broken = [dict(row) for row in rows]
        broken[probe - 1][field] = value
        with pytest.raises(AssertionError):
            assert_search(broken, scenario)
