"""CPU cost of the physics station alone, one hand against two (issue 26).

The robot posed at its first trial's start (the kinematic world's set-up:
the same model and object), that start commanded to the PD actuators, the
hydroelastic station (SAP, 10 ms) simulated for 2 s with no controller (the
physics controller drives one hand). Prints CPU seconds per simulated
second for the hand-arm (the paper's cylinder) and the upper body (the
two-armed box):

    python tools/measure_twoarm_station.py
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_wbgrasp.scenario.schema import (
    Scenario,
    named_scenario,
    scenario_from_layers,
    validate_scenario,
)
from drake_wbgrasp.scenario.world import Hydroelastic, Kinematic
from drake_wbgrasp.station.hydroelastic import make_hydroelastic_station
from drake_wbgrasp.trial.runner import TrialRunner
from drake_wbgrasp.trial.twoarm_runner import TwoArmTrialRunner

SIMULATED_S = 2.0


def station_cost(scenario: Scenario, runner_class, experiment: str) -> tuple[float, int]:
    """(CPU s per simulated s, the robot's positions) of the scenario's
    physics station held at its trial-0 start."""
    runner = runner_class(dataclasses.replace(scenario, world=Kinematic()))
    initial = runner.initial_condition(0)
    grasp = runner.diagram(experiment)
    qa, _ = runner.start_configuration(grasp, initial, grasp.diagram.CreateDefaultContext())
    station = make_hydroelastic_station(dataclasses.replace(runner.scenario,
                                                            world=Hydroelastic()))
    builder = DiagramBuilder()
    builder.AddSystem(station.diagram)
    command = builder.AddSystem(ConstantVectorSource(np.concatenate([qa, np.zeros_like(qa)])))
    builder.Connect(command.get_output_port(), station.diagram.GetInputPort("desired_state"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    station.set_robot_positions(context, grasp.kinematics.full_positions(qa))
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    start = time.process_time()
    simulator.AdvanceTo(SIMULATED_S)
    return (time.process_time() - start) / SIMULATED_S, station.scene.plant.num_positions()


def main() -> None:
    box = validate_scenario(scenario_from_layers([named_scenario("twoarm_box")]),
                            experiments=())
    for label, scenario, runner_class, experiment in (
            ("hand_arm, cylinder", Scenario(), TrialRunner, "proximal-distal"),
            ("upper_body, box", box, TwoArmTrialRunner, "box-sequence")):
        per_second, positions = station_cost(scenario, runner_class, experiment)
        print(f"{label}: {positions} positions, {per_second:.3f} CPU s per simulated s")


if __name__ == "__main__":
    main()
