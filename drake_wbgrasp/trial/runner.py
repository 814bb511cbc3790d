"""One trial: a seeded random start, N probes, the probe records back.

`TrialRunner` builds each experiment's diagram once and reuses it: a trial
only makes a fresh context. It takes the world as a station factory
(default: the scenario's world, `station.worlds`). Trials never raise: a
failure comes back as a `result.TrialResult` with status "failed" and the
reason.
"""

from __future__ import annotations

import math
import time
import traceback

import numpy as np
from pydrake.systems.analysis import Simulator, SimulatorStatus

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.interface import StationFactory
from drake_wbgrasp.trial import outcome, starts
from drake_wbgrasp.trial.diagram import EXPERIMENTS, GraspDiagram, build_grasp_diagram
from drake_wbgrasp.trial.logger import JOINT_LIMIT_TOLERANCE
from drake_wbgrasp.trial.result import TrialResult

# [ours] A trial may take at most this much sim time per probe before it is
# stopped as stuck, s.
MAX_SIM_TIME_PER_PROBE = 4.0
# The simulation is advanced in chunks of this much sim time, s, with the
# physics invariants checked between chunks.
CHUNK = 0.25


class TrialRunner:
    """Runs trials of a scenario, reusing one diagram per experiment."""

    def __init__(self, scenario: Scenario, *, station_factory: StationFactory | None = None,
                 meshcat=None, log_commands: bool = False):
        self.scenario = scenario
        self._station_factory = station_factory
        self._meshcat = meshcat
        self._log_commands = log_commands
        self._diagrams: dict[str, GraspDiagram] = {}
        #: The Simulator of the last trial (for notebooks and the bench to
        #: inspect where it stopped); None before a trial or if it failed early.
        self.last_simulator = None
        self._hold_tester = None

    def sim_time_per_probe(self) -> float:
        """A trial's simulated-time budget per probe, s (a bound on a stuck
        trial, not a rule of the method)."""
        return MAX_SIM_TIME_PER_PROBE

    def forget_diagrams(self) -> None:
        """Drops the diagrams built so far (a scenario whose object moves
        between trials builds them again)."""
        self._diagrams = {}

    def diagram(self, experiment: str) -> GraspDiagram:
        if experiment not in self._diagrams:
            self._diagrams[experiment] = build_grasp_diagram(
                self.scenario, experiment, station_factory=self._station_factory,
                meshcat=self._meshcat, log_commands=self._log_commands)
        return self._diagrams[experiment]

    def start_configuration(self, grasp: GraspDiagram, initial: dict,
                            context) -> tuple[np.ndarray, float]:
        """The start's actuated positions and how far the palm was raised to
        clear the object (`starts.start_configuration`)."""
        return starts.start_configuration(grasp, self.scenario, initial, context)

    def initial_condition(self, trial: int) -> dict:
        """The trial's random start (`starts.sample_initial_condition`)."""
        return starts.sample_initial_condition(self.scenario, trial)

    def run(self, experiment: str, trial: int) -> TrialResult:
        """One trial; never raises."""
        start = time.perf_counter()
        self.last_simulator = None
        initial = self.initial_condition(trial)
        rows: list = []
        outcome: dict = {}
        physics = {"max_penetration_m": math.nan, "min_joint_limit_margin_rad": math.nan,
                   "untracked_contacts": 0}
        try:
            own = [schedule.name for schedule in self.scenario.schedules]
            if experiment not in EXPERIMENTS and experiment != "convergence" \
                    and experiment not in own:
                raise ValueError(f"experiment: {experiment!r}: must be one of "
                                 f"{(*EXPERIMENTS, *own)}")
            rows, physics = self._simulate(experiment, initial)
            status, message = "ok", ""
            outcome = self._outcome(experiment, rows)
        except TrialFailure as failure:
            rows, physics = failure.rows, failure.physics
            status, message = "failed", str(failure)
        except Exception as error:  # a trial never takes the run down with it
            status = "failed"
            message = f"{type(error).__name__}: {error}".splitlines()[0]
            traceback.print_exc()
        return TrialResult(experiment=experiment, trial=trial, status=status, message=message,
                           wall_s=time.perf_counter() - start, initial_condition=initial,
                           physics=physics, probes=rows, outcome=outcome)

    def _outcome(self, experiment: str, rows: list) -> dict:
        """The trial's `outcome`: its best and last grasp, their quality,
        and the hold test if the scenario enables it (all evaluation, after
        the controller is done; it may read the true object)."""
        grasp = self.diagram(experiment)
        context = self.last_simulator.get_context()
        snapshot = grasp.controller.state(grasp.controller.GetMyContextFromRoot(context)
                                          ).last_probe
        result = {**outcome.search_outcome(rows),
                  **outcome.quality_outcome(self.scenario, snapshot)}
        if self.scenario.hold_test.enabled:
            from drake_wbgrasp.trial.hold_test import HoldTester, final_grasp

            if self._hold_tester is None:
                self._hold_tester = HoldTester(self.scenario)
            result.update(self._hold_tester.run(*final_grasp(self, experiment)).as_row())
        return result

    def _simulate(self, experiment: str, initial: dict):
        grasp = self.diagram(experiment)
        diagram, station, kin = grasp.diagram, grasp.station, grasp.kinematics
        context = diagram.CreateDefaultContext()
        qa, raised = self.start_configuration(grasp, initial, context)
        initial["start_raise_m"] = raised
        station.set_robot_positions(context, kin.full_positions(qa))
        grasp.controller.set_initial_command(
            grasp.controller.GetMyMutableContextFromRoot(context), qa)
        simulator = Simulator(diagram, context)
        self.last_simulator = simulator
        simulator.Initialize()
        probes = self.scenario.experiment.probes
        t_max = self.sim_time_per_probe() * probes
        logger_context = grasp.logger.GetMyContextFromRoot(context)
        plant, robot = station.scene.plant, station.scene.robot
        lower, upper = (plant.GetPositionsFromArray(robot, limits) for limits in
                        (plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()))
        nq = len(lower)
        min_margin = math.inf
        while True:
            status = simulator.AdvanceTo(min(context.get_time() + CHUNK, t_max))
            state = station.robot_state(context)
            q = state[:nq]
            rows = grasp.logger.log(logger_context)
            # The logger watches the limits at every tick; the chunk's end too.
            margin = min(float(np.min(np.minimum(q - lower, upper - q))),
                         grasp.logger.min_limit_margin(logger_context))
            min_margin = min(min_margin, margin)
            physics = {
                "max_penetration_m": max([r["max_penetration"] for r in rows], default=0.0),
                "min_joint_limit_margin_rad": min_margin,
                "untracked_contacts": sum(r["untracked_contacts"] for r in rows),
            }
            if not np.all(np.isfinite(state)):
                raise TrialFailure("NaN in the plant state", rows, physics)
            if margin < -JOINT_LIMIT_TOLERANCE:
                raise TrialFailure(f"joint past its limit by {-margin:.3g} rad", rows, physics)
            if physics["max_penetration_m"] > self.scenario.max_penetration:
                raise TrialFailure(
                    f"penetration {physics['max_penetration_m'] * 1000:.2f} mm > "
                    f"{self.scenario.max_penetration * 1000:.2f} mm", rows, physics)
            if len(rows) >= probes:
                return rows[:probes], physics
            if status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition:
                raise TrialFailure(f"controller ended after {len(rows)} of {probes} probes",
                                   rows, physics)
            if context.get_time() >= t_max:
                raise TrialFailure(f"only {len(rows)} of {probes} probes in {t_max:g} s sim",
                                   rows, physics)


class TrialFailure(RuntimeError):
    """A trial stopped for a reason; carries what it had logged."""

    def __init__(self, message: str, rows: list, physics: dict):
        super().__init__(message)
        self.rows = rows
        self.physics = physics
