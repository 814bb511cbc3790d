"""The kinematic world's motions: a probe's phases carried out on the
mechanism, each a guarded motion of the world's `ContactOracle`.

[paper section 3] "the fingers close until they lightly make contact with
the object ... the controller lifts the contacts off the object and
displaces them"; [paper section 3.3] "Each motion is the result of a
resolved motion rate control loop which iterates on an augmented Jacobian"
(eq. 4). Here a motion is a sequence of straight joint-space segments, each
guarded by the world (`ContactOracle.advance`: it stops where a watched
region first touches or where robot geometry would go inside the object);
the controller sees only touch, contact points and normals. The rules, and
why each is what it is, are in docs/kinematic.md:

* the palm approaches along its grasp normal until something touches, then
  pivots about the touching pad's contact (read again at every increment)
  until the other pad touches, backing off along its normal wherever the
  pivot would press the pad in (the hydroelastic world's approach and pivot,
  done kinematically);
* the hand closes by the world's closing order (`Kinematic.closing`):
  "base_outward", the hydroelastic world's own law (`closing.closing_step`'s
  order, `closing.joints_blocked`, and the wrap of a finger stopped short of
  its tip: its last joint closes on while its base joint backs off just
  enough to keep the touching segments out of the object), or "together",
  GraspIt!'s autoGrasp;
* lift, displacement and returns iterate resolved-rate steps on the
  augmented Jacobian (damped least squares, full steps) until every point is
  within the world's motion tolerance, an iteration no longer gains, a joint
  limit holds every joint that could help, or a region would go inside.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_wbgrasp.controller.hand_model import HandKinematics
from drake_wbgrasp.controller.probe import MotionTarget
from drake_wbgrasp.grasp.closing import joints_blocked, proximal_joints
from drake_wbgrasp.station.kinematics import damped_least_squares

# [ours] A safety bound on the palm's pivot about its first touch, rad (the
# pivot ends when the second pad touches; this bound is counted where it
# binds: docs/kinematic.md).
PIVOT_MAX_ANGLE = 0.5
# [ours] The pivot's and the approach's back-off along the palm's normal, at
# most, m: deeper than any increment's press (an increment moves a corner at
# most max_corner_travel).
BACK_OFF_MAX = 0.01
# [ours] A resolved-rate iteration that shrinks the worst point error by less
# than this fraction has reached what the targets allow (their least-squares
# compromise, or the limits): the motion ends.
STALL_FRACTION = 1e-3
# [ours] A displacement that brings a region to the object lifts the palm
# further by this, m (half the lift), at most MAX_CLEAR_LIFT in all (a
# safety bound, counted where it binds).
CLEAR_STEP = 0.003
MAX_CLEAR_LIFT = 0.03
# [ours] A joint at its limit holds a motion when the error's descent would
# move it past the limit by at least this share of the descent's size.
LIMIT_SHARE = 0.05
# [ours] The wrap's increment of its last joint, rad, and the most its base
# joint backs off per increment, rad.
WRAP_STEP = 0.2
WRAP_BACK_OFF = 0.3


@dataclasses.dataclass
class MotionLog:
    """Counts over a trial, for docs/kinematic.md's cost and the rules'
    bounds: how often each safety bound bound."""

    pivot_capped: int = 0
    iteration_capped: int = 0
    limit_bound: int = 0
    collided: int = 0
    wraps: int = 0
    clear_capped: int = 0


class KinematicMotions:
    """The probe's motions for one hand, one world and one config.

    Args:
        hk: the controller's kinematics (`HandKinematics`).
        oracle: the world's `ContactOracle`.
        config: the controller's parameters.
        world: the world's `scenario.world.Kinematic`.
        own: (R,) the regions this hand's palm approach and pivot feel (a
            robot with two hands: its own side's); None: every region.
    """

    def __init__(self, hk: HandKinematics, oracle, *, config, world, own=None):
        self.hk, self.oracle, self.config, self.world = hk, oracle, config, world
        hand = hk.hand
        self.hand = hand
        kin = hk.kin
        self.lower, self.upper = kin.lower.copy(), kin.upper.copy()
        direction = hand.closing_direction
        self.closing = direction != 0
        self.closed = np.where(direction > 0, self.upper, self.lower)
        self.opened = np.where(direction > 0, self.lower, self.upper)
        self.proximal = proximal_joints(hand.joint_region_mask, direction)
        self.own = np.ones(len(hand.region_names), dtype=bool) if own is None \
            else np.asarray(own, dtype=bool)
        self.log = MotionLog()
        self._grouped = None  # (targets, their groups by body, their goals)

    # ------------------------------------------------------------ helpers
    def _palm_normal(self, qa: np.ndarray) -> tuple[RigidTransform, np.ndarray]:
        self.hk.set_configuration(qa)
        return self.hk.palm_pose(), self.hk.palm_normal_world()

    def _palm_move(self, qa: np.ndarray, X_WP_goal: RigidTransform) -> np.ndarray:
        """The arm's configuration that puts the palm at X_WP_goal, by
        Newton steps (damped least squares) from qa; the hand as it is."""
        hk, mask = self.hk, self.hand.arm_mask
        goal = qa.copy()
        for _ in range(self.world.max_iterations):
            hk.set_configuration(goal)
            X_WP = hk.palm_pose()
            R_err = X_WP_goal.rotation().multiply(X_WP.rotation().inverse()).ToAngleAxis()
            error = np.concatenate([R_err.axis() * R_err.angle(),
                                    X_WP_goal.translation() - X_WP.translation()])
            if np.linalg.norm(error) < self.world.motion_tolerance:
                break
            J = hk.kin.frame_jacobian(hk.scratch, hk.frame(self.hand.palm_body_index))
            step = np.zeros_like(goal)
            step[mask] = damped_least_squares(J[:, mask], error, self.config.damping)
            goal = np.clip(goal + step, self.lower, self.upper)
        return goal

    def _translate_palm(self, qa: np.ndarray, distance: float) -> np.ndarray:
        X_WP, z_W = self._palm_normal(qa)
        return self._palm_move(qa, RigidTransform(X_WP.rotation(),
                                                  X_WP.translation() + distance * z_W))

    def _back_off(self, qa: np.ndarray, touch):
        """If robot geometry is inside the object at qa, the palm backs off
        along its normal to the first configuration where nothing is."""
        if not touch.blocked:
            return qa, touch, True
        result = self.oracle.withdraw(qa, self._translate_palm(qa, -BACK_OFF_MAX))
        return result.qa, result.touch, not result.touch.blocked

    # ------------------------------------------------------------- palm
    def approach(self, qa: np.ndarray, reach: float):
        """The palm comes down along its grasp normal until something
        touches (or `reach`, m), then pivots (`pivot`).

        Returns:
            (configuration, touch).
        """
        touch = self.oracle.feel(qa)
        if not touch.touching[self.own].any():
            result = self.oracle.advance(qa, self._translate_palm(qa, reach),
                                         watch=self.own)
            qa, touch = result.qa, result.touch
        if not touch.touching[self.own].any():
            return qa, touch
        return self.pivot(qa, touch)

    def pivot(self, qa: np.ndarray, touch):
        """The palm turns about its touching pad's contact until the other
        pad touches, or another region does (the palm would press it on)
        [ours, the hydroelastic world's pivot]: each increment
        turns it about the axis that carries the untouched pad's centre
        toward the object, at most max_corner_travel of that centre; where
        the turn presses the touching pad in, the palm backs off along its
        normal until it is clear; the contact is read again each increment."""
        hand, turned = self.hand, 0.0
        pads = list(hand.palm_pads)
        for _ in range(self.world.max_iterations):
            touching_pads = [i for i in pads if touch.touching[i]]
            free = [k for k, i in enumerate(pads) if not touch.touching[i]]
            if not free:
                break
            if turned >= PIVOT_MAX_ANGLE:
                self.log.pivot_capped += 1
                break
            pivots = touching_pads or list(np.flatnonzero(touch.touching & self.own))
            if not pivots or touch.touching[self.own].sum() > len(pivots):
                break  # nothing to turn about, or another region touches
            p_T = touch.positions[pivots].mean(axis=0)
            X_WP, z_W = self._palm_normal(qa)
            r = X_WP.multiply(hand.palm_pad_points[free].mean(axis=0)) - p_T
            axis = _cross(r, z_W)
            if np.linalg.norm(axis) < 1e-9 or np.linalg.norm(r) < 1e-6:
                break
            angle = min(self.world.max_corner_travel / np.linalg.norm(r),
                        PIVOT_MAX_ANGLE - turned)
            R = RotationMatrix(_axis_angle(axis, angle))
            X_goal = RigidTransform(R.multiply(X_WP.rotation()),
                                    p_T + R.multiply(X_WP.translation() - p_T))
            watch = np.zeros(len(hand.region_names), dtype=bool)
            watch[[pads[k] for k in free]] = True
            tolerate = np.zeros_like(watch)
            tolerate[pivots] = True
            result = self.oracle.advance(qa, self._palm_move(qa, X_goal), watch=watch,
                                         tolerate=tolerate)
            new, new_touch, clear = self._back_off(result.qa, result.touch)
            if not clear:
                break
            turned += angle * result.fraction
            qa, touch = new, new_touch
            if result.stopped:
                break  # the other pad touched, or something else stops the turn
        return qa, touch

    # ------------------------------------------------------------ fingers
    def close(self, qa: np.ndarray, touch):
        """Every closing hand joint closes until what it moves touches, in
        the world's closing order; then, base outward, the wrap of each
        finger stopped short of its tip.

        Returns:
            (configuration, touch).
        """
        hand = self.hand
        together = self.world.closing == "together"
        stopped = ~self.closing | (np.abs(qa - self.closed) < 1e-12)
        for _ in range(self.world.max_iterations):
            stopped |= joints_blocked(touch.touching, hand.joint_region_mask)
            moving = ~stopped
            if not together:
                moving &= ~(self.proximal & ~stopped[None, :]).any(axis=1)
            if not moving.any():
                break
            remaining = np.abs(self.closed - qa)[moving]
            step = float(remaining.min())
            goal = qa.copy()
            goal[moving] += hand.closing_direction[moving] * step
            goal[moving] = np.where(np.abs(self.closed - goal)[moving] < 1e-12,
                                    self.closed[moving], goal[moving])
            watch = hand.joint_region_mask[moving].any(axis=0) & ~touch.touching
            result = self.oracle.advance(qa, goal, watch=watch)
            qa, touch = result.qa, result.touch
            stopped |= moving & (np.abs(qa - self.closed) < 1e-12)
            # A joint that moves what stopped the motion stops (a region
            # that touches blocks its joints anyway; this catches geometry
            # that is not a region, and a region held at the object).
            stopped |= moving & self.oracle.moved_by[:, result.stoppers].any(axis=1)
        if not together:
            for digit in range(len(hand.digits)):
                qa, touch = self.wrap(qa, touch, digit)
        return qa, touch

    def wrap(self, qa: np.ndarray, touch, digit: int):
        """The wrap of a finger whose last joint was stopped by a segment
        short of its tip [ours, the hydroelastic world's wrap done
        kinematically]: its last joint closes on by increments (WRAP_STEP;
        the world checks them as any motion) while its base joint backs
        off just enough to take the touching segments out of the object
        again (the touching segments roll or lift off, none presses in),
        until the tip touches, a joint reaches its limit, or the base can
        back off no further."""
        hand = self.hand
        joints, tip = hand.digits[digit]
        if len(joints) < 2:
            return qa, touch
        base, last = joints[0], joints[-1]
        mask = hand.joint_region_mask
        digit_regions = mask[list(joints)].any(axis=0)
        if touch.touching[tip] or not (mask[last] & touch.touching).any():
            return qa, touch
        self.log.wraps += 1
        direction = hand.closing_direction
        for _ in range(self.world.max_iterations):
            if touch.touching[tip] or abs(qa[last] - self.closed[last]) < 1e-12:
                break
            goal = qa.copy()
            goal[last] = _toward(qa[last], self.closed[last], direction[last], WRAP_STEP)
            rolling = digit_regions & touch.touching
            watch = np.zeros_like(rolling)
            watch[tip] = True
            result = self.oracle.advance(qa, goal, watch=watch, tolerate=rolling)
            new, new_touch = result.qa, result.touch
            if new_touch.blocked:
                backed = new.copy()
                backed[base] = _toward(new[base], self.opened[base], -direction[base],
                                       WRAP_BACK_OFF)
                freed = self.oracle.withdraw(new, backed)
                if freed.touch.blocked:
                    break  # the base can back off no further
                new, new_touch = freed.qa, freed.touch
            if abs(new[last] - qa[last]) < 1e-9:
                break
            qa, touch = new, new_touch
        return qa, touch

    # ------------------------------------------------------ resolved rate
    def resolved_rate(self, qa: np.ndarray, targets, mask: np.ndarray, *,
                      lift_clear: bool = False):
        """Resolved motion rate control on the augmented Jacobian (paper
        eq. 4), iterated on the kinematics to its end (`_iterate`), then
        carried out as one guarded straight joint-space move from where it
        starts to where the iteration ends (the world checks every
        increment of it; the iterates of full Newton steps lie close to that
        line). A move the world stops ends the motion there, but with
        `lift_clear` (a displacement, which the paper makes lifted off the
        object): then the palm lifts further along its normal by CLEAR_STEP,
        the targets with it, and the motion is iterated again from there (at
        most MAX_CLEAR_LIFT in all).

        Returns:
            (configuration, worst point error (m), whether a joint limit
            held the motion).
        """
        lifted = 0.0
        while True:
            goal = self._iterate(qa, targets, mask)
            result = self.oracle.advance(qa, goal)
            qa = result.qa
            self.log.collided += int(result.collided)
            if not (lift_clear and result.stopped):
                break
            if lifted >= MAX_CLEAR_LIFT:
                self.log.clear_capped += 1
                break
            qa, targets = self._lift_clear(qa, targets)
            lifted += CLEAR_STEP
        self.hk.set_configuration(qa)
        error, _ = self._target_error(targets)
        worst = float(np.linalg.norm(error.reshape(-1, 3), axis=1).max())
        limited = worst >= self.world.motion_tolerance and self._limit_binds(qa, targets, mask)
        self.log.limit_bound += int(limited)
        return qa, worst, limited

    def _iterate(self, qa: np.ndarray, targets, mask: np.ndarray) -> np.ndarray:
        """Full damped-least-squares steps on the masked joints from qa until
        every target point is within motion_tolerance or a step gains less
        than STALL_FRACTION (the targets' least-squares compromise); a joint
        that reaches its limit leaves the solve. Kinematics only."""
        hk, free = self.hk, mask.copy()
        worst = np.inf
        for _ in range(self.world.max_iterations):
            hk.set_configuration(qa)
            error, J = self._target_error(targets)
            new_worst = float(np.linalg.norm(error.reshape(-1, 3), axis=1).max())
            if new_worst < self.world.motion_tolerance or new_worst > worst * (
                    1.0 - STALL_FRACTION) or not free.any():
                return qa
            worst = new_worst
            step = np.zeros_like(qa)
            step[free] = damped_least_squares(J[:, free], error, self.config.damping)
            raw = qa + step
            goal = np.clip(raw, self.lower, self.upper)
            free &= goal == raw
            qa = goal
        self.log.iteration_capped += 1
        return qa

    def iterate(self, qa: np.ndarray, targets, mask: np.ndarray) -> np.ndarray:
        """Where `_iterate`'s resolved-rate iteration on the kinematics ends
        (a motion's goal, before the world guards it)."""
        return self._iterate(qa, targets, mask)

    def _limit_binds(self, qa: np.ndarray, targets, mask: np.ndarray) -> bool:
        """Whether a joint limit holds the motion where it ended: some
        masked joint at a limit is one the error's descent direction
        (J' e) would move past it (the limit's constraint active with a
        positive multiplier, to LIMIT_SHARE of the descent)."""
        self.hk.set_configuration(qa)
        error, J = self._target_error(targets)
        descent = np.where(mask, J.T @ error, 0.0)
        size = float(np.linalg.norm(descent))
        if size == 0.0:
            return False
        past = ((qa <= self.lower) & (descent < 0.0)) | ((qa >= self.upper) & (descent > 0.0))
        return bool(np.any(past & (np.abs(descent) > LIMIT_SHARE * size)))

    def realisable_length(self, qa: np.ndarray, targets, mask: np.ndarray) -> float:
        """How far one damped least-squares step from qa would carry the
        point asked to move most, along its command (first order), m."""
        self.hk.set_configuration(qa)
        error, J = self._target_error(targets)
        step = damped_least_squares(J[:, mask], error, self.config.damping)
        moved = (J[:, mask] @ step).reshape(-1, 3)
        commands = error.reshape(-1, 3)
        k = int(np.argmax(np.linalg.norm(commands, axis=1)))
        size = float(np.linalg.norm(commands[k]))
        return float(moved[k] @ commands[k] / size) if size > 0.0 else 0.0

    def _lift_clear(self, qa: np.ndarray, targets):
        """The palm lifts CLEAR_STEP more along its normal (guarded), the targets with it."""
        _, z_W = self._palm_normal(qa)
        raised = self.oracle.advance(qa, self._translate_palm(qa, -CLEAR_STEP)).qa
        shift = -CLEAR_STEP * z_W
        return raised, tuple(dataclasses.replace(t, p_WQ_target=t.p_WQ_target + shift)
                             for t in targets)

    def _target_error(self, targets) -> tuple[np.ndarray, np.ndarray]:
        """(3k,) each target's error (target less where its point is) and
        the (3k, J) augmented Jacobian of the points (paper eq. 4), at the
        scratch context's configuration: one pose and one Jacobian call a
        body."""
        groups, goals = self._groups(targets)
        errors = np.empty((len(targets), 3))
        rows = np.empty((len(targets), 3, self.lower.size))
        for body, members, points in groups:
            X = self.hk.pose(body).GetAsMatrix34()
            world = points @ X[:, :3].T + X[:, 3]
            errors[members] = goals[members] - world
            rows[members] = self.hk.points_jacobian(body, points).reshape(len(members), 3, -1)
        return errors.reshape(-1), rows.reshape(3 * len(targets), -1)

    def _groups(self, targets):
        """((body, member indices, (m, 3) points), ...) and the (k, 3) goals
        of the targets, kept for the last targets (a motion's iterations)."""
        cached = self._grouped
        if cached is not None and cached[0] is targets:
            return cached[1], cached[2]
        by_body: dict[int, list[int]] = {}
        for k, target in enumerate(targets):
            by_body.setdefault(target.body_index, []).append(k)
        groups = tuple((body, np.array(members), np.array([targets[k].p_BQ for k in members]))
                       for body, members in by_body.items())
        goals = np.array([t.p_WQ_target for t in targets], dtype=float).reshape(-1, 3)
        self._grouped = (targets, groups, goals)
        return groups, goals

    def lift(self, qa: np.ndarray):
        """The hand opens by finger_lift (its closing joints, within their
        limits), then the palm backs off lift_distance along its normal
        keeping its orientation (three palm points by resolved rate on the
        arm) [ours, the hydroelastic world's lift]. Returns (configuration,
        the hand's opening: sensed less lifted, rad)."""
        hand, config = self.hand, self.config
        opening = self.lift_opening(qa)
        lifted = self.oracle.advance(qa, qa - opening).qa
        self.hk.set_configuration(lifted)
        back = -config.lift_distance * self.hk.palm_normal_world()
        lifted, _, _ = self.resolved_rate(lifted, self.hk.palm_targets(back), hand.arm_mask)
        return lifted, opening

    def lift_opening(self, qa: np.ndarray) -> np.ndarray:
        """How far the lift opens each hand joint from qa (finger_lift on
        the closing joints, within their limits; 0 elsewhere), rad."""
        opened = np.where(self.closing, np.clip(
            qa - self.hand.closing_direction * self.config.finger_lift, self.lower,
            self.upper), qa)
        return qa - opened

    def targets_at(self, qa: np.ndarray, pending, scale: float = 1.0) -> tuple:
        """The displacement's targets from configuration qa: each pending
        point (region, body, p_BQ, δ) moved by scale δ from where it is."""
        self.hk.set_configuration(qa)
        return tuple(MotionTarget(name, body, p_BQ,
                                  self.hk.point_world(body, p_BQ) + scale * delta,
                                  self.hk.point_world(body, p_BQ))
                     for name, body, p_BQ, delta in pending)

    def ends(self, qa: np.ndarray, targets) -> list[np.ndarray]:
        """Where each target's point is at qa, world, m."""
        self.hk.set_configuration(qa)
        return [self.hk.point_world(t.body_index, t.p_BQ) for t in targets]

    def go_to(self, qa: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """A straight joint-space move to `goal`, guarded (it ends where a
        region would go inside)."""
        return self.oracle.advance(qa, goal).qa

    def palm_return(self, qa: np.ndarray, pads_sensed: np.ndarray) -> np.ndarray:
        """The palm comes back along its normal over its gap to where its
        pads sensed (the nearer pad), guarded against going inside; touching
        on the way is allowed (the approach that follows starts from it)."""
        X_WP, z_W = self._palm_normal(qa)
        gap = min(float((sensed - X_WP.multiply(p)) @ z_W)
                  for sensed, p in zip(pads_sensed, self.hand.palm_pad_points, strict=True))
        if gap <= 0.0:
            return qa
        return self.go_to(qa, self._translate_palm(qa, gap))

    def hand_return(self, qa: np.ndarray, opening: np.ndarray, touch) -> np.ndarray:
        """The closing joints that no touching region blocks come back
        through their lift's opening, guarded against going inside (as the
        hydroelastic world's `closing.return_step`, with no slow zone: at a
        step of 0 the hand comes back to the very grasp it sensed)."""
        returning = self.closing & ~joints_blocked(touch.touching, self.hand.joint_region_mask)
        goal = np.where(returning, np.clip(qa + opening, self.lower, self.upper), qa)
        return self.go_to(qa, goal)


def _toward(value: float, limit: float, direction: float, amount: float) -> float:
    """`value` moved by `amount` along `direction`, not past `limit`."""
    moved = value + direction * amount
    return float(min(moved, limit) if direction > 0 else max(moved, limit))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of 3-vectors: `np.cross`'s products and differences, no overhead."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    from pydrake.common.eigen_geometry import AngleAxis

    return AngleAxis(angle, axis / np.linalg.norm(axis)).rotation()
