"""The trial runners of a run, and the checks only the simulation can make.

`TrialRunners` is the runner factory a run uses by default: called with the
scenario as YAML it builds a `drake_wbgrasp.trial.runner.TrialRunner` (with viewer
options, a `visualization.VisualizedTrialRunner` that draws the trials live
in Meshcat and/or records one HTML replay per trial); `check` tests a
scenario against the robot before anything is written. Another factory (a
test's fake) needs the same two methods; a factory that runs on workers must
be picklable and hashable.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Sequence
from pathlib import Path

from drake_wbgrasp.scenario.errors import InputError, one_line, prefixed_input_error


@dataclasses.dataclass(frozen=True)
class ViewerOptions:
    """How trials are shown: both force them into one process (one viewer).

    Attributes:
        meshcat: draw the trials live in Meshcat.
        record_dir: write a self-contained HTML replay of each trial here.
    """

    meshcat: bool = False
    record_dir: Path | None = None

    @property
    def enabled(self) -> bool:
        """Whether trials are drawn at all."""
        return self.meshcat or self.record_dir is not None


@dataclasses.dataclass(frozen=True)
class TrialRunners:
    """Builds a run's trial runners from the scenario's YAML.

    Attributes:
        viewer: how the trials are shown (default: not at all).
    """

    viewer: ViewerOptions = ViewerOptions()

    def __call__(self, scenario_yaml: str):
        """A runner for the scenario (its diagrams are built on first use)."""
        from drake_wbgrasp.scenario.schema import load_scenario
        from drake_wbgrasp.station.robots import robot_spec
        from drake_wbgrasp.trial.runner import TrialRunner

        # The command has checked it, for the experiments it runs.
        scenario = load_scenario(text=scenario_yaml, experiments=())
        two_arms = len(robot_spec(scenario.robot).hands) > 1
        if self.viewer.enabled:
            from drake_wbgrasp.visualization import (
                VisualizedTrialRunner,
                VisualizedTwoArmTrialRunner,
            )

            visualized = VisualizedTwoArmTrialRunner if two_arms else VisualizedTrialRunner
            return visualized(scenario, record_dir=self.viewer.record_dir)
        if two_arms:
            from drake_wbgrasp.trial.twoarm_runner import TwoArmTrialRunner

            return TwoArmTrialRunner(scenario)
        return TrialRunner(scenario)

    def check(self, scenario, experiments: Sequence[str]):
        """Checks what only the simulation can: the opposition spaces and
        metric regions against the robot's tactile regions, each
        experiment's schedule, the object's files, the world, the model and
        the object (by building the station, then each experiment's diagram
        once) and the starts (`check_starts`).

        Returns:
            The runner it built, with its diagrams (reused when the trials
            run in this process).

        Raises:
            InputError: naming the field at fault.
        """
        from drake_wbgrasp.scenario.schema import scenario_to_yaml
        from drake_wbgrasp.station.object_files import check_object_files
        from drake_wbgrasp.station.worlds import station_factory
        from drake_wbgrasp.trial.diagram import experiment_schedule, validate_regions

        validate_regions(scenario)
        for experiment in experiments:
            try:
                experiment_schedule(scenario, experiment)
            except ValueError as error:
                raise prefixed_input_error(error, "opposition_spaces") from None
        check_object_files(scenario.object)
        try:
            factory = station_factory(scenario.world)
        except ValueError as error:
            raise prefixed_input_error(error, "world") from None
        try:
            factory(scenario)
        except Exception as error:  # Drake's parser raises RuntimeError or ValueError.
            raise _model_error(scenario.model_url, error) from None
        # Built from the YAML, as every worker's runner is: all run the same text.
        runner = self(scenario_to_yaml(scenario))
        for experiment in experiments:
            _check_diagram(runner, experiment)
        if experiments:
            check_starts(runner, experiments[0], scenario.experiment.trials)
        return runner


def _model_error(model_url: str, error: BaseException) -> InputError:
    detail = one_line(error)
    prefix = f"model_url: {model_url!r}: "
    detail = detail[len(prefix):] if detail.startswith(prefix) else detail
    detail = detail[len("error: "):] if detail.startswith("error: ") else detail
    return InputError("model_url", model_url,
                      f"a model file that exists and parses ({detail})")


def _check_diagram(runner, experiment: str) -> None:
    """Builds the experiment's diagram."""
    try:
        runner.diagram(experiment)
    except Exception as error:
        raise prefixed_input_error(error, "scenario") from None


def check_starts(runner, experiment: str, trials: int) -> None:
    """Poses the trials' sampled starts (their inverse kinematics and the
    raise that clears the object) until one succeeds.

    Raises:
        InputError: naming the object when no start succeeds (it intersects
            the robot, or its top is out of reach, at every sampled start).
    """
    from drake_wbgrasp.scenario.objects import describe

    if not hasattr(runner, "start_configuration"):
        return  # a runner that poses no starts (a test's fake)
    first = ""
    for trial in range(trials):
        initial = runner.initial_condition(trial)  # (a two-armed one moves the object)
        grasp = runner.diagram(experiment)
        context = grasp.diagram.CreateDefaultContext()
        try:
            runner.start_configuration(grasp, initial, context)
            return
        except Exception as error:  # an unreachable or intersecting start
            first = first or one_line(error)
    raise InputError("object", describe(runner.scenario.object),
                     "an object the robot can start clear of and reach: none of the "
                     f"{trials} sampled starts succeeds (trial 0: {first})")


def physics_limits(scenario) -> dict[str, str]:
    """Words on the bounds a trial enforces, for the report's physics table."""
    limits = {}
    bound = getattr(scenario, "max_penetration", None)
    if isinstance(bound, numbers.Real):
        limits["max_penetration_m"] = f"a trial fails above {bound:g} (max_penetration)"
    from drake_wbgrasp.trial.logger import JOINT_LIMIT_TOLERANCE

    limits["min_joint_limit_margin_rad"] = (
        f"a trial fails below -{JOINT_LIMIT_TOLERANCE:g} (past a limit)")
    return limits
