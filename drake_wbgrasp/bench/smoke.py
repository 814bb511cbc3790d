"""The newcomer's first run, timed: `python -m drake_wbgrasp.experiments
--scenario-name smoke` in a child process, as README.md gives it.

README.md promises it runs "well under a minute" on 2 cores; this measures
that (a wall-clock time depends on the machine and its load, so it is the
bench's to report, not a test's to assert). The tests check what the run
writes (tests/test_experiments_e2e.py).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: [ours] README.md's "well under a minute" for the smoke run, s.
SMOKE_BUDGET_S = 60.0


def time_smoke_run(*, workers: int | None = None) -> dict:
    """Runs the smoke scenario once in a child process, in a temporary folder.

    Args:
        workers: --workers for the run (default: the command's own, the CPUs).

    Returns:
        {"wall_s", "cpu_s" (the child's user + system time), "status" (its
        exit status), "budget_s", "within_budget"}.
    """
    command = [sys.executable, "-m", "drake_wbgrasp.experiments", "--scenario-name", "smoke"]
    if workers is not None:
        command += ["--workers", str(workers)]
    env = dict(os.environ)
    package_root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([package_root, *filter(None, [env.get("PYTHONPATH")])])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        done = subprocess.run([*command, "--out", str(Path(folder) / "smoke")], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "status": done.returncode,
            "budget_s": SMOKE_BUDGET_S,
            "within_budget": done.returncode == 0 and wall < SMOKE_BUDGET_S}


def format_smoke(result: dict) -> str:
    """One line: the smoke run's wall and CPU time against its budget."""
    verdict = "within" if result["within_budget"] else "NOT within"
    return (f"smoke run (--scenario-name smoke): {result['wall_s']:.1f} s wall, "
            f"{result['cpu_s']:.1f} s CPU, exit {result['status']}: {verdict} "
            f"README's {result['budget_s']:.0f} s (load average now "
            f"{os.getloadavg()[0]:.1f})")
