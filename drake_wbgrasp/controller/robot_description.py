"""What the controller knows of the robot, read from the station's model.

`describe_hand` reads the robot's tactile regions, palm pads, joints and
digits from the station's scene (`station.scene`, named by its robot's
`station.robots.RobotSpec`: never from the object) into the controller's
`HandDescription`; `describe_sides` gives one view of it per hand (a robot
with two hands: each view's palm, arm and closing joints are its own).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_wbgrasp.controller.hand_model import HandDescription
from drake_wbgrasp.station.kinematics import ActuatedKinematics
from drake_wbgrasp.station.object_geometry import box_vertices
from drake_wbgrasp.station.robots import scene_spec
from drake_wbgrasp.station.scene import Scene


def describe_hand(scene: Scene, kinematics: ActuatedKinematics, hand: int = 0
                  ) -> HandDescription:
    """The controller's knowledge of the robot, read from the model: every
    region, joint and finger; "the palm" is hand `hand`'s (the first)."""
    from pydrake.multibody.tree import JointIndex

    spec = scene_spec(scene)
    TACTILE_REGIONS = spec.tactile_regions
    PALM_BODY, PALM_PADS = spec.hands[hand].palm_body, spec.hands[hand].palm_pads
    ARM_JOINTS = {j for h in spec.hands for j in h.arm_joints}
    WRISTS = {j for h in spec.hands for j in h.wrist_joints}
    CLOSING_DIRECTION = spec.closing_direction
    DIGITS = {f"{h.name}:{finger}": digit for h in spec.hands for finger, digit in
              h.digits.items()}
    plant = scene.plant
    inspector = scene.scene_graph.model_inspector()
    names = kinematics.joint_names
    region_body_index = tuple(int(plant.GetBodyByName(scene.region_body[r]).index())
                              for r in TACTILE_REGIONS)
    palm = plant.GetBodyByName(PALM_BODY)
    pad_points, pad_faces = [], []
    for pad in PALM_PADS:
        geometry = scene.region_geometry[pad]
        if scene.region_body[pad] != PALM_BODY:
            raise ValueError(f"tactile region {pad!r}: must be on body {PALM_BODY!r}")
        X_BG = inspector.GetPoseInFrame(geometry)
        hx, hy, hz = np.asarray(inspector.GetShape(geometry).size()) / 2
        pad_points.append(X_BG.multiply(np.array([0.0, 0.0, hz])))
        pad_faces.append(X_BG.multiply(np.array(
            [[sx * hx, sy * hy, hz] for sx in (-1, 1) for sy in (-1, 1)]).T).T)
    corners = []
    for region in TACTILE_REGIONS:
        geometry = scene.region_geometry[region]
        shape = inspector.GetShape(geometry)
        half = np.asarray(shape.size()) / 2 if hasattr(shape, "size") else np.zeros(3)
        corners.append(inspector.GetPoseInFrame(geometry).multiply(box_vertices(half).T).T)
    # An actuated joint moves the bodies beyond it and beyond every joint
    # coupled to it (the palm cup drives the ring's metacarpal, a sibling
    # joint, through a coupler constraint: its guard must feel the ring too).
    joints = [plant.get_joint(JointIndex(i)) for i in range(plant.num_joints())]
    mask = np.zeros((len(names), len(TACTILE_REGIONS)), dtype=bool)
    for j in range(len(names)):
        driven = [JointIndex(int(joint.index())) for joint in joints
                  if joint.num_velocities() == 1
                  and kinematics.C[joint.velocity_start(), j] != 0.0]
        affected = {int(b) for b in plant.GetBodiesKinematicallyAffectedBy(driven)}
        for r, body_index in enumerate(region_body_index):
            mask[j, r] = body_index in affected
    return HandDescription(
        region_names=TACTILE_REGIONS,
        region_body_index=region_body_index,
        palm_body_index=int(palm.index()),
        palm_pads=(TACTILE_REGIONS.index(PALM_PADS[0]), TACTILE_REGIONS.index(PALM_PADS[1])),
        palm_pad_points=np.array(pad_points),
        palm_pad_faces=np.array(pad_faces),
        palm_grasp_pose=_palm_grasp_pose(plant),
        arm_mask=np.array([n in ARM_JOINTS for n in names]),
        wrist_mask=np.array([n in WRISTS for n in names]),
        closing_direction=np.array([CLOSING_DIRECTION.get(n, 0.0) for n in names]),
        joint_region_mask=mask,
        region_corners=tuple(corners),
        digits=tuple((tuple(names.index(j) for j in joints), TACTILE_REGIONS.index(tip))
                     for joints, tip in DIGITS.values()),
    )


def _palm_grasp_pose(plant) -> np.ndarray:
    """X_PG of the model's `palm_grasp` frame (the palm frame if absent)."""
    if not plant.HasFrameNamed("palm_grasp"):
        return np.eye(4)
    return plant.GetFrameByName("palm_grasp").GetFixedPoseInBodyFrame().GetAsMatrix4()


def describe_sides(scene: Scene, kinematics: ActuatedKinematics,
                   full: HandDescription) -> tuple[HandDescription, ...]:
    """One view of `full` (`describe_hand`) per hand of the robot: its palm
    and pads, its arm's joints (arm_mask, wrist_mask), its own hand joints'
    closing directions (the other hand's 0) and its own fingers; regions,
    bodies and the joint-region mask as in `full`."""
    spec = scene_spec(scene)
    names = kinematics.joint_names
    views = []
    for k, hand in enumerate(spec.hands):
        palm = describe_hand(scene, kinematics, k)
        tips = {full.region_names.index(tip) for _, tip in hand.digits.values()}
        own_closing = {j for j, _ in spec.closing_direction.items()
                       if j.startswith(hand.name + "_") or len(spec.hands) == 1}
        views.append(dataclasses.replace(
            palm,
            arm_mask=np.array([n in hand.arm_joints for n in names]),
            wrist_mask=np.array([n in hand.wrist_joints for n in names]),
            closing_direction=np.where([n in own_closing for n in names],
                                       full.closing_direction, 0.0),
            digits=tuple(d for d in full.digits if d[1] in tips)))
    return tuple(views)


def own_regions(side: HandDescription) -> np.ndarray:
    """(R,) the regions a hand's view (`describe_sides`) moves: those some
    joint of its own (arm or closing hand joint) moves."""
    own_joints = side.arm_mask | (side.closing_direction != 0)
    return side.joint_region_mask[own_joints].any(axis=0)
