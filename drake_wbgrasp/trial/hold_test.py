"""Does the grasp hold? A physical hold test of a trial's final grasp.

The trial's plant has the object welded in place (the paper's object does
not move). Here a diagram of its own has the same hand-arm and the object
as a free body (`scene.add_scene(..., floating_object=True)`), gravity off
for both as in the trials; the object's weight is applied to its centre as
an external force (`ObjectLoad`, into the plant's applied spatial force
input). The robot starts at the trial's final positions, velocities zeroed,
the object at its true pose; the hand keeps the controller's last command
plus a squeeze (`HoldTestConfig.squeeze_rad` on each closing joint, along
its closing direction), the arm keeps its command.

[ours] The test, per trial (`HoldTester.run`):
  1. Settle: the squeeze is applied (at once, or ramped: `squeeze_ramp`)
     and held for settle_s with the object locked in
     place (`RigidBody.Lock`), so that the fingers reach their squeezed
     contact without knocking the object.
  2. Hold: from that same settled state, for each of the 6 directions
     +-x, +-y, +-z of the object's frame at release (fixed in the world,
     as gravity would be), the object is unlocked and its weight m g
     applied for duration_s. The direction holds if the object's centre
     moves less than max_translation_m and it turns less than
     max_rotation_deg from its pose at release, at every step; the run
     stops at the first step past either (a falling object would otherwise
     be pressed on by fingers closing after it).
  3. Slip: again from the settled state, per direction, the load grows
     from 0 at ramp_rate_n_per_s up to max_force_n; the run stops at the
     first step past either threshold. The slip force is the largest load
     resisted (the load of the last step within them; max_force_n if it
     never slipped). A faster ramp reads more (the object's inertia and
     the contacts' damping resist a fast ramp: docs/tuning.md, "The hold
     test's ramp").
Every step is watched as in the trials: NaN, penetration (the logger's
exact depth of a robot box in the object, `penetration.ObjectPenetration`,
at the object's current pose), joint limits; a violation ends the test with
status "failed".

The default object pose (rpy 0, 90, 0 degrees) has its frame's x axis
along the world's -z: its "+x" direction is down.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.penetration import ObjectPenetration
from drake_wbgrasp.station.robots import scene_kwargs
from drake_wbgrasp.station.scene import add_scene
from drake_wbgrasp.trial.logger import JOINT_LIMIT_TOLERANCE

#: The six load directions: (name, axis of the object's frame, sign).
DIRECTIONS: tuple[tuple[str, int, float], ...] = (
    ("plus_x", 0, 1.0), ("minus_x", 0, -1.0), ("plus_y", 1, 1.0),
    ("minus_y", 1, -1.0), ("plus_z", 2, 1.0), ("minus_z", 2, -1.0))


class ObjectLoad(LeafSystem):
    """An external force on a body at a point of it (its centre of mass, as
    gravity acts), constant or ramped.

    Parameters (one numeric parameter vector, set per context with
    `set_load`): the unit direction in the world (3), the base load N, the
    rate N/s, the cap N and the start time s. The load at time t is 0 before
    the start, then min(base + rate (t - start), cap) along the direction.

    Output ports:
        applied_spatial_force: a list of one ExternallyAppliedSpatialForce
            (into the plant's applied_spatial_force input).
        force: the force, world frame, N (3).
    """

    def __init__(self, body_index, p_BoBq_B=(0.0, 0.0, 0.0)):
        super().__init__()
        self._body_index = body_index
        self._p_BoBq_B = np.array(p_BoBq_B, dtype=float)
        self._parameters = self.DeclareNumericParameter(BasicVector(np.zeros(7)))
        self.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc_applied)
        self.DeclareVectorOutputPort("force", 3, self._calc_force)

    def set_load(self, context, *, direction, base: float = 0.0, rate: float = 0.0,
                 cap: float = math.inf, start: float = 0.0) -> None:
        """Sets the load of this system's `context` (see the class docstring)."""
        values = np.concatenate([np.asarray(direction, dtype=float), [base, rate, cap, start]])
        context.get_mutable_numeric_parameter(self._parameters).SetFromVector(values)

    def load(self, context) -> np.ndarray:
        """The force at the context's time, world, N."""
        p = context.get_numeric_parameter(self._parameters).get_value()
        elapsed = context.get_time() - p[6]
        magnitude = 0.0 if elapsed < 0 else min(p[3] + p[4] * elapsed, p[5])
        return magnitude * p[:3]

    def _calc_force(self, context, output) -> None:
        output.SetFromVector(self.load(context))

    def _calc_applied(self, context, output) -> None:
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._body_index
        force.p_BoBq_B = self._p_BoBq_B
        force.F_Bq_W = SpatialForce(tau=np.zeros(3), f=self.load(context))
        output.set_value([force])


@dataclasses.dataclass
class DirectionResult:
    """One direction of the hold test.

    Attributes:
        name: the direction (DIRECTIONS).
        held: whether the object stayed within both thresholds under its
            weight for duration_s.
        translation_m: the largest distance of the object's centre from its
            pose at release during the hold (which stops at a slip, so a
            value past the threshold is where the slip was seen), m.
        rotation_deg: the largest rotation from that pose, degrees.
        slip_force_n: the largest load resisted on the ramp, N (read at
            each step's end, so to within one step's increase: 0.2 N at
            20 N/s and 10 ms).
        slipped: whether the ramp ended in a slip (False: it reached
            max_force_n).
    """

    name: str
    held: bool = False
    translation_m: float = math.nan
    rotation_deg: float = math.nan
    slip_force_n: float = math.nan
    slipped: bool = False


@dataclasses.dataclass
class HoldResult:
    """What one hold test returns.

    Attributes:
        status: "ok" or "failed" (a physics check tripped, or an error).
        message: why it failed ("" when ok).
        directions: one DirectionResult per direction, in DIRECTIONS order
            (NaN where the test stopped before it).
        max_penetration_m: the deepest robot-object penetration seen, m.
        min_joint_limit_margin_rad: the least joint-limit margin seen, rad.
        sim_s: simulated time over all runs, s.
        wall_s: wall time of the test, s.
        trace: if asked for, per run (label, times (N,), plant positions
            (N, nq), load (N, 3)) for a replay; else empty.
    """

    status: str
    message: str
    directions: list
    max_penetration_m: float = 0.0
    min_joint_limit_margin_rad: float = math.inf
    sim_s: float = 0.0
    wall_s: float = 0.0
    trace: list = dataclasses.field(default_factory=list)

    @property
    def hold_directions(self) -> int:
        """How many of the 6 directions held."""
        return sum(bool(d.held) for d in self.directions)

    def as_row(self) -> dict:
        """Flat numbers for a CSV row (keys prefixed hold_ / slip_)."""
        forces = [d.slip_force_n for d in self.directions]
        finite = [f for f in forces if math.isfinite(f)]
        row = {"hold_status": self.status, "hold_message": self.message,
               "hold_directions": self.hold_directions,
               "max_hold_force_min_n": min(finite) if finite else math.nan,
               "max_hold_force_median_n": statistics.median(finite) if finite else math.nan}
        for d in self.directions:
            row[f"hold_{d.name}"] = int(d.held)
            row[f"hold_translation_{d.name}_m"] = d.translation_m
            row[f"hold_rotation_{d.name}_deg"] = d.rotation_deg
            row[f"slip_force_{d.name}_n"] = d.slip_force_n
        row.update(hold_max_penetration_m=self.max_penetration_m,
                   hold_min_joint_limit_margin_rad=self.min_joint_limit_margin_rad,
                   hold_sim_s=self.sim_s, hold_wall_s=self.wall_s)
        return row


class HoldFailure(RuntimeError):
    """A physics check tripped during the hold test."""


class _Watch:
    """Per-step measurements of one run (the simulator's monitor)."""

    def __init__(self, tester: HoldTester, X_WO0: RigidTransform, *,
                 stop_on_slip: bool, trace: list | None):
        self.tester = tester
        self.p0, self.R0 = X_WO0.translation(), X_WO0.rotation().matrix()
        self.stop_on_slip = stop_on_slip
        self.translation = self.rotation = 0.0
        self.slipped, self.resisted = False, 0.0
        self.failure = ""
        self.trace = trace
        self.elapsed = 0.0  # sim time of the run, s (set when it ends)

    def __call__(self, root_context) -> EventStatus:
        tester = self.tester
        plant_context = tester._plant.GetMyContextFromRoot(root_context)
        load = float(np.linalg.norm(tester.load.load(
            tester.load.GetMyContextFromRoot(root_context))))
        X_WO = tester._plant.EvalBodyPoseInWorld(plant_context, tester._object)
        translation = float(np.linalg.norm(X_WO.translation() - self.p0))
        cosine = (np.trace(self.R0.T @ X_WO.rotation().matrix()) - 1.0) / 2.0
        rotation = math.degrees(math.acos(min(1.0, max(-1.0, cosine))))
        self.translation = max(self.translation, translation)
        self.rotation = max(self.rotation, rotation)
        config = tester.scenario.hold_test
        if translation >= config.max_translation_m or rotation >= config.max_rotation_deg:
            self.slipped = True
        elif not self.slipped:
            self.resisted = max(self.resisted, load)
        self.failure = tester._check_physics(root_context, plant_context)
        if self.trace is not None:
            self.trace.append((root_context.get_time(),
                               tester._plant.GetPositions(plant_context),
                               tester.load.load(tester.load.GetMyContextFromRoot(root_context))))
        if self.failure:
            return EventStatus.ReachedTermination(tester.diagram, self.failure)
        if self.stop_on_slip and self.slipped:
            return EventStatus.ReachedTermination(tester.diagram, "slipped")
        return EventStatus.Succeeded()


class HoldTester:
    """Builds the hold-test diagram once; `run` tests one grasp, each run in
    fresh contexts.

    Args:
        scenario: the run's scenario (its hold_test, object, plant config
            and max_penetration).
        meshcat: if given, a MeshcatVisualizer for `replay`, which publishes
            its frames itself (the runs do not publish: a period of 1e6 s).
        squeeze_ramp: None, the settle's squeeze applied at once (a grasp
            handed over in contact); else at most this much a time step on
            each closing joint, rad, then held for settle_s (a grasp handed
            over a hair off the object, which the solver's first step would
            not see: `twoarm.hold`).
    """

    def __init__(self, scenario: Scenario, *, meshcat=None,
                 squeeze_ramp: float | None = None):
        self.scenario = scenario
        self.squeeze_ramp = squeeze_ramp
        builder = DiagramBuilder()
        self.scene = scene = add_scene(builder, scenario, floating_object=True,
                                       **scene_kwargs(scenario))
        plant = self._plant = scene.plant
        self._object = plant.GetBodyByName(scene.object_body_name)
        self.load = builder.AddNamedSystem("object_load", ObjectLoad(
            self._object.index(), self._object.default_com()))
        builder.Connect(self.load.GetOutputPort("applied_spatial_force"),
                        plant.get_applied_spatial_force_input_port())
        self.meshcat = meshcat
        if meshcat is not None:
            from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

            MeshcatVisualizer.AddToBuilder(builder, scene.scene_graph, meshcat,
                                           MeshcatVisualizerParams(publish_period=1e6))
        self.diagram = builder.Build()
        self.diagram.set_name("hold_test")
        # The actuated joints in the desired state's order (actuator order).
        joints = [plant.get_joint_actuator(i).joint()
                  for i in plant.GetJointActuatorIndices(scene.robot)]
        self._actuated_lower = np.array([j.position_lower_limits()[0] for j in joints])
        self._actuated_upper = np.array([j.position_upper_limits()[0] for j in joints])
        self.closing_direction = np.array([scene.spec.closing_direction.get(j.name(), 0.0)
                                           for j in joints])
        self._limits = tuple(plant.GetPositionsFromArray(scene.robot, limits) for limits in
                             (plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()))
        self._penetration = ObjectPenetration(scene.object_geometry, scenario.object)
        self._weight = scenario.hold_test.mass_kg * float(
            np.linalg.norm(plant.gravity_field().gravity_vector()))
        self._simulator = Simulator(self.diagram)
        self._max_penetration = 0.0
        self._min_margin = math.inf

    @property
    def weight_n(self) -> float:
        """The object's weight, N."""
        return self._weight

    def hold_command(self, robot_command: np.ndarray) -> np.ndarray:
        """The desired state (2 x actuated) the hand keeps: the command's
        positions plus squeeze_rad on each closing joint along its closing
        direction, within the joint limits; velocities 0."""
        return self.ramped_command(robot_command, 1.0)

    def ramped_command(self, robot_command: np.ndarray, fraction: float) -> np.ndarray:
        """`hold_command` with `fraction` of the squeeze."""
        n = len(self.closing_direction)
        q = np.asarray(robot_command, dtype=float)[:n]
        q = q + fraction * self.scenario.hold_test.squeeze_rad * self.closing_direction
        return np.concatenate([np.clip(q, self._actuated_lower, self._actuated_upper),
                               np.zeros(n)])

    def ramp_steps(self) -> int:
        """Time steps of the squeeze's ramp (0: applied at once)."""
        if self.squeeze_ramp is None:
            return 0
        return max(1, math.ceil(self.scenario.hold_test.squeeze_rad / self.squeeze_ramp - 1e-9))

    def settle_time_s(self) -> float:
        """Simulated time of the settle, s: the ramp's steps, then settle_s."""
        return self.ramp_steps() * self.scenario.plant_config.time_step \
            + self.scenario.hold_test.settle_s

    def _check_physics(self, root_context, plant_context) -> str:
        """"" or why the state breaks a physics check; tracks the worst."""
        plant = self._plant
        if not np.all(np.isfinite(plant.GetPositionsAndVelocities(plant_context))):
            return "NaN in the plant state"
        lower, upper = self._limits
        q_robot = plant.GetPositions(plant_context, self.scene.robot)
        margin = float(np.min(np.minimum(q_robot - lower, upper - q_robot)))
        self._min_margin = min(self._min_margin, margin)
        query = self.scene.scene_graph.get_query_output_port().Eval(
            self.scene.scene_graph.GetMyContextFromRoot(root_context))
        self._max_penetration = self._penetration.deepest(
            query, query.ComputePointPairPenetration(), self._max_penetration)
        if margin < -JOINT_LIMIT_TOLERANCE:
            return f"joint past its limit by {-margin:.3g} rad"
        bound = self.scenario.hold_test.max_penetration_m
        if self._max_penetration > bound:
            return (f"penetration {self._max_penetration * 1000:.2f} mm > "
                    f"{bound * 1000:.2f} mm")
        return ""

    def run(self, robot_positions: np.ndarray, robot_command: np.ndarray, *,
            X_WO: RigidTransform | None = None, directions: tuple[str, ...] | None = None,
            slip: bool = True, trace: bool = False) -> HoldResult:
        """The hold test of one grasp; never raises for the test itself.

        Args:
            robot_positions: the robot's final positions (its model
                instance's, coupled joints included), rad.
            robot_command: the controller's final desired state (or its
                positions alone), actuated joints, rad.
            X_WO: the object's pose; the scenario's object pose if None.
            directions: names of the directions to test (DIRECTIONS); all
                if None. The others keep DirectionResult's defaults.
            slip: also run each direction's slip ramp.
            trace: keep every step's positions and load for `replay`.
        """
        wanted = [name for name, _, _ in DIRECTIONS] if directions is None else directions
        unknown = [name for name in wanted if name not in dict.fromkeys(
            name for name, _, _ in DIRECTIONS)]
        if unknown:
            raise ValueError(f"directions: {unknown[0]!r}: must be one of "
                             f"{', '.join(name for name, _, _ in DIRECTIONS)}")
        start = time.perf_counter()
        self._max_penetration, self._min_margin = 0.0, math.inf
        results = [DirectionResult(name) for name, _, _ in DIRECTIONS]
        traces: list = []
        status, message, sim = "ok", "", 0.0
        try:
            settled, X_WO = self._settle(robot_positions, robot_command, X_WO, traces, trace)
            sim += self.settle_time_s()
            for result, (name, axis, sign) in zip(results, DIRECTIONS):
                if name in wanted:
                    direction = sign * X_WO.rotation().col(axis)
                    sim += self._direction(result, settled, X_WO, direction, slip,
                                           traces, trace)
        except HoldFailure as failure:
            status, message = "failed", str(failure)
        except Exception as error:  # a hold test never takes the run down with it
            status, message = "failed", f"{type(error).__name__}: {error}".splitlines()[0]
        return HoldResult(status=status, message=message, directions=results,
                          max_penetration_m=self._max_penetration,
                          min_joint_limit_margin_rad=self._min_margin, sim_s=sim,
                          wall_s=time.perf_counter() - start, trace=traces)

    def _locked_grasp(self, robot_positions, X_WO):
        """A context at the grasp's robot positions with the object at X_WO
        (None: where the context puts it), unloaded and locked; its plant
        context and the object's pose."""
        plant = self._plant
        context = self.diagram.CreateDefaultContext()
        plant_context = plant.GetMyMutableContextFromRoot(context)
        plant.SetPositions(plant_context, self.scene.robot, np.asarray(robot_positions))
        if X_WO is not None:
            plant.SetFloatingBaseBodyPoseInWorldFrame(plant_context, self._object, X_WO)
        X_WO = plant.EvalBodyPoseInWorld(plant_context, self._object)
        self.load.set_load(self.load.GetMyMutableContextFromRoot(context),
                           direction=np.zeros(3))
        self._object.Lock(plant_context)
        return context, plant_context, X_WO

    def _settle(self, robot_positions, robot_command, X_WO, traces, trace):
        """The grasped state after the squeeze (ramped if `squeeze_ramp`)
        and settle_s at the full squeeze, object locked."""
        context, plant_context, X_WO = self._locked_grasp(robot_positions, X_WO)
        port = self._plant.get_desired_state_input_port(self.scene.robot)
        samples = self._new_trace(traces, "settle", trace)
        steps, dt = self.ramp_steps(), self.scenario.plant_config.time_step
        for k in range(1, steps + 1):
            port.FixValue(plant_context, self.ramped_command(robot_command, k / steps))
            self._advance(context, dt, X_WO, stop_on_slip=False, trace=samples)
        port.FixValue(plant_context, self.hold_command(robot_command))
        self._advance(context, self.scenario.hold_test.settle_s, X_WO, stop_on_slip=False,
                      trace=samples)
        return context, X_WO

    def _direction(self, result: DirectionResult, settled, X_WO, direction, slip: bool,
                   traces, trace) -> float:
        """Fills one direction's result (hold, then ramp); returns sim time."""
        config = self.scenario.hold_test
        watch = self._released(settled, X_WO, direction, base=self._weight, rate=0.0,
                               duration=config.duration_s, stop_on_slip=True,
                               trace=self._new_trace(traces, f"hold {result.name}", trace))
        held_for = watch.elapsed
        result.held = not watch.slipped
        result.translation_m, result.rotation_deg = watch.translation, watch.rotation
        if not slip:
            return held_for
        ramp_time = config.max_force_n / config.ramp_rate_n_per_s
        ramp = self._released(settled, X_WO, direction, base=0.0,
                              rate=config.ramp_rate_n_per_s, duration=ramp_time,
                              stop_on_slip=True,
                              trace=self._new_trace(traces, f"ramp {result.name}", trace))
        result.slipped = ramp.slipped
        result.slip_force_n = ramp.resisted if ramp.slipped else config.max_force_n
        return held_for + ramp.elapsed

    def _released(self, settled, X_WO, direction, *, base, rate, duration, stop_on_slip,
                  trace) -> _Watch:
        """Runs a copy of the settled state with the object free under a load."""
        context = settled.Clone()
        self._object.Unlock(self._plant.GetMyMutableContextFromRoot(context))
        self.load.set_load(self.load.GetMyMutableContextFromRoot(context), direction=direction,
                           base=base, rate=rate, cap=self.scenario.hold_test.max_force_n,
                           start=context.get_time())
        return self._advance(context, duration, X_WO, stop_on_slip=stop_on_slip, trace=trace)

    def _advance(self, context, duration, X_WO, *, stop_on_slip, trace) -> _Watch:
        simulator = self._simulator
        simulator.reset_context(context)
        watch = _Watch(self, X_WO, stop_on_slip=stop_on_slip, trace=trace)
        simulator.set_monitor(watch)
        begin = context.get_time()
        simulator.Initialize()
        simulator.AdvanceTo(begin + duration)
        simulator.clear_monitor()
        watch.elapsed = context.get_time() - begin
        if watch.failure:
            raise HoldFailure(watch.failure)
        return watch

    @staticmethod
    def _new_trace(traces: list, label: str, wanted: bool) -> list | None:
        if not wanted:
            return None
        samples: list = []
        traces.append((label, samples))
        return samples


def final_grasp(runner, experiment: str) -> tuple[np.ndarray, np.ndarray]:
    """(robot positions, desired state) where a `trial.TrialRunner`'s last
    trial of `experiment` stopped: the inputs of `HoldTester.run`."""
    grasp = runner.diagram(experiment)
    context = runner.last_simulator.get_context()
    q = grasp.station.robot_positions(context).copy()
    return q, grasp.diagram.GetOutputPort("desired_state").Eval(context).copy()
