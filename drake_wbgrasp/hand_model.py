"""What the controller knows of the robot, and its kinematic helpers.

`HandDescription` is read from the model once (never from the object);
`HandKinematics` keeps a scratch plant context at the measured configuration
and answers the controller's kinematic questions: where a body point is, the
tactile regions' corners, the palm's pose, and one resolved-motion-rate step
on the augmented Jacobian of paper eq. 4.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from pydrake.multibody.tree import BodyIndex

from drake_wbgrasp.kinematics import ActuatedKinematics, damped_least_squares
from drake_wbgrasp.probe import MotionTarget

# [ours] Resolved-rate motions move contact points no faster than this, m/s:
# 1 mm per 10 ms step, far under half a phalanx's thickness (faster closing
# tunnels: docs/performance.md).
MAX_POINT_SPEED = 0.10


@dataclasses.dataclass(frozen=True)
class HandDescription:
    """What the controller knows of the robot (never of the object).

    Attributes:
        region_names: the tactile regions, in the sensor's order.
        region_body_index: body index of each region.
        palm_body_index: the palm's body index.
        palm_pads: indices (into region_names) of the two palm pads.
        palm_pad_points: (2, 3) the centres of the pads' object-facing
            surfaces in the palm frame, m.
        palm_pad_faces: (2, 4, 3) the corners of each pad's object-facing
            face in the palm frame, m.
        palm_grasp_pose: (4, 4) the palm's grasp frame G in the palm frame:
            its z is the direction the palm faces an object (the palm
            approaches and lifts along it).
        arm_mask: (J,) bool, actuated joints of the arm.
        closing_direction: (J,) +1/-1 the direction each hand joint closes,
            0 for joints that do not close (arm, finger yaw).
        joint_region_mask: (J, R) bool, joint j moves region r.
        region_corners: per region, the (8, 3) corners of its box in its
            body's frame, m (the geometry's origin, 8 times, if not a box).
        digits: per finger, (its closing joints base first, its tip region),
            as indices into the actuated joints and the regions.
    """

    region_names: tuple[str, ...]
    region_body_index: tuple[int, ...]
    palm_body_index: int
    palm_pads: tuple[int, int]
    palm_pad_points: np.ndarray
    palm_pad_faces: np.ndarray
    palm_grasp_pose: np.ndarray
    arm_mask: np.ndarray
    closing_direction: np.ndarray
    joint_region_mask: np.ndarray
    region_corners: tuple = ()
    digits: tuple = ()

    @property
    def palm_normal(self) -> np.ndarray:
        """(3,) the palm's grasp normal in the palm frame."""
        return np.asarray(self.palm_grasp_pose)[:3, 2]


def corner_levers(kinematics: ActuatedKinematics, context, hand: HandDescription,
                  qa: np.ndarray) -> np.ndarray:
    """(J, R, 8): how fast each tactile region's corner moves per unit rate
    of each closing joint (through its couplers) at configuration qa, m/rad;
    0 for joints that do not close."""
    plant = kinematics.plant
    plant.SetPositions(context, kinematics.robot, kinematics.full_positions(qa))
    corners = np.array(hand.region_corners, dtype=float)
    levers = np.zeros((kinematics.num_actuated, *corners.shape[:2]))
    closing = np.flatnonzero(hand.closing_direction)
    for r, body_index in enumerate(hand.region_body_index):
        frame = plant.get_body(BodyIndex(body_index)).body_frame()
        J = kinematics.points_jacobian(context, frame, corners[r])
        speeds = np.linalg.norm(J[:, closing].reshape(len(corners[r]), 3, -1), axis=1)
        levers[closing, r, :] = speeds.T
    return levers


def closing_levers(kinematics: ActuatedKinematics, context, hand: HandDescription,
                   qa: np.ndarray) -> np.ndarray:
    """Per actuated joint, the fastest a tactile region's corner moves per
    unit rate of that joint (through its couplers) at configuration qa, m/rad;
    0 for joints that do not close."""
    return corner_levers(kinematics, context, hand, qa).max(axis=(1, 2))


class HandKinematics:
    """Kinematics of the hand-arm in a scratch context of its own.

    The scratch context holds the measured configuration of the current tick
    (`measure` stores it, the first query applies it), or a configuration a
    caller set with `set_configuration`. Nothing in it outlives a tick.
    """

    def __init__(self, kinematics: ActuatedKinematics, hand: HandDescription, *,
                 damping: float, period: float):
        self.kin = kinematics
        self.plant = kinematics.plant
        self.hand = hand
        self.damping = damping
        self.period = period
        self.scratch = self.plant.CreateDefaultContext()
        self._pending = None
        self._measured = None
        self._hand_levers, self._reach = None, 0.0
        self._bodies = {i: self.plant.get_body(BodyIndex(i)) for i in
                        set(hand.region_body_index) | {hand.palm_body_index}}
        self._region_frames = [self._bodies[b].body_frame() for b in hand.region_body_index]
        corners = np.array(hand.region_corners, dtype=float)  # (R, 8, 3)
        self.corners_h = np.concatenate(  # homogeneous, (R, 8, 4)
            [corners, np.ones((*corners.shape[:2], 1))], axis=2)

    def measure(self, q: np.ndarray) -> None:
        """This tick's measured positions (applied on the first query)."""
        self._pending = q
        self._measured = q

    def sync(self) -> None:
        """Puts the measured positions into the scratch context."""
        if self._pending is not None:
            self.plant.SetPositions(self.scratch, self.kin.robot, self._pending)
            self._pending = None

    def set_configuration(self, qa: np.ndarray) -> None:
        """Puts actuated configuration qa into the scratch context."""
        self._pending = None
        self.plant.SetPositions(self.scratch, self.kin.robot, self.kin.full_positions(qa))

    def frame(self, body_index: int):
        return self._bodies[body_index].body_frame()

    def pose(self, body_index: int):
        """X_WB of a body in the scratch context."""
        return self.frame(body_index).CalcPoseInWorld(self.scratch)

    def point_world(self, body_index: int, p_BQ: np.ndarray) -> np.ndarray:
        return self.pose(body_index).multiply(p_BQ)

    def point_in_body(self, body_index: int, p_WQ: np.ndarray) -> np.ndarray:
        return self.pose(body_index).inverse().multiply(p_WQ)

    def palm_pose(self):
        return self.pose(self.hand.palm_body_index)

    def palm_normal_world(self) -> np.ndarray:
        """The palm's grasp normal in the world (scratch configuration)."""
        return self.palm_pose().rotation().multiply(self.hand.palm_normal)

    def palm_points(self) -> tuple[np.ndarray, ...]:
        """The palm's three reference points in its frame: both pads' and
        the origin (three points fix its pose)."""
        pads = self.hand.palm_pad_points
        return (pads[0], pads[1], np.zeros(3))

    def palm_targets(self, back: np.ndarray) -> tuple[MotionTarget, ...]:
        """The palm's three points at the scratch context's pose, moved by
        `back` (world, m): a resolved-rate target that fixes the palm's pose."""
        X_WP = self.palm_pose()
        return tuple(MotionTarget("palm", self.hand.palm_body_index, p, X_WP.multiply(p) + back)
                     for p in self.palm_points())

    def corners_world(self) -> np.ndarray:
        """(R, 8, 3) every tactile region's corners in the world at the
        scratch context's configuration, m."""
        poses = np.array([frame.CalcPoseInWorld(self.scratch).GetAsMatrix34()
                          for frame in self._region_frames])
        return np.einsum("rij,rkj->rki", poses, self.corners_h)

    def corners_at(self, qa: np.ndarray) -> np.ndarray:
        """`corners_world` at actuated configuration qa (leaves the scratch
        context there)."""
        self.set_configuration(qa)
        return self.corners_world()

    def points_jacobian(self, body_index: int, points: np.ndarray) -> np.ndarray:
        return self.kin.points_jacobian(self.scratch, self.frame(body_index), points)

    def resolved_rate(self, qa: np.ndarray, targets, mask: np.ndarray, gain: float,
                      lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, float, float]:
        """One resolved-rate step on the augmented Jacobian (paper eq. 4),
        each point's rate `gain` times its error, capped at MAX_POINT_SPEED.

        Returns:
            (new command, largest point error (m), joint speed (rad/s)).
        """
        rates, rows, worst = [], [], 0.0
        # Consecutive targets on one body share one pose and one Jacobian call.
        for body_index, group in itertools.groupby(targets, key=lambda g: g.body_index):
            group = list(group)
            X_WB = self.pose(body_index)
            points = np.array([target.p_BQ for target in group])
            for target, p_BQ in zip(group, points, strict=True):
                error = target.p_WQ_target - X_WB.multiply(p_BQ)
                worst = max(worst, math.sqrt(error @ error))
                rate = gain * error
                speed = math.sqrt(rate @ rate)
                if speed > MAX_POINT_SPEED:
                    rate *= MAX_POINT_SPEED / speed
                rates.append(rate)
            rows.append(self.points_jacobian(body_index, points))
        if not rows:
            return qa, 0.0, 0.0
        dq = self._solve(np.vstack(rows), np.concatenate(rates), mask)
        new = self.limit_corner_speed(qa, (qa + dq * self.period).clip(lower, upper))
        return new, worst, float(np.linalg.norm(dq[mask]))

    def point_velocity_step(self, qa: np.ndarray, points, velocities, mask: np.ndarray,
                            lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """One step that moves body points (body index, p_BQ) at the given
        world velocities, by damped least squares over the masked joints."""
        rows = [self.points_jacobian(b, np.array([p for _, p in group]))
                for b, group in itertools.groupby(points, key=lambda point: point[0])]
        dq = self._solve(np.vstack(rows), np.concatenate(velocities), mask)
        return self.limit_corner_speed(qa, (qa + dq * self.period).clip(lower, upper))

    def spatial_velocity_step(self, qa: np.ndarray, body_index: int, omega: np.ndarray,
                              v_origin: np.ndarray, mask: np.ndarray, lower: np.ndarray,
                              upper: np.ndarray) -> np.ndarray:
        """One step that gives a body the spatial velocity (omega, velocity
        of its origin), world, by damped least squares over the masked
        joints."""
        J = self.kin.frame_jacobian(self.scratch, self.frame(body_index))
        dq = self._solve(J, np.concatenate([omega, v_origin]), mask)
        palm = J if body_index == self.hand.palm_body_index else None
        return self.limit_corner_speed(qa, (qa + dq * self.period).clip(lower, upper), palm)

    def limit_corner_speed(self, qa: np.ndarray, new: np.ndarray,
                           palm_jacobian: np.ndarray | None = None) -> np.ndarray:
        """`new`, or a step from qa toward it short enough that no tactile
        corner moves faster than MAX_POINT_SPEED [ours]: a resolved-rate
        motion holds its target points to that speed, but a turn of the
        palm swings a straight finger's tip on a lever of 18 cm. The bound:
        the palm's twist (its origin's speed plus its turn rate times the
        farthest corner's reach) plus each hand joint's rate times its
        longest corner lever (`set_hand_levers`); one Jacobian call, none if
        the caller has the palm's at the same configuration."""
        step = new - qa
        if self._hand_levers is None or not np.any(step):
            return new
        if palm_jacobian is None:
            palm_jacobian = self.kin.frame_jacobian(self.scratch,
                                                    self.frame(self.hand.palm_body_index))
        twist = palm_jacobian @ step
        bound = (np.linalg.norm(twist[3:]) + np.linalg.norm(twist[:3]) * self._reach
                 + float(np.abs(step) @ self._hand_levers))
        allowed = MAX_POINT_SPEED * self.period
        if bound <= allowed:
            return new
        return qa + step * (allowed / bound)

    def set_hand_levers(self, qa: np.ndarray) -> None:
        """Works out, at configuration qa (the open preshape, where the
        fingers are straight and their levers longest), the farthest any
        tactile corner lies from the palm's origin and each hand joint's
        longest corner lever (m/rad; 0 for the arm's joints), for
        `limit_corner_speed`."""
        self.set_configuration(qa)
        X_PW = self.palm_pose().inverse()
        corners = self.corners_world().reshape(-1, 3)
        self._reach = float(np.linalg.norm(X_PW.multiply(corners.T).T, axis=1).max())
        levers = np.zeros(self.kin.num_actuated)
        hand = ~self.hand.arm_mask
        for r, body_index in enumerate(self.hand.region_body_index):
            J = self.points_jacobian(body_index, np.asarray(self.hand.region_corners[r]))
            speeds = np.linalg.norm(J.reshape(-1, 3, J.shape[1]), axis=1).max(axis=0)
            levers = np.maximum(levers, np.where(hand, speeds, 0.0))
        self._hand_levers = levers
        self._pending = self._measured

    def _solve(self, J: np.ndarray, task_rate: np.ndarray, mask: np.ndarray) -> np.ndarray:
        dq = np.zeros(self.kin.num_actuated)
        dq[mask] = damped_least_squares(J[:, mask], task_rate, self.damping)
        return dq
