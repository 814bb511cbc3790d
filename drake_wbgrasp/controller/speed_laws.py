"""How fast the hand's joints may close, open and return [ours].

The guard sees a touch one controller tick late and a contact enters the
plant's solver only from a step's start state, so what bounds a guarded
motion's penetration is how far the fastest tactile corner travels in a tick.
Every rate here is therefore a corner speed turned into joint rates through
the corner levers (m/rad) of the hand at its open preshape, within the
model's velocity limits (the plant does not enforce them). The history of
these numbers is in docs/tuning.md.
"""

from __future__ import annotations

import numpy as np

from drake_wbgrasp.controller.hand_model import (
    MAX_POINT_SPEED,
    CornerClearance,
    HandKinematics,
    corner_levers,
)
from drake_wbgrasp.grasp.closing import ramped_return_rate

# [ours] Where the lifted hand is clear of the object, a tactile corner may
# close on its clearance (less finger_return_clearance) by at most a third a
# tick: a command reaches the plant's measured positions two ticks after it
# is written (the plant steps on the command of the controller's previous
# tick), and a touch is seen a tick after that, so three ticks' travel stay
# in front of the object. Never slower than the slow bound, MAX_POINT_SPEED.
CLEAR_TICKS = 3


def plane_clearance(points: np.ndarray, positions: np.ndarray,
                    normals: np.ndarray) -> np.ndarray:
    """How far each point lies in front of the tangent planes (p_c, n_c)
    sensed on a convex object: the largest of -(n_c . (x - p_c)), n_c
    pointing into the object. The object lies behind every such plane, so
    the point is at least this far from it, m.

    Args:
        points: (..., 3) the points, world, m.
        positions, normals: (k, 3) the sensed contacts and their normals.
    """
    return _ahead(points, positions, normals).max(axis=-1)


def _ahead(points: np.ndarray, positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(..., k) how far each point lies in front of each plane, m."""
    return -((points[..., None, :] - positions) * normals).sum(axis=-1)


def _corner_limited(levers: np.ndarray, joint_rate: float, corner_speed: float,
                    vmax: np.ndarray) -> np.ndarray:
    """Per joint: joint_rate, or lower so that no corner goes faster than
    corner_speed; within vmax."""
    return np.minimum(vmax, np.where(
        levers > 0, np.minimum(joint_rate, corner_speed / np.maximum(levers, 1e-9)),
        joint_rate))


class SpeedLaws:
    """The per-joint rate laws of the hand, worked out once per diagram.

    Args:
        hk: the controller's kinematics.
        config: the scenario's ControllerConfig.
        preshape: the open preshape (actuated positions) where the levers are
            taken (a finger is straight there and its levers longest).
    """

    def __init__(self, hk: HandKinematics, config, preshape: np.ndarray):
        self._hk = hk
        self._config = config
        hand, kin = hk.hand, hk.kin
        self.corner_levers = corner_levers(kin, hk.scratch, hand, preshape)
        levers = self.levers = self.corner_levers.max(axis=(1, 2))
        vmax = kin.velocity_limit
        self.closing_rate = _corner_limited(levers, config.finger_speed,
                                            config.finger_tip_speed, vmax)
        # The fast return, through space the hand has just opened through,
        # is held to finger_return_tip_speed the same way (per joint alone;
        # `shared_levers` shares it among joints returning together) ...
        self.return_rate = _corner_limited(levers, config.finger_return_speed,
                                           config.finger_return_tip_speed, vmax)
        # ... near its goal; farther away it may run faster, up to this.
        self.return_max_rate = np.minimum(vmax, config.finger_return_speed)
        self.open_rate = np.minimum(vmax, config.finger_open_speed)
        # The fast return stops this far short (rad) of where the lift
        # began, so that the fastest corner each joint moves has
        # finger_slow_zone (m) left to travel slowly.
        self.slow_angle = np.where(levers > 0,
                                   config.finger_slow_zone / np.maximum(levers, 1e-9), 0.0)
        self._shared_cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def shared_levers(self, returning: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For one set of returning joints: each joint's share of every
        corner lever, (J, R, 8), m/rad, and its base return rate, (J,),
        rad/s. A corner that k joints move while they return together (an
        index fingertip: the base and the middle joint) gets 1/k of its speed
        and reach from each. They depend on the set alone, and a trial's
        returns go through 15-30 sets, so each is worked out once."""
        key = returning.tobytes()
        cached = self._shared_cache.get(key)
        if cached is None:
            if len(self._shared_cache) >= 512:  # 20 kB each; a trial adds about ten
                self._shared_cache.clear()
            levers = self.corner_levers
            moving = returning[:, None, None] & (levers > 0)
            shared = levers * np.maximum(moving.sum(axis=0), 1)[None]  # (J, R, 8)
            longest = shared.max(axis=(1, 2))
            base = np.where(longest > 0, np.minimum(
                self.return_max_rate,
                self._config.finger_return_tip_speed / np.maximum(longest, 1e-9)),
                self.return_rate)
            shared.flags.writeable = False
            base.flags.writeable = False
            cached = self._shared_cache[key] = (shared, base)
        return cached

    def return_rates(self, s, qa: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """Per joint, the fast return's rate this tick, rad/s.

        The base rate holds no corner above finger_return_tip_speed; above
        it, a joint may go as fast as the tactile planes allow: the object
        is taken to be convex, so it lies behind the tangent plane of every
        contact sensed at the last probe, and a corner in front of one of
        those planes by d is at least d from the object. A joint may then
        carry its corners at most d - finger_return_clearance past where
        they are measured: its command's lead over the measured joint plus
        this tick's step; its rate also tapers to the base rate over the
        return's last ticks (finger_return_ramp_time). Needs the scratch
        context at the measured configuration.
        """
        config = self._config
        direction = self._hk.hand.closing_direction
        returning = (direction != 0) & (direction * (s.return_goal - qa) > 0)
        shared, base = self.shared_levers(returning)
        if config.finger_return_ramp_time <= 0.0 or not config.assume_convex \
                or s.last_probe is None or len(s.last_probe.positions) == 0 \
                or not returning.any():
            return base
        ramped = ramped_return_rate(qa, s.return_goal, base,
                                    self.return_max_rate, config.finger_return_ramp_time)
        # Only joints whose ramp would take them above the base rate need
        # the planes (the others return at the base rate whatever they say).
        rows = np.flatnonzero(returning & (ramped > base))
        if len(rows) == 0:
            return base
        self._hk.sync()
        corners = self._hk.corners_world()  # measured configuration
        clearance = plane_clearance(corners, s.last_probe.positions, s.last_probe.normals)
        reach = np.maximum(clearance - config.finger_return_clearance, 0.0)
        shared = shared[rows]
        angle = np.divide(reach[None], shared, out=np.full(shared.shape, np.inf),
                          where=shared > 0).min(axis=(1, 2))
        lead = np.maximum(direction[rows] * (qa[rows] - measured[rows]), 0.0)
        allowed = np.maximum(angle - lead, 0.0) / config.period
        rates = base.copy()
        rates[rows] = np.maximum(base[rows], np.minimum(ramped[rows], allowed))
        return rates

    def corner_clearance(self, s) -> CornerClearance | None:
        """Each tactile corner's speed allowance for a motion of the lifted
        hand (a displacement, a return to the best grasp) [ours]: where the
        tangent planes of the contacts sensed at the last probe put a corner
        d in front of the object, it may go (d - finger_return_clearance) /
        (CLEAR_TICKS * period), and never slower than MAX_POINT_SPEED, the
        bound near the object; a corner within finger_return_clearance of
        its nearest plane keeps off it (moves along it or away, not toward
        it). None (every corner at MAX_POINT_SPEED, none kept off) when the
        object may not be taken to be convex or nothing was sensed. Needs
        the scratch context at the measured configuration."""
        probe = s.last_probe
        if not self._config.assume_convex or probe is None or len(probe.positions) == 0:
            return None
        self._hk.sync()
        corners = self._hk.corners_world()
        ahead = _ahead(corners, probe.positions, probe.normals)  # (R, 8, k)
        nearest = ahead.argmax(axis=-1)
        reach = np.take_along_axis(ahead, nearest[..., None], axis=-1)[..., 0] \
            - self._config.finger_return_clearance
        speed = np.maximum(MAX_POINT_SPEED, reach / (CLEAR_TICKS * self._config.period))
        return CornerClearance(corners, speed, normals=probe.normals[nearest],
                               keep_off=reach < 0.0)

    def open_step(self, s, qa: np.ndarray) -> tuple[np.ndarray, bool]:
        """One tick of the hand's opening toward the lift goal set at
        sensing. The opening starts at the closing rate and rises by the
        angle opened so far over finger_open_ramp_time, up to
        finger_open_speed, and tapers back to the closing rate near the goal:
        the plant's solver adds a joint's limit constraint only near the
        limit, so a joint that meets it fast passes it by a step's travel.

        Returns:
            (qa with the closing joints stepped, whether they are there).
        """
        opening = self._hk.hand.closing_direction != 0
        config = self._config
        rate = self.open_rate
        if config.finger_open_ramp_time > 0.0:
            opened = np.abs(s.qa_command - (s.lift_goal + s.lift_opening))
            rate = np.minimum(
                ramped_return_rate(s.qa_command, s.lift_goal, self.closing_rate,
                                   self.open_rate, config.finger_open_ramp_time),
                self.closing_rate + opened / config.finger_open_ramp_time)
        max_step = rate * config.period
        step = (s.lift_goal - s.qa_command).clip(-max_step, max_step)
        qa = qa.copy()
        qa[opening] = s.qa_command[opening] + step[opening]
        return qa, bool(np.all(np.abs(s.lift_goal - qa)[opening] < 1e-6))

    def per_joint(self, per_region: np.ndarray) -> np.ndarray:
        """Per actuated joint, the largest of `per_region` over the regions
        it moves (0 for joints that do not close)."""
        hand = self._hk.hand
        per_joint = np.where(hand.joint_region_mask, per_region[None, :], 0.0).max(axis=1)
        return np.where(hand.closing_direction != 0, per_joint, 0.0)

    def return_plan(self, s, qa: np.ndarray) -> np.ndarray:
        """Per closing joint, the re-grasp's extra slow zone (rad): how far
        the tactile corners it moves have been carried between sensing
        (`s.corners_sensed`) and the full return's configuration (qa with
        the closing joints back through their lift's opening), over its
        lever. Forward kinematics of the controller's own commands, no
        object geometry. Leaves the scratch context at that configuration.
        """
        closing = self._hk.hand.closing_direction != 0
        qa_full = np.where(closing, qa + s.return_opening, qa)
        moved = np.linalg.norm(self._hk.corners_at(qa_full) - s.corners_sensed,
                               axis=2).max(axis=1)
        return np.where(self.levers > 0,
                        self.per_joint(moved) / np.maximum(self.levers, 1e-9), 0.0)
