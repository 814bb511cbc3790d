"""Trials of a two-armed robot: the object at a new random pose each trial.

`TwoArmTrialRunner` is the `runner.TrialRunner` of a scenario whose robot is
`!UpperBody`: each trial draws the object's pose and the palms' tilts from
its own generator (`twoarm_starts.sample_twoarm_condition`), builds the
experiment's diagram with the object welded there (the plant's object is
fixed at build time: a diagram a trial), and starts both arms facing it
(`twoarm_starts.twoarm_start_configuration`). The evaluation reads the
trial's own object.
"""

from __future__ import annotations

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.trial.result import TrialResult
from drake_wbgrasp.trial.runner import TrialRunner
from drake_wbgrasp.trial.twoarm_starts import (
    sample_twoarm_condition,
    trial_scenario,
    twoarm_start_configuration,
)


class TwoArmTrialRunner(TrialRunner):
    """Runs trials of a two-armed scenario (see the module)."""

    def __init__(self, scenario: Scenario, **options):
        super().__init__(scenario, **options)
        self.base_scenario = scenario
        self._initial: dict | None = None

    def initial_condition(self, trial: int) -> dict:
        """The trial's start; also moves the object there (a new diagram)."""
        initial = sample_twoarm_condition(self.base_scenario, trial)
        self.scenario = trial_scenario(self.base_scenario, initial)
        self.forget_diagrams()
        self._hold_tester = None  # its free object starts where the trial's is
        return initial

    def sim_time_per_probe(self) -> float:
        """[ours] The one-hand budget for each closing a probe may take (the
        first and max_reacquire more): a two-armed probe's closing runs the
        hug, two hands' approaches and closings, and re-acquires when a
        virtual finger is missing; the kinematic world spends one period a
        probe whatever the budget."""
        return super().sim_time_per_probe() * (
            1 + self.base_scenario.controller.max_reacquire)

    def start_configuration(self, grasp, initial: dict, context):
        """Both arms' start (`twoarm_starts.twoarm_start_configuration`)."""
        return twoarm_start_configuration(grasp, self.scenario, initial, context)

    def run(self, experiment: str, trial: int) -> TrialResult:
        """One trial; never raises."""
        try:
            return super().run(experiment, trial)
        finally:
            self.scenario = self.base_scenario
