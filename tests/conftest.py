"""The suite's order: the costliest test files first.

[ours] The suite runs in two processes, a test file whole in one of them
(pyproject's `--dist loadfile`: its module fixtures are built once). Handed
out in pytest-xdist's own order (most tests first), the few long files (the
end-to-end command, two tests, about 35 s; the bench, three) came last and
one process ran on alone. Longest first is the classic rule for spreading
jobs over machines (Graham's LPT: within 4/3 of the best spread), so the
files are put in the order of their measured cost, below, and the scheduler
is told to keep that order (`--no-loadscope-reorder` in pyproject). Only the
order matters: the seconds are a ranking, measured once (`pytest
--durations=0`, each file's tests summed, 2026-12-22), and a file that is not
listed goes after those that are. Within a file the tests keep their order.
"""

from __future__ import annotations

#: Measured seconds of each test file's tests (see the module docstring).
FILE_SECONDS = {
    "test_experiments_reliability": 153, "test_sweep": 80, "test_twoarm": 74,
    "test_notebooks": 73, "test_objects": 71, "test_experiments_e2e": 66,
    "test_closed_loop": 59, "test_bench": 42, "test_visualization": 40,
    "test_probes_complete": 36, "test_experiments_command": 34, "test_scenario": 21,
    "test_diagram": 21, "test_twoarm_record": 16, "test_grasp_quality": 14,
    "test_kinematic": 11, "test_compare": 6, "test_box_cylinder": 5, "test_outcome": 4,
    "test_layout": 4, "test_hold_test": 4, "test_scene": 2, "test_experiments_analysis": 1,
    "test_lint": 1,
}


def pytest_collection_modifyitems(session, config, items):
    """Orders the collected tests by their file's FILE_SECONDS, costliest
    first (a stable sort: a file's tests keep their order)."""
    items.sort(key=lambda item: -FILE_SECONDS.get(item.path.stem, 0))
