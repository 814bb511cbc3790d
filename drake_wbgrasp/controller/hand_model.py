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
from typing import NamedTuple

import numpy as np
from pydrake.multibody.tree import BodyIndex

from drake_wbgrasp.controller.probe import MotionTarget
from drake_wbgrasp.station.kinematics import (
    ActuatedKinematics,
    damped_least_squares,
    keep_off_least_squares,
)

# [ours] Resolved-rate motions move contact points no faster than this, m/s:
# 1 mm per 10 ms step, far under half a phalanx's thickness (faster closing
# tunnels: docs/performance.md).
MAX_POINT_SPEED = 0.10


class RateStep(NamedTuple):
    """One resolved-rate step (`HandKinematics.resolved_rate`).

    Attributes:
        command: the new actuated command, rad.
        worst: the largest point error, measured, m.
        joint_speed: the speed of the joints' solved rates, rad/s.
        realisable: the part of the targets' error the step's command
            carries out (`HandKinematics._realisable`): the errors' norm
            where the targets can be met together, less toward a
            compromise or at a joint limit, m.
    """

    command: np.ndarray
    worst: float
    joint_speed: float
    realisable: float


@dataclasses.dataclass(frozen=True)
class CornerClearance:
    """Where each tactile corner stands to the object, as sensed, this tick.

    Attributes:
        corners_W: (R, 8, 3) every tactile corner, world, m (measured).
        speed: (R, 8) its speed allowance, m/s.
        normals: (R, 8, 3) the normal (into the object) of the sensed
            tangent plane nearest in front of it.
        keep_off: (R, 8) the corners within the margin of that plane, which
            may not move toward it (`HandKinematics.resolved_rate`).
    """

    corners_W: np.ndarray
    speed: np.ndarray
    normals: np.ndarray | None = None
    keep_off: np.ndarray | None = None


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
        wrist_mask: (J,) bool, the wrists' joints (a part of arm_mask);
            None: no joint is singled out as a wrist's.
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
    wrist_mask: np.ndarray | None = None

    @property
    def palm_normal(self) -> np.ndarray:
        """(3,) the palm's grasp normal in the palm frame."""
        return np.asarray(self.palm_grasp_pose)[:3, 2]


def space_joint_mask(space, hand: HandDescription) -> np.ndarray:
    """(J,) bool, the joints an opposition space may move to displace its
    contacts: the arm's joints proximal to the wrist where `move_arm`, the
    wrist's where `move_wrist` (`move_arm` where None), the hand's where
    `move_hand` (`opposition.OppositionSpace`); a `SpaceStage`: what any
    of its spaces may move."""
    if hasattr(space, "spaces"):
        return np.any([space_joint_mask(member, hand) for member in space.spaces], axis=0)
    arm = hand.arm_mask
    wrist = hand.wrist_mask if hand.wrist_mask is not None else np.zeros_like(arm)
    move_wrist = space.move_arm if space.move_wrist is None else space.move_wrist
    mask = np.zeros_like(arm)
    if space.move_arm:
        mask |= arm & ~wrist
    if move_wrist:
        mask |= wrist
    if space.move_hand:
        mask |= ~arm
    return mask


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
        self._corner_levers = None  # (J, R * 8), m/rad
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
                      lower: np.ndarray, upper: np.ndarray,
                      clearance: CornerClearance | None = None) -> RateStep:
        """One resolved-rate step on the augmented Jacobian (paper eq. 4),
        each point's rate `gain` times its error, capped at MAX_POINT_SPEED,
        then slowed by the corner-speed bound (`corner_scale`; with
        `clearance`, each corner's own allowance).

        Returns:
            the `RateStep`: the new command, the largest point error, the
            joints' speed and the realisable part of the error.
        """
        rates, rows, errors = [], [], []
        # Consecutive targets on one body share one pose and one Jacobian call.
        for body_index, group in itertools.groupby(targets, key=lambda g: g.body_index):
            group = list(group)
            X_WB = self.pose(body_index)
            points = np.array([target.p_BQ for target in group])
            for target, p_BQ in zip(group, points, strict=True):
                error = target.p_WQ_target - X_WB.multiply(p_BQ)
                size = math.sqrt(error @ error)
                rate = gain * error
                if gain * size > MAX_POINT_SPEED:
                    rate *= MAX_POINT_SPEED / (gain * size)
                errors.append(error)
                rates.append(rate)
            rows.append(self.points_jacobian(body_index, points))
        if not rows:
            return RateStep(qa, 0.0, 0.0, 0.0)
        J, rate = np.vstack(rows), np.concatenate(rates)
        keep_off = self._keep_off_rows(clearance)
        dq = self._solve(J, rate, mask, keep_off)
        # A joint at its limit that the solve drives past it is held there
        # and the solve is done again without it [ours]: clipping it alone
        # would leave a step that need not descend the error at all.
        pushed = mask & (((qa >= upper) & (dq > 0.0)) | ((qa <= lower) & (dq < 0.0)))
        if pushed.any():
            dq = self._solve(J, rate, mask & ~pushed, keep_off)
        new = (qa + dq * self.period).clip(lower, upper)
        errors = np.array(errors)
        realisable = self._realisable(errors, rate.reshape(-1, 3),
                                      (J @ (new - qa)).reshape(-1, 3) / self.period)
        scale = self.corner_scale(qa, new, clearance=clearance)
        if scale < 1.0:
            new = qa + (new - qa) * scale
        return RateStep(new, float(np.linalg.norm(errors, axis=1).max()),
                        float(np.linalg.norm(dq[mask])), realisable)

    @staticmethod
    def _realisable(errors: np.ndarray, rates: np.ndarray, carried: np.ndarray) -> float:
        """The part of the targets' error a resolved-rate step carries out,
        m [ours]: sqrt(sum_i (e_i . u_i) |e_i| / |r_i|) over the targets (k,
        3 each), e_i a point's error, r_i its asked rate and u_i the rate
        the step's command gives it (joint limits applied, before the
        corner-speed bound). Where the targets can be met together, u_i =
        r_i and this is the errors' norm; toward a compromise of targets no
        motion meets together it is the norm of the part of the error the
        motion can still remove (u = P r, P the projection onto what the
        joints can do); a joint held at its limit removes its share."""
        sizes = np.linalg.norm(errors, axis=1)
        asked = np.linalg.norm(rates, axis=1)
        weights = np.divide(sizes, asked, out=np.zeros_like(asked), where=asked > 0.0)
        done = float(((errors * carried).sum(axis=1) * weights).sum())
        return math.sqrt(max(done, 0.0))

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
        corner moves faster than MAX_POINT_SPEED (`corner_scale`)."""
        scale = self.corner_scale(qa, new, palm_jacobian)
        return new if scale >= 1.0 else qa + (new - qa) * scale

    def corner_scale(self, qa: np.ndarray, new: np.ndarray,
                     palm_jacobian: np.ndarray | None = None,
                     clearance: CornerClearance | None = None) -> float:
        """The largest fraction (at most 1) of the step from qa to `new` that
        moves no tactile corner faster than it may go [ours].

        Without `clearance`, no corner may go faster than MAX_POINT_SPEED: a
        resolved-rate motion holds its target points to that speed, but a
        turn of the palm swings a straight finger's tip on a lever of 18 cm.
        The bound is then the palm's twist (its origin's speed plus its turn
        rate times the farthest corner's reach) plus each hand joint's rate
        times its longest corner lever (`set_hand_levers`). With
        `clearance` (the lifted hand, clear of the object), each corner has
        its own allowance and its own bound (the palm's twist at that
        corner, plus each hand joint's rate times that corner's lever), and
        no joint goes faster than the model's velocity limit. One Jacobian
        call, none if the caller has the palm's at the same configuration.
        """
        step = new - qa
        if self._hand_levers is None or not np.any(step):
            return 1.0
        if palm_jacobian is None:
            palm_jacobian = self.kin.frame_jacobian(self.scratch,
                                                    self.frame(self.hand.palm_body_index))
        twist = palm_jacobian @ step
        if clearance is not None:
            return self._clear_corner_scale(step, twist, clearance)
        bound = (np.linalg.norm(twist[3:]) + np.linalg.norm(twist[:3]) * self._reach
                 + float(np.abs(step) @ self._hand_levers))
        allowed = MAX_POINT_SPEED * self.period
        return 1.0 if bound <= allowed else allowed / bound

    def _clear_corner_scale(self, step: np.ndarray, twist: np.ndarray,
                            clearance: CornerClearance) -> float:
        # A corner r from the palm's origin moves with the palm at
        # v + w x r; a hand joint adds at most its rate times the corner's
        # lever (levers at the open preshape, where they are longest).
        r = clearance.corners_W - self.palm_pose().translation()
        rigid = np.linalg.norm(twist[3:] + np.cross(twist[:3], r), axis=-1)
        travel = rigid + (np.abs(step) @ self._corner_levers).reshape(rigid.shape)
        limit = clearance.speed * self.period
        over = travel > limit
        scale = float(np.min(limit[over] / travel[over])) if over.any() else 1.0
        fastest = np.max(np.abs(step) / (self.kin.velocity_limit * self.period))
        return min(scale, 1.0 / fastest) if fastest > 1.0 else scale

    def set_hand_levers(self, qa: np.ndarray) -> None:
        """Works out, at configuration qa (the open preshape, where the
        fingers are straight and their levers longest), the farthest any
        tactile corner lies from the palm's origin and each hand joint's
        longest corner lever (m/rad; 0 for the arm's joints), for
        `corner_scale`, and every corner's lever for each hand joint."""
        self.set_configuration(qa)
        X_PW = self.palm_pose().inverse()
        corners = self.corners_world().reshape(-1, 3)
        self._reach = float(np.linalg.norm(X_PW.multiply(corners.T).T, axis=1).max())
        hand = ~self.hand.arm_mask
        corner_levers = np.zeros((self.kin.num_actuated, *self.corners_h.shape[:2]))
        for r, body_index in enumerate(self.hand.region_body_index):
            J = self.points_jacobian(body_index, np.asarray(self.hand.region_corners[r]))
            speeds = np.linalg.norm(J.reshape(-1, 3, J.shape[1]), axis=1)  # (8, J)
            corner_levers[:, r, :] = np.where(hand[:, None], speeds.T, 0.0)
        self._hand_levers = corner_levers.max(axis=(1, 2))
        self._corner_levers = corner_levers.reshape(self.kin.num_actuated, -1)
        self._pending = self._measured

    def _keep_off_rows(self, clearance: CornerClearance | None) -> np.ndarray | None:
        """(m, J) one row n_c^T J_c per corner that must keep off the object
        (`CornerClearance.keep_off`): its speed toward its nearest sensed
        plane per unit joint rate; None if there is none."""
        if clearance is None or clearance.keep_off is None or not clearance.keep_off.any():
            return None
        rows = []
        for r in np.flatnonzero(clearance.keep_off.any(axis=1)):
            corners = clearance.keep_off[r]
            J = self.points_jacobian(self.hand.region_body_index[r],
                                     np.asarray(self.hand.region_corners[r])[corners])
            normals = clearance.normals[r][corners]
            rows.append(np.einsum("ci,cij->cj", normals, J.reshape(len(normals), 3, -1)))
        return np.vstack(rows)

    def _solve(self, J: np.ndarray, task_rate: np.ndarray, mask: np.ndarray,
               keep_off: np.ndarray | None = None) -> np.ndarray:
        dq = np.zeros(self.kin.num_actuated)
        dq[mask] = damped_least_squares(J[:, mask], task_rate, self.damping)
        if keep_off is not None and np.any(keep_off[:, mask] @ dq[mask] > 0.0):
            dq[mask] = keep_off_least_squares(J[:, mask], task_rate, self.damping,
                                              keep_off[:, mask])
        return dq
