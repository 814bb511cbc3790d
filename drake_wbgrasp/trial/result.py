"""What a trial returns, and what any trial runner promises: the one place
the experiments layer and the trial layer agree on.

`TrialResult` is a trial's record; `PROBE_ROW_KEYS` names a probe row's
fields (the logger writes them, probes.csv's columns follow them) and
`PHYSICS_KEYS` the physics watch's; `TrialRunnerProtocol` is what the
experiments' executors call, which the real runner (`runner.TrialRunner`)
and the tests' fakes follow. Pure Python: the analysis reads these names
without drake.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

#: The fields of one probe row, in order (`logger.probe_row` writes them;
#: probes.csv's columns are the experiment, the trial and these).
PROBE_ROW_KEYS: tuple[str, ...] = (
    "probe",
    "opposition_space",
    "net_force",
    "net_moment",
    "net_force_all",
    "net_moment_all",
    "n_contacts",
    "contacts",
    "space_net_force",
    "space_net_moment",
    "error",
    "complete",
    "missing",
    "attempts",
    "decision",
    "step_scale",
    "step_length",
    "executed_length",
    "moment_share",
    "best_probe",
    "best_error",
    "sim_time",
    "max_penetration",
    "untracked_contacts",
)

#: The physics watch of a trial (`TrialResult.physics`), in order: the
#: deepest robot-object penetration (m), the least joint-limit margin (rad;
#: negative past a limit) and the count of contacts on non-tactile robot
#: geometry summed over the probes.
PHYSICS_KEYS: tuple[str, ...] = (
    "max_penetration_m", "min_joint_limit_margin_rad", "untracked_contacts")


@dataclasses.dataclass
class TrialResult:
    """What one trial returns.

    Attributes:
        experiment: the experiment's name.
        trial: the trial index.
        status: "ok" or "failed".
        message: why it failed ("" when ok).
        wall_s: wall time of the trial, s.
        initial_condition: the random start (degrees and metres).
        physics: invariants measured over the trial, keyed by PHYSICS_KEYS.
        probes: one dict per probe, keyed by PROBE_ROW_KEYS (`logger.probe_row`).
        outcome: how the trial ended (`outcome.OUTCOME_KEYS`: its best and
            last grasp, their quality; the hold test's `as_row` when the
            scenario asks for it); empty for a failed trial.
    """

    experiment: str
    trial: int
    status: str
    message: str
    wall_s: float
    initial_condition: dict
    physics: dict
    probes: list
    outcome: dict = dataclasses.field(default_factory=dict)


@runtime_checkable
class TrialRunnerProtocol(Protocol):
    """What the experiments' executors need of a trial runner.

    Attributes:
        scenario: the scenario the runner runs.
    """

    scenario: object

    def run(self, experiment: str, trial: int) -> TrialResult:
        """Runs one trial and returns its result; never raises (a failure
        is a result with status "failed" and the reason)."""
        ...
