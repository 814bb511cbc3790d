"""One trial: a seeded random start, N probes, the probe records back.

`TrialRunner` builds each experiment's diagram once and reuses it: a trial
only makes a fresh context. Trials never raise: a failure comes back as a
`TrialResult` with status "failed" and the reason.
"""

from __future__ import annotations

import dataclasses
import math
import time
import traceback

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator, SimulatorStatus

from drake_wbgrasp import outcome
from drake_wbgrasp.diagram import EXPERIMENTS, GraspDiagram, build_grasp_diagram
from drake_wbgrasp.kinematics import solve_frame_pose
from drake_wbgrasp.logger import JOINT_LIMIT_TOLERANCE
from drake_wbgrasp.object_geometry import object_geometry, object_pose
from drake_wbgrasp.scenario import Scenario
from drake_wbgrasp.scene import PALM_BODY

# [ours] The IK seed: elbow bent, hand below the shoulder, palm down.
_IK_SEED = {"shoulder_pitch": -1.0, "elbow": 2.0, "wrist_pitch": 0.5}
# [ours] A trial may take at most this much sim time per probe before it is
# stopped as stuck, s.
MAX_SIM_TIME_PER_PROBE = 4.0
# [ours] A start whose robot geometry intersects the object (a tilt or an
# offset can put a palm pad's edge below the cylinder's top even with the
# groove 1.5 cm above it: 4 of the 80 starts of seeds 0 and 1, up to 4 mm)
# is raised along the palm's normal by the depth plus this margin, m, until
# nothing intersects; at most START_RAISES times. The depth is the scene
# graph's point pair's (for a mesh, its convex hull's: the start clears the
# hull).
START_MARGIN = 0.005
START_RAISES = 5
# The simulation is advanced in chunks of this much sim time, s, with the
# physics invariants checked between chunks.
CHUNK = 0.25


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
        physics: invariants measured over the trial.
        probes: one dict per probe (see `logger.probe_row`).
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


def sample_initial_condition(scenario: Scenario, trial: int) -> dict:
    """The trial's random start; depends only on (scenario.seed, trial)."""
    rng = np.random.default_rng([int(scenario.seed), int(trial)])
    start = scenario.robot_start
    low, high = start.yaw_deg_range
    return {
        "yaw_deg": float(rng.uniform(low, high)),
        "tilt_x_deg": float(rng.uniform(-start.tilt_deg_max, start.tilt_deg_max)),
        "tilt_y_deg": float(rng.uniform(-start.tilt_deg_max, start.tilt_deg_max)),
        "offset_along_m": float(rng.uniform(-start.offset_along_axis_max,
                                            start.offset_along_axis_max)),
        "offset_across_m": float(rng.uniform(-start.offset_across_axis_max,
                                             start.offset_across_axis_max)),
    }


def start_directions(X_WO: RigidTransform) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(top, across, along), world unit vectors of a start: `top` is the
    world's up made perpendicular to the object's axis (O's z; straight up
    when the axis is horizontal, as by default), `along` the axis and
    `across` = along x top. A vertical axis: top is up, along O's y."""
    axis = X_WO.rotation().col(2)
    up = np.array([0.0, 0.0, 1.0])
    top = up - (up @ axis) * axis
    if np.linalg.norm(top) < 1e-6:
        # The axis is vertical: the palm comes down on the object's end.
        along = np.array(X_WO.rotation().col(1))
        along = along - (along @ up) * up
        along /= np.linalg.norm(along)
        return up, np.cross(along, up), along
    top /= np.linalg.norm(top)
    return top, np.cross(axis, top), axis


def start_palm_pose(scenario: Scenario, initial: dict, p_PS: np.ndarray,
                    R_PG: RotationMatrix | None = None) -> RigidTransform:
    """The palm pose X_WP of a start: the palm's seat point S above the
    object's top (`start_directions`; how far the object reaches that way:
    `object_geometry.top_height`, plus the clearance), the palm's grasp
    frame G (its z the direction the palm faces an object, its y across the
    palm; R_PG, identity: the palm frame) facing down with its x across the
    object's axis, turned by the sampled yaw and tilts.

    Uses the true object's pose and shape: this sets up the trial, it is not
    the controller's knowledge.
    """
    X_WO = object_pose(scenario.object)
    top, across, along = start_directions(X_WO)
    z_G = -top
    x_G = across
    R_nominal = RotationMatrix(np.column_stack([x_G, np.cross(z_G, x_G), z_G]))
    R_WG = (RotationMatrix(_axis_angle(top, math.radians(initial["yaw_deg"])))
            .multiply(R_nominal)
            .multiply(RotationMatrix.MakeXRotation(math.radians(initial["tilt_x_deg"])))
            .multiply(RotationMatrix.MakeYRotation(math.radians(initial["tilt_y_deg"]))))
    R_WP = R_WG.multiply(R_PG.inverse()) if R_PG is not None else R_WG
    height = object_geometry(scenario.object).top_height(
        X_WO.rotation().inverse().multiply(top))
    p_WS = (X_WO.translation() + (height + scenario.robot_start.clearance) * top
            + initial["offset_along_m"] * along + initial["offset_across_m"] * across)
    return RigidTransform(R_WP, p_WS - R_WP.multiply(p_PS))


def start_seat_radius(scenario: Scenario) -> float:
    """The radius `palm_seat_point` seats the palm for: the object's radius
    of curvature under the palm where it has one (cylinder, capsule,
    sphere), for a box or a mesh half its bounding width across the palm at
    the nominal start (`object_geometry`)."""
    X_WO = object_pose(scenario.object)
    _, across, _ = start_directions(X_WO)
    return object_geometry(scenario.object).seat_radius(
        X_WO.rotation().inverse().multiply(across))


def palm_seat_point(pad_faces: np.ndarray, radius: float, X_PG: RigidTransform | None = None,
                    samples: int = 12) -> np.ndarray:
    """Where on the palm a cylinder of `radius` lying across it (its axis
    along the grasp frame's y) touches both palm pads at once when lowered
    along the grasp frame's z, P frame, m [ours]. For another object,
    `start_seat_radius` says which radius stands for it.

    The trial's set-up places this point above the object's top: lowered
    along the palm's normal, an object there meets the two palmar contacts
    together (on a palm whose pads stand at different heights, as the
    Robonaut's thenar crest and finger base do, the pads' midpoint would
    meet the higher pad alone). In the palm's xz plane, h_k(x) is the
    height of the cylinder's axis when, lowered at x, it first touches pad k
    (sampled over the pad's face); the seat is where h_0 = h_1 (bisection
    from the first pad's centre to the second's far edge), at the
    cylinder's lowest point there; where no place touches both at once, the
    end of that range that comes closest. Uses the true
    radius: this sets up the trial, it is not the controller's knowledge.

    Args:
        pad_faces: (2, 4, 3) the corners of the two pads' faces, P, m.
        radius: the object's radius, m.
        X_PG: the palm's grasp frame in P (identity: the palm frame).

    Returns:
        (3,) the seat point in P, m.
    """
    X_GP = X_PG.inverse() if X_PG is not None else RigidTransform()
    pad_faces = np.array([X_GP.multiply(face.T).T for face in pad_faces])
    grids = []
    weights = np.linspace(0.0, 1.0, samples)
    for face in pad_faces:
        a, b, c = face[0], face[1], face[2]  # corners (-,-), (-,+), (+,-)
        grids.append(np.array([a + u * (c - a) + v * (b - a) for u in weights for v in weights]))

    def height(points: np.ndarray, x: float) -> float:
        gap = np.abs(points[:, 0] - x)
        inside = gap < radius
        if not inside.any():
            return -np.inf
        return float(np.max(points[inside, 2] + np.sqrt(radius**2 - gap[inside] ** 2)))

    # From the first pad's centre out to the far edge of the second: the
    # higher pad is met first at one end, the other at the other end.
    lo = float(grids[0][:, 0].mean())
    hi = float(grids[1][:, 0].max()) if grids[1][:, 0].mean() > lo else float(grids[1][:, 0].min())
    f_lo = height(grids[0], lo) - height(grids[1], lo)
    f_hi = height(grids[0], hi) - height(grids[1], hi)
    if (f_hi > 0) == (f_lo > 0):
        # No place touches both at once (a large object on a palm whose
        # pads differ in height): the end of the range that comes closest.
        lo = hi = hi if abs(f_hi) < abs(f_lo) else lo
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        f_mid = height(grids[0], mid) - height(grids[1], mid)
        if (f_mid > 0) == (f_lo > 0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    x = 0.5 * (lo + hi)
    axis_height = max(height(grids[0], x), height(grids[1], x))
    y = float(np.mean([grid[:, 1].mean() for grid in grids]))
    return (X_GP.inverse()).multiply(np.array([x, y, axis_height - radius]))


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    from pydrake.common.eigen_geometry import AngleAxis

    return AngleAxis(angle, axis / np.linalg.norm(axis)).rotation()


class TrialRunner:
    """Runs trials of a scenario, reusing one diagram per experiment."""

    def __init__(self, scenario: Scenario, *, meshcat=None, log_commands: bool = False):
        self.scenario = scenario
        self._meshcat = meshcat
        self._log_commands = log_commands
        self._diagrams: dict[str, GraspDiagram] = {}
        #: The Simulator of the last trial (for notebooks and the bench to
        #: inspect where it stopped); None before a trial or if it failed early.
        self.last_simulator = None
        self._hold_tester = None

    def diagram(self, experiment: str) -> GraspDiagram:
        if experiment not in self._diagrams:
            self._diagrams[experiment] = build_grasp_diagram(
                self.scenario, experiment, meshcat=self._meshcat,
                log_commands=self._log_commands)
        return self._diagrams[experiment]

    def initial_configuration(self, grasp: GraspDiagram, initial: dict, context) -> np.ndarray:
        """Actuated joint positions of the start (inverse kinematics)."""
        return self.start_configuration(grasp, initial, context)[0]

    def start_configuration(self, grasp: GraspDiagram, initial: dict,
                            context) -> tuple[np.ndarray, float]:
        """The start's actuated joint positions (inverse kinematics) and how
        far the palm was raised along its normal to clear the object, m (see
        START_MARGIN; the true geometry is read here, where the experimenter
        places the robot, never by the controller). Leaves the plant's
        positions in `context` at the start."""
        plant, kin = grasp.scene.plant, grasp.kinematics
        X_PG = RigidTransform(grasp.hand.palm_grasp_pose)
        p_PS = palm_seat_point(grasp.hand.palm_pad_faces, start_seat_radius(self.scenario),
                               X_PG)
        X_WP = start_palm_pose(self.scenario, initial, p_PS, X_PG.rotation())
        seed = grasp.preshape.copy()
        for name, value in _IK_SEED.items():
            seed[kin.joint_names.index(name)] = value
        plant_context = plant.GetMyMutableContextFromRoot(context)
        scene_graph = grasp.scene.scene_graph
        query_port = scene_graph.get_query_output_port()
        raised = 0.0
        for _ in range(START_RAISES + 1):
            qa, residual = solve_frame_pose(kin, plant_context, plant.GetFrameByName(PALM_BODY),
                                            X_WP, seed, grasp.hand.arm_mask)
            if residual > 1e-4:
                raise RuntimeError(f"start pose unreachable (IK residual {residual:.3g})")
            plant.SetPositions(plant_context, grasp.scene.robot, kin.full_positions(qa))
            query = query_port.Eval(scene_graph.GetMyContextFromRoot(context))
            depth = max((pair.depth for pair in query.ComputePointPairPenetration()),
                        default=0.0)
            if depth <= 0.0:
                return qa, raised
            lift = depth + START_MARGIN
            raised += lift
            # The palm's grasp normal points at the object: back off against it.
            normal = X_WP.rotation().multiply(grasp.hand.palm_normal)
            X_WP = RigidTransform(X_WP.rotation(), X_WP.translation() - lift * normal)
            seed = qa
        raise RuntimeError(f"start pose intersects the object after raising the palm "
                           f"{raised * 1000:.1f} mm")

    def run(self, experiment: str, trial: int) -> TrialResult:
        """One trial; never raises."""
        start = time.perf_counter()
        self.last_simulator = None
        initial = sample_initial_condition(self.scenario, trial)
        rows: list = []
        outcome: dict = {}
        physics = {"max_penetration_m": float("nan"), "min_joint_limit_margin_rad": float("nan"),
                   "untracked_contacts": 0}
        try:
            if experiment not in EXPERIMENTS and experiment != "convergence":
                raise ValueError(f"experiment: {experiment!r}: must be one of {EXPERIMENTS}")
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
            from drake_wbgrasp.hold_test import HoldTester, final_grasp

            if self._hold_tester is None:
                self._hold_tester = HoldTester(self.scenario)
            result.update(self._hold_tester.run(*final_grasp(self, experiment)).as_row())
        return result

    def _simulate(self, experiment: str, initial: dict):
        grasp = self.diagram(experiment)
        diagram, plant, kin = grasp.diagram, grasp.scene.plant, grasp.kinematics
        context = diagram.CreateDefaultContext()
        qa, raised = self.start_configuration(grasp, initial, context)
        initial["start_raise_m"] = raised
        plant_context = plant.GetMyMutableContextFromRoot(context)
        plant.SetPositions(plant_context, grasp.scene.robot, kin.full_positions(qa))
        grasp.controller.set_initial_command(
            grasp.controller.GetMyMutableContextFromRoot(context), qa)
        simulator = Simulator(diagram, context)
        self.last_simulator = simulator
        simulator.Initialize()
        probes = self.scenario.experiment.probes
        t_max = MAX_SIM_TIME_PER_PROBE * probes
        logger_context = grasp.logger.GetMyContextFromRoot(context)
        lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        min_margin = math.inf
        while True:
            status = simulator.AdvanceTo(min(context.get_time() + CHUNK, t_max))
            q = plant.GetPositions(plant_context)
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
            if not np.all(np.isfinite(plant.GetPositionsAndVelocities(plant_context))):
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
