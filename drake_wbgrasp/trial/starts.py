"""A trial's start: the random initial condition and the pose it puts the
robot in [paper section 5: "the hand in a random orientation above" the
object].

`sample_initial_condition` draws the start from the trial's own generator
(scenario seed, trial index); `start_configuration` poses the robot there by
inverse kinematics, clear of the object. Both read the true object: this is
the experimenter placing the robot, never the controller's knowledge.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.kinematics import solve_frame_pose
from drake_wbgrasp.station.object_geometry import object_geometry, object_pose
from drake_wbgrasp.station.scene import PALM_BODY

# [ours] The IK seed: elbow bent, hand below the shoulder, palm down.
_IK_SEED = {"shoulder_pitch": -1.0, "elbow": 2.0, "wrist_pitch": 0.5}
# [ours] A start whose robot geometry intersects the object (a tilt or an
# offset can put a palm pad's edge below the object's top) is raised along
# the palm's normal by the depth plus this margin, m, until nothing
# intersects; at most START_RAISES times (docs/tuning.md, "Starts"). The
# depth is the scene graph's point pair's (for a mesh, its convex hull's:
# the start clears the hull).
START_MARGIN = 0.005
START_RAISES = 5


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


def ik_seed(grasp) -> np.ndarray:
    """The start's inverse-kinematics seed: the hand's preshape, the arm
    bent (`_IK_SEED`)."""
    seed = grasp.preshape.copy()
    for name, value in _IK_SEED.items():
        seed[grasp.kinematics.joint_names.index(name)] = value
    return seed


def start_configuration(grasp, scenario: Scenario, initial: dict,
                        context) -> tuple[np.ndarray, float]:
    """The start's actuated joint positions (inverse kinematics) and how far
    the palm was raised along its normal to clear the object, m (see
    START_MARGIN). Leaves the station's robot positions in `context` (a
    context of `grasp.diagram`) at the start.

    Raises:
        RuntimeError: the start pose is out of reach, or still intersects the
            object after START_RAISES raises.
    """
    kin, station = grasp.kinematics, grasp.station
    plant = kin.plant
    X_PG = RigidTransform(grasp.hand.palm_grasp_pose)
    p_PS = palm_seat_point(grasp.hand.palm_pad_faces, start_seat_radius(scenario), X_PG)
    X_WP = start_palm_pose(scenario, initial, p_PS, X_PG.rotation())
    seed = ik_seed(grasp)
    scratch = plant.CreateDefaultContext()
    raised = 0.0
    for _ in range(START_RAISES + 1):
        qa, residual = solve_frame_pose(kin, scratch, plant.GetFrameByName(PALM_BODY),
                                        X_WP, seed, grasp.hand.arm_mask)
        if residual > 1e-4:
            raise RuntimeError(f"start pose unreachable (IK residual {residual:.3g})")
        station.set_robot_positions(context, kin.full_positions(qa))
        query = station.query_object(context)
        depth = max((pair.depth for pair in query.ComputePointPairPenetration()), default=0.0)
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
