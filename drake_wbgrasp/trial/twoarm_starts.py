"""A two-armed trial's start: the object's random pose in front of the chest
and both palms facing it from either side [paper section 4.3: "a humanoid
robot reaching toward a box"].

`sample_twoarm_condition` draws the start from the trial's own generator
(scenario seed, trial index); `trial_scenario` is the scenario with the
object at its drawn pose (the experimenter placing it: the plant welds it
there); `twoarm_start_configuration` poses both arms by inverse kinematics,
clear of the object. All of it reads the true object: this is the trial's
set-up, never the controller's knowledge.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.kinematics import solve_frame_pose
from drake_wbgrasp.station.object_geometry import object_geometry, object_pose
from drake_wbgrasp.station.robots import scene_spec
from drake_wbgrasp.trial.starts import START_MARGIN, START_RAISES, palm_seat_point

#: [ours] How far behind the object's rear a palm's wrist starts, m. On this
#: model the forearm's axis lies in the palm's plane and its sleeve is 3.5 cm
#: thick on each side of it: a wrist over the object's side holds the palm
#: off it on the sleeve. 1 cm behind the rear edge the sleeve (which ends at
#: the wrist) clears it, and the thenar pad (x 0.01-0.046 m in the palm
#: frame) still lies mostly over the side.
WRIST_BEHIND = 0.01


def sample_twoarm_condition(scenario: Scenario, trial: int) -> dict:
    """The trial's random start; depends only on (scenario.seed, trial): the
    object's offset (x, y, z, m) and turn about the vertical (degrees) from
    its scenario pose, and each palm's two tilts (degrees), uniformly
    within the robot config's ranges."""
    rng = np.random.default_rng([int(scenario.seed), int(trial)])
    robot = scenario.robot
    offset = [float(rng.uniform(-m, m)) for m in robot.object_offset_max]
    yaw = float(rng.uniform(-robot.object_yaw_deg_max, robot.object_yaw_deg_max))
    tilt = robot.start_tilt_deg_max
    initial = {"object_dx_m": offset[0], "object_dy_m": offset[1], "object_dz_m": offset[2],
               "object_yaw_deg": yaw}
    for side in ("right", "left"):
        initial[f"{side}_tilt_x_deg"] = float(rng.uniform(-tilt, tilt))
        initial[f"{side}_tilt_y_deg"] = float(rng.uniform(-tilt, tilt))
    return initial


def trial_scenario(scenario: Scenario, initial: dict) -> Scenario:
    """The scenario with its object moved to the trial's pose: offset in
    the world, turned about the world's vertical by object_yaw_deg."""
    shape = scenario.object
    position = [p + initial[f"object_d{axis}_m"] for p, axis in zip(shape.position, "xyz")]
    R = RotationMatrix.MakeZRotation(math.radians(initial["object_yaw_deg"])).multiply(
        RotationMatrix(RollPitchYaw(np.radians(shape.rpy_deg))))
    rpy = [math.degrees(a) for a in RollPitchYaw(R).vector()]
    return dataclasses.replace(scenario, object=dataclasses.replace(
        shape, position=position, rpy_deg=rpy))


def side_palm_pose(scenario: Scenario, side: int, initial: dict, p_PS: np.ndarray,
                   name: str) -> RigidTransform:
    """Palm `side`'s start pose X_WP [ours]: its seat point S beside the
    object along its frame's y, beyond the object's reach that way by the
    robot's start clearance (the right hand, side 0, on O's -y; the left on
    +y), the palm's normal toward the object, its fingers along O's x (the
    object's depth, away from the chest) and its thumb up (as a person
    holds a box from its sides), the wrist WRIST_BEHIND behind the object's
    rear (its reach along O's -x; with the robot's start_wrist_rear false,
    S level with the object's centre instead), then tilted by the palm's
    two tilts."""
    X_WO = object_pose(scenario.object)
    R_WO = X_WO.rotation()
    sign = -1.0 if side == 0 else 1.0
    y_O = np.asarray(R_WO.col(1))
    z_G = -sign * y_O
    x_G = np.asarray(R_WO.col(0))
    R_WG = RotationMatrix(np.column_stack([x_G, np.cross(z_G, x_G), z_G])).multiply(
        RotationMatrix.MakeXRotation(math.radians(initial[f"{name}_tilt_x_deg"]))).multiply(
        RotationMatrix.MakeYRotation(math.radians(initial[f"{name}_tilt_y_deg"])))
    geometry = object_geometry(scenario.object)
    reach = geometry.top_height(np.array([0.0, 1.0, 0.0]))
    rear = geometry.top_height(np.array([-1.0, 0.0, 0.0]))
    along = float(p_PS[0]) - rear - WRIST_BEHIND if scenario.robot.start_wrist_rear else 0.0
    p_WS = (X_WO.translation() + sign * (reach + scenario.robot.start_clearance) * y_O
            + along * x_G)
    return RigidTransform(R_WG, p_WS - R_WG.multiply(p_PS))


#: [ours] The IK seeds a side's start tries (shoulder pitch, elbow, wrist
#: pitch, rad; the other arm joints 0): with the palm beside the object the
#: forearm's sleeve can lie against it, and where the arm goes depends on the
#: seed. Each side keeps the seed whose start leaves its arm's sleeves
#: farthest from the object (their least signed distance, counted up to
#: SLEEVE_CLEARANCE; the first of equals; the hand's own regions are then
#: raised clear with the palm, `twoarm_start_configuration`).
IK_SEEDS = tuple((pitch, elbow, wrist) for wrist in (0.5, 1.0, -0.5, -1.0)
                 for elbow in (2.0, 1.5, 2.5) for pitch in (-0.5, -1.0))
#: [ours] Sleeves this far from the object or farther are clear enough, m.
SLEEVE_CLEARANCE = 0.05


def _clearance(station, context, names) -> float:
    """The least signed distance of the named robot geometry to the object
    at the station's configuration in context, m (SLEEVE_CLEARANCE at most)."""
    query = station.query_object(context)
    inspector = query.inspector()
    least = SLEEVE_CLEARANCE
    for pair in query.ComputeSignedDistancePairwiseClosestPoints(SLEEVE_CLEARANCE):
        for geometry in (pair.id_A, pair.id_B):
            if inspector.GetName(geometry).split("::")[-1] in names:
                least = min(least, pair.distance)
    return least


def _depths(station, context, kin, qa) -> dict:
    """Robot geometry name -> how deep it is inside the object at qa, m; a
    pair of geometries neither of which can move (the object held against
    the chest on physics) is not the start's to clear."""
    station.set_robot_positions(context, kin.full_positions(qa))
    query = station.query_object(context)
    inspector = query.inspector()
    plant = kin.plant

    def anchored(geometry) -> bool:
        return plant.IsAnchored(plant.GetBodyFromFrameId(inspector.GetFrameId(geometry)))

    depths = {}
    for pair in query.ComputePointPairPenetration():
        if anchored(pair.id_A) and anchored(pair.id_B):
            continue
        for geometry in (pair.id_A, pair.id_B):
            name = inspector.GetName(geometry).split("::")[-1]
            depths[name] = max(depths.get(name, 0.0), pair.depth)
    return depths


def _side_start(grasp, hand, view, X_WP, qa, context, scratch) -> np.ndarray:
    """Side `hand`'s arm at palm pose X_WP: the clearest of IK_SEEDS."""
    kin, station = grasp.kinematics, grasp.station
    frame = kin.plant.GetFrameByName(hand.palm_body)
    best, best_clearance = None, -np.inf
    sleeves = [r for r in hand.regions if r.endswith("_sleeve")]
    for pitch, elbow, wrist in IK_SEEDS:
        seed = qa.copy()
        for joint in hand.arm_joints:
            seed[kin.joint_names.index(joint)] = 0.0
        for suffix, value in (("shoulder_pitch", pitch), ("elbow", elbow),
                              ("wrist_pitch", wrist)):
            seed[kin.joint_names.index(f"{hand.name}_{suffix}")] = value
        solved, residual = solve_frame_pose(kin, scratch, frame, X_WP, seed, view.arm_mask)
        if residual > 1e-4:
            continue
        station.set_robot_positions(context, kin.full_positions(solved))
        clearance = _clearance(station, context, sleeves)
        if clearance > best_clearance:
            best, best_clearance = solved, clearance
        if best_clearance >= SLEEVE_CLEARANCE:
            break  # none after it can be clearer
    if best is None:
        raise RuntimeError(f"{hand.name} palm's start pose unreachable from every IK seed")
    return best


def twoarm_start_configuration(grasp, scenario: Scenario, initial: dict,
                               context) -> tuple[np.ndarray, float]:
    """Both arms' start (actuated positions, by inverse kinematics of each
    palm on its own arm's joints, `_side_start`) and how far the palms were
    raised along their normals to clear the object, m
    (`starts.START_MARGIN`). Leaves the station's robot positions in
    `context` at the start.

    Raises:
        RuntimeError: a palm's start is out of reach, or the robot still
            intersects the object after START_RAISES raises.
    """
    kin, station = grasp.kinematics, grasp.station
    spec = scene_spec(station.scene)
    geometry = object_geometry(scenario.object)
    radius = geometry.seat_radius(np.array([1.0, 0.0, 0.0]))
    poses = []
    for k, (hand, view) in enumerate(zip(spec.hands, grasp.sides, strict=True)):
        p_PS = palm_seat_point(view.palm_pad_faces, radius)
        poses.append(side_palm_pose(scenario, k, initial, p_PS, hand.name))
    scratch = kin.plant.CreateDefaultContext()
    raised = 0.0
    qa = grasp.preshape.copy()
    for _ in range(START_RAISES + 1):
        for hand, view, X_WP in zip(spec.hands, grasp.sides, poses, strict=True):
            qa = _side_start(grasp, hand, view, X_WP, qa, context, scratch)
        depth = max(_depths(station, context, kin, qa).values(), default=0.0)
        if depth <= 0.0:
            return qa, raised
        lift = depth + START_MARGIN
        raised += lift
        poses = [RigidTransform(X.rotation(), X.translation() - lift * X.rotation().col(2))
                 for X in poses]
    raise RuntimeError(f"start pose intersects the object after raising the palms "
                       f"{raised * 1000:.1f} mm")
