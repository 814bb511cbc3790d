"""What every real trial guarantees, whatever grasp it finds: the physics invariants and
the line search's bookkeeping (docs/method.md, "Complete probes" and "Steps that
converge"). The tests that run real trials check their rows with these."""

from __future__ import annotations

import math

import numpy as np

from drake_wbgrasp.trial.logger import JOINT_LIMIT_TOLERANCE


def assert_physics(result, scenario) -> None:
    """The trial is ok: no NaN, penetration under the scenario's bound, joints within
    their limits' tolerance, nothing but tactile regions touching."""
    assert result.status == "ok", result.message
    for row in result.probes:
        assert np.isfinite([row["net_force"], row["net_moment"], row["error"]]).all()
        assert row["max_penetration"] < scenario.max_penetration
        assert row["untracked_contacts"] == 0
    assert result.physics["min_joint_limit_margin_rad"] > -JOINT_LIMIT_TOLERANCE


def assert_search(rows: list[dict], scenario) -> dict[str, int]:
    """The search's guarantees on a trial's rows, space by space (a new space starts a
    new search):

    * its best error is the least complete error so far: it never rises and is never
      above the space's first complete probe's;
    * a complete probe below the best is the new best and restores the full step;
      one within the space's re-grasp noise of the best steps on at the same scale;
      one above it backtracks, the step shrunk by backtrack_shrink down to
      min_step_scale, the best kept;
    * an incomplete probe has been re-acquired max_reacquire times; it holds (no step)
      while there is no best, else backtracks as a rise does;
    * a backtrack's step is the best probe's full step times the shrunk scale.

    Returns:
        How often each decision and a new best occurred (so a caller can say its rows
        are not vacuous).
    """
    config = scenario.controller
    spaces = {space.name: space for space in scenario.opposition_spaces}
    seen = {"new_best": 0, "step": 0, "backtrack": 0, "hold": 0}
    search = None  # (space, best row or None, scale, first complete error)
    for row in rows:
        name = row["opposition_space"]
        if search is None or search[0] != name:
            search = (name, None, 1.0, None)
        _, best, scale, first = search
        noise = spaces[name].regrasp_noise
        if row["complete"]:
            assert row["attempts"] <= config.max_reacquire, row
            first = row["error"] if first is None else first
            if best is None or row["error"] < best["error"]:
                assert (row["decision"], row["step_scale"]) == ("step", 1.0), row
                best, scale = row, 1.0
                seen["new_best"] += 1
            elif row["error"] <= best["error"] + noise:
                assert (row["decision"], row["step_scale"]) == ("step", scale), row
            else:
                scale = max(config.min_step_scale, scale * config.backtrack_shrink)
                assert (row["decision"], row["step_scale"]) == ("backtrack", scale), row
        else:
            assert row["attempts"] == config.max_reacquire, row
            if best is None:
                assert (row["decision"], row["step_scale"], row["step_length"]) == (
                    "hold", scale, 0.0), row
            else:
                scale = max(config.min_step_scale, scale * config.backtrack_shrink)
                assert (row["decision"], row["step_scale"]) == ("backtrack", scale), row
        if best is not None:
            assert (row["best_probe"], row["best_error"]) == (best["probe"], best["error"])
            assert row["best_error"] <= first
        else:
            assert row["best_probe"] == 0, row
        if row["decision"] == "backtrack":
            assert math.isclose(row["step_length"], scale * best["step_length"],
                                rel_tol=1e-12), (row, best)
        seen[row["decision"]] += 1
        search = (name, best, scale, first)
    return seen
