"""How fast the robot's geometry can move: bounds that hold in every
configuration, for the kinematic world's guarded motions
(`contact_oracle.ContactOracle.advance`: an increment moves no corner of a
geometry farther along its path than the geometry's clearance).
"""

from __future__ import annotations

import numpy as np

from drake_wbgrasp.station.object_geometry import box_vertices
from drake_wbgrasp.station.robots import scene_spec


def _joint_of_child(plant) -> dict:
    """Body index -> the joint whose child it is."""
    return {plant.get_joint(j).child_body().index(): plant.get_joint(j)
            for j in plant.GetJointIndices()}


def _origin(frame) -> np.ndarray:
    return np.asarray(frame.GetFixedPoseInBodyFrame().translation())


def corner_bounds(scene, kinematics, geometries) -> tuple:
    """Configuration-free bounds on how fast robot geometry's corners move.

    Walking from a geometry's body to the root, the distance from a joint's
    axis to the geometry's farthest corner is at most the sum of the link
    offsets between them (triangle inequality, whatever the joints between
    are at). A hand joint's lever on a geometry is that bound summed over
    the joints it drives (itself and its coupled joints, times their
    ratios); the arm's joints (those on the palm's way to the root) are
    bounded instead from the palm's twist and each geometry's reach from
    the palm's origin (the same bound from the palm's frame). With several
    hands, each arm's joints are bounded so for the geometry beyond its own
    palm; geometry on an arm itself (a sleeve) is bounded by the levers.

    Returns:
        (levers (J, G) m/rad, 0 for arm joints on geometry beyond their
        palm; arms (S, J) bool, each hand's arm joints; reach (G,) m; the
        palms' body frames (S); side (G,) the hand whose palm carries each
        geometry, -1 for none).
    """
    plant = scene.plant
    inspector = scene.scene_graph.model_inspector()
    parent_joint = _joint_of_child(plant)
    palms = [plant.GetBodyByName(hand.palm_body) for hand in scene_spec(scene).hands]
    drives: dict[str, list[tuple[int, float]]] = {}
    for column, joint in enumerate(kinematics.actuated_joints):
        drives.setdefault(joint.name(), []).append((column, 1.0))
    for coupled, driver, ratio, _ in kinematics.coupling:
        column = kinematics.joint_names.index(driver)
        drives.setdefault(coupled, []).append((column, abs(ratio)))
    levers = np.zeros((kinematics.num_actuated, len(geometries)))
    reach = np.zeros(len(geometries))
    side = np.full(len(geometries), -1)
    arm_joints = []
    for palm in palms:
        arm_joints.append(set())
        body = palm
        while body.index() in parent_joint:
            joint = parent_joint[body.index()]
            arm_joints[-1].add(joint.name())
            body = joint.parent_body()
    palm_side = {palm.index(): s for s, palm in enumerate(palms)}
    for g, geometry in enumerate(geometries):
        frame_id = inspector.GetFrameId(geometry)
        body = plant.GetBodyFromFrameId(frame_id)
        shape = inspector.GetShape(geometry)
        half = np.asarray(shape.size()) / 2 if hasattr(shape, "size") else np.zeros(3)
        corners = inspector.GetPoseInFrame(geometry).multiply(box_vertices(half).T).T
        # Up the tree: `chain` bounds the distance from `point` (a joint's
        # origin in this body, or the corners) to the farthest corner.
        point, chain, on_palm = corners, 0.0, False
        while body.index() in parent_joint:
            joint = parent_joint[body.index()]
            if body.index() in palm_side:
                on_palm = True
                side[g] = palm_side[body.index()]
                reach[g] = chain + float(np.linalg.norm(np.atleast_2d(point), axis=1).max())
            here = _origin(joint.frame_on_child())
            distance = chain + float(np.linalg.norm(np.atleast_2d(point) - here, axis=1).max())
            if not on_palm or joint.name() not in arm_joints[side[g]]:
                for column, ratio in drives.get(joint.name(), ()):
                    levers[column, g] += ratio * distance
            chain, point = distance, _origin(joint.frame_on_parent())
            body = joint.parent_body()
    arms = np.array([[j.name() in joints for j in kinematics.actuated_joints]
                     for joints in arm_joints])
    return levers, arms, reach, [palm.body_frame() for palm in palms], side
