"""The physics-only replay: the plant and scene graph alone, fed the commands a
closed-loop trial logged, as a zero-order hold in a C++ `TrajectorySource`;
and the floor of any Python guard (the same replay with the tactile sensor
and one Python system reading its force every tick)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.scene import TACTILE_REGIONS, Scene, add_scene
from drake_wbgrasp.station.tactile import TactileSensor


@dataclasses.dataclass
class ReplayDiagram:
    """A diagram of only the plant and scene graph, fed recorded commands.

    Attributes:
        diagram: the built Diagram (no Python systems in it).
        scene: the plant, scene graph and robot.
        source: the TrajectorySource replaying the desired states.
    """

    diagram: Diagram
    scene: Scene
    source: TrajectorySource


def command_trajectory(sample_times: np.ndarray, samples: np.ndarray,
                       time_step: float) -> PiecewisePolynomial:
    """A zero-order hold of commands sampled at every plant step.

    Each sample k (taken at plant step time t_k) holds over
    [t_k - h/2, t_k + h/2), so that the plant's update at t_k reads sample k
    whatever the rounding of t_k; the last sample is repeated to give it a
    segment of its own.

    Args:
        sample_times: the sample times, s (n, increasing, one per plant step).
        samples: the desired states (rows, n).
        time_step: the plant's time step h, s.
    """
    sample_times = np.asarray(sample_times, dtype=float)
    samples = np.asarray(samples, dtype=float)
    if samples.ndim != 2 or samples.shape[1] != len(sample_times) or len(sample_times) < 1:
        raise ValueError(f"commands: {samples.shape} samples for {len(sample_times)} times")
    half = 0.5 * time_step
    breaks = np.concatenate([sample_times - half, [sample_times[-1] + half]])
    return PiecewisePolynomial.ZeroOrderHold(breaks, np.hstack([samples, samples[:, -1:]]))


class PythonGuardFloor(LeafSystem):
    """The least a guarded Python controller does each tick: read the
    tactile force and compare it with the contact threshold (the bench's
    floor; it commands nothing).

    Input ports:
        tactile_force: per region contact force, N.
    """

    def __init__(self, num_regions: int, period: float, threshold: float):
        super().__init__()
        self._force = self.DeclareVectorInputPort("tactile_force", num_regions)
        self._threshold = threshold
        self.touches = 0  # ticks that saw a touch (so the work is not dead)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def _update(self, context, state):
        if np.any(self._force.Eval(context) > self._threshold):
            self.touches += 1
        return EventStatus.DidNothing()


def build_replay_diagram(scenario: Scenario, sample_times: np.ndarray,
                         samples: np.ndarray, *, python_guard: bool = False) -> ReplayDiagram:
    """The plant and scene graph alone, the robot's desired-state input fed
    by a zero-order-hold replay of `samples` (see `command_trajectory`).
    With `python_guard`, also the tactile sensor and a `PythonGuardFloor`
    ticking at the controller's period."""
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario)
    source = builder.AddNamedSystem("command_replay", TrajectorySource(
        command_trajectory(sample_times, samples, scenario.plant_config.time_step)))
    builder.Connect(source.get_output_port(),
                    scene.plant.get_desired_state_input_port(scene.robot))
    if python_guard:
        sensor = builder.AddNamedSystem("tactile_sensor", TactileSensor(
            TACTILE_REGIONS, scene.region_geometry, scene.robot_geometries))
        builder.Connect(scene.plant.get_contact_results_output_port(),
                        sensor.GetInputPort("contact_results"))
        guard = builder.AddNamedSystem("python_guard", PythonGuardFloor(
            len(TACTILE_REGIONS), scenario.controller.period,
            scenario.controller.contact_force_threshold))
        builder.Connect(sensor.GetOutputPort("force"), guard.GetInputPort("tactile_force"))
    diagram = builder.Build()
    diagram.set_name("physics_python_guard_replay" if python_guard else "physics_only_replay")
    return ReplayDiagram(diagram=diagram, scene=scene, source=source)


def simulate_replay(replay: ReplayDiagram, q0: np.ndarray,
                    end_time: float) -> tuple[float, np.ndarray]:
    """Runs the replay from robot positions q0 (at rest) to `end_time`.

    Returns:
        (wall time, s, of context + simulator + AdvanceTo; final robot positions).
    """
    plant, robot = replay.scene.plant, replay.scene.robot
    start = time.perf_counter()
    context = replay.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, robot, q0)
    simulator = Simulator(replay.diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(end_time)
    wall = time.perf_counter() - start
    return wall, plant.GetPositions(plant_context, robot)
