"""The phases of a probe, one function each [paper sections 3, 3.3].

Each phase takes the controller's state and this tick's inputs (`Tick`) and
returns the next state; the LeafSystem (`controller.GraspController`) only
reads its ports, dispatches on the mode and writes the command. The phases
use the hand's kinematics (`hand_model.HandKinematics`, a plant but no
diagram), the speed laws (`speed_laws`) and the closing law (`closing`), so
they run without a diagram. Sensing, scoring and the search's decision are in
`sensing`.
"""

from __future__ import annotations

import numpy as np

from drake_wbgrasp.controller import motion_end, sensing
from drake_wbgrasp.controller.hand_model import HandKinematics, RateStep
from drake_wbgrasp.controller.probe import (
    ControllerState,
    Mode,
    Tick,
    executed_length,
    palm_approach_done,
)
from drake_wbgrasp.controller.speed_laws import SpeedLaws
from drake_wbgrasp.grasp.closing import (
    closing_step,
    comply,
    digit_mask,
    end_return,
    joints_blocked,
    proximal_joints,
    reacquire_goal,
    return_step,
    wrap_rates,
)
from drake_wbgrasp.grasp.opposition import OppositionSpace

# [ours] After the first palm pad touches, the palm pivots about it this long
# to bring the second pad down before the fingers close anyway, s; each
# re-acquisition of a probe (a pad was missing) pivots this much longer.
PALM_SETTLE_TIME = 0.15
# [ours] While the palm pivots about a first touch, the touching point backs
# off along its sensed normal at PIVOT_ADMITTANCE (m/s per N) times the force
# beyond PIVOT_LIGHT_FORCE (N), at most the approach's speed: a light touch,
# as the paper's "lightly make contact", whatever the pivot asks of it.
PIVOT_LIGHT_FORCE = 10.0
PIVOT_ADMITTANCE = 0.002
# [ours] A hand joint whose guard trips holds this far past where it is, so
# that its phalanx keeps a light touch (about 0.2 N at a 9 cm fingertip
# lever with the hand's 4 N*m/rad gains), rad.
FINGER_PRESS = 0.005
# [ours] A displacement that runs into the object (any region pressing harder
# than this, N) ends at once, with the arm's command taken back to where the
# arm is: the motion is a guarded move too.
GUARD_FORCE = 5.0
# [ours] When its approach ends the palm presses this much further along its
# normal, m: a light preload of a few newtons with the arm's stiffness, so
# that the pads stay in touch while the fingers' reactions push on the hand.
PALM_PRESS = 0.0005


class Phases:
    """The probe's phases for one hand, one set of spaces and one config."""

    def __init__(self, hk: HandKinematics, laws: SpeedLaws, *, config,
                 spaces: list[OppositionSpace], probes: int, moment_length: float):
        self.hk, self.laws, self.config = hk, laws, config
        self.spaces = list(spaces)
        self.probes = int(probes)
        self.moment_length = moment_length
        hand, kin = hk.hand, hk.kin
        self.hand = hand
        self.lower = kin.lower + config.joint_limit_margin
        self.upper = kin.upper - config.joint_limit_margin
        self.closed = np.where(hand.closing_direction > 0, self.upper, self.lower)
        # The lift opens the hand joints to finger_open_margin inside their
        # open limits (see the scenario's note on the solver's limits).
        margin = max(config.joint_limit_margin, config.finger_open_margin)
        direction = hand.closing_direction
        self.open_lower = np.minimum(
            np.where(direction > 0, kin.lower + margin, self.lower), self.upper)
        self.open_upper = np.maximum(
            np.where(direction < 0, kin.upper - margin, self.upper), self.open_lower)
        # [ours] No hand joint is ever commanded nearer its open limit than
        # that: a light joint resting next to its limit is struck past it
        # when its pad meets the object (the palm cup, 0.03 rad).
        self.lower, self.upper = self.open_lower, self.open_upper
        self.proximal = proximal_joints(hand.joint_region_mask, direction)
        # The regions a finger or the thumb moves (the palm's, the palm
        # cup's pad included, are the others).
        digit_joints = [j for joints, _ in hand.digits for j in joints]
        self.digit_regions = hand.joint_region_mask[digit_joints].any(axis=0)
        self._blocked_cache: dict[bytes, np.ndarray] = {}
        self.sensing = sensing.Sensing(self)

    def handler(self, mode: Mode):
        return {Mode.APPROACH_PALM: self.approach_palm, Mode.CLOSE_FINGERS: self.close_fingers,
                Mode.LIFT: self.lift, Mode.RETURN_TO_BEST: self.return_to_best,
                Mode.DISPLACE: self.displace}[mode]

    # ---------------------------------------------------------------- helpers
    def blocked(self, felt: np.ndarray) -> np.ndarray:
        """(J,) bool: `joints_blocked` by the regions felt (kept per touch
        pattern, read-only: a trial meets a few hundred)."""
        key = felt.tobytes()
        blocked = self._blocked_cache.get(key)
        if blocked is None:
            if len(self._blocked_cache) >= 4096:
                self._blocked_cache.clear()
            blocked = joints_blocked(felt, self.hand.joint_region_mask)
            blocked.flags.writeable = False
            self._blocked_cache[key] = blocked
        return blocked

    def collided(self, tick: Tick) -> bool:
        return bool(np.any(tick.force > GUARD_FORCE))

    def displace_mask(self, space: OppositionSpace) -> np.ndarray:
        mask = np.zeros_like(self.hand.arm_mask)
        if space.move_arm:
            mask |= self.hand.arm_mask
        if space.move_hand:
            mask |= ~self.hand.arm_mask
        return mask

    def lift_clearance(self, s: ControllerState):
        """The lift's corner bounds (`SpeedLaws.corner_clearance`); None:
        the one-hand lift moves the palm straight back, none needed."""
        return None

    def moves_hand(self, space) -> bool:
        """Whether the space's displacement moves the hand's joints."""
        return bool(space.move_hand)

    def lift_targets(self) -> tuple:
        """The lift's resolved-rate targets: the palm's three points backed
        off lift_distance along its normal (scratch configuration)."""
        return self.hk.palm_targets(-self.config.lift_distance * self.hk.palm_normal_world())

    def hold_targets(self) -> tuple:
        """Targets that hold the palm where it is (scratch configuration)."""
        return self.hk.palm_targets(np.zeros(3))

    def pads_world(self) -> np.ndarray:
        """(2, 3) the palm pads' points in the world (scratch configuration)."""
        X_WP = self.hk.palm_pose()
        return np.array([X_WP.multiply(p) for p in self.hand.palm_pad_points])

    def palm_gap(self, pads_sensed: np.ndarray) -> float:
        """How far (m) the palm pads now are behind where they sensed, along
        the palm's normal (the nearer pad; measured configuration)."""
        X_WP = self.hk.palm_pose()
        z_W = self.hk.palm_normal_world()
        return min(float((sensed - X_WP.multiply(p)) @ z_W)
                   for sensed, p in zip(pads_sensed, self.hand.palm_pad_points, strict=True))

    @staticmethod
    def enter(s: ControllerState, mode: Mode, t: float, **changes) -> ControllerState:
        return s.evolve(mode=mode, phase_start=t, **changes)

    # ----------------------------------------------------------------- phases
    def approach_palm(self, tick: Tick, s: ControllerState) -> ControllerState:
        """Guarded approach of the palm along its grasp normal [ours].

        Resolved-rate on the arm: each palm pad not yet touching moves along
        the palm's normal at palm_speed; every region that touches holds its
        contact point still, so the palm pivots about it to bring the other
        pad down. Ends when both pads touch, PALM_SETTLE_TIME (longer on a
        re-acquisition) after the first touch, or after palm_close_time; the
        arm then presses PALM_PRESS further.
        """
        hand, config, hk = self.hand, self.config, self.hk
        hk.sync()
        touching = tick.touching
        pads = [bool(touching[i]) for i in hand.palm_pads]
        first, qa_start = s.first_palm_touch, s.qa_command
        if touching.any() and first < 0:
            first = tick.time
            # The guard trips: take the arm's command back to where the arm
            # is, so that no force stored in its lag presses on the object.
            qa_start = np.where(hand.arm_mask, tick.measured, s.qa_command)
        z_W = hk.palm_normal_world()
        done = palm_approach_done(
            tick.time, s.phase_start, sum(pads), first,
            settle_time=PALM_SETTLE_TIME * (1 + s.attempts), max_time=config.palm_close_time,
            pressed=False)
        speed = config.palm_speed
        if first < 0 and s.approach_travel < s.approach_fast:
            # Re-acquisition [ours]: the palm comes back fast over its measured
            # gap to where it sensed (less a slow zone), then slows down.
            speed = config.palm_return_speed
        if done:
            speed = PALM_PRESS / config.period  # one last step presses in
        if touching.any() and not done:
            qa = self._pivot(tick, qa_start, speed, z_W)
        else:
            # Both pads (and the wrist, so that the palm translates without
            # turning) move along the palm's normal.
            points = [(hand.palm_body_index, p) for p in hk.palm_points()]
            velocities = [speed * z_W] * len(points)
            qa = hk.point_velocity_step(qa_start, points, velocities, hand.arm_mask,
                                        self.lower, self.upper)
        blocked, return_goal = self.blocked(tick.felt), s.return_goal
        if return_goal is not None:
            # Re-acquisition [ours]: while the palm comes back, the hand joints
            # return through their lift's opening (less the slow zone, which
            # CLOSE_FINGERS takes slowly); guarded, and no further once met.
            qa = return_step(qa, hand.closing_direction, return_goal,
                             self.laws.return_rates(s, qa, tick.measured), config.period,
                             blocked)
            return_goal = end_return(return_goal, qa, hand.closing_direction, blocked)
        # A held joint the object pushes open complies (`closing.comply`).
        qa = comply(qa, tick.measured, hand.closing_direction, blocked, FINGER_PRESS,
                    self.lower, self.upper)
        if done:
            return self.enter(s, Mode.CLOSE_FINGERS, tick.time, first_palm_touch=-1.0,
                              qa_command=qa, stopped=np.zeros_like(s.stopped),
                              touch_points=(), wrapping=(False,) * len(hand.digits),
                              return_goal=return_goal)
        return s.evolve(qa_command=qa, first_palm_touch=first, return_goal=return_goal,
                        approach_travel=s.approach_travel + speed * config.period)

    def _pivot(self, tick: Tick, qa: np.ndarray, speed: float, z_W: np.ndarray) -> np.ndarray:
        """One step of the palm's pivot about what it touches [ours]: the
        palm turns about the touching pad's sensed contact point (or the
        touching regions' mean, if no pad touches), about the axis that
        carries the untouched pads' centre toward the object at `speed`; the
        point is read again every tick, so a pad's face rolls on the object.
        (Asking the touching point to stay
        and the other pad to move along the palm's normal, as a point task,
        is inconsistent when the pads stand at different heights: the least
        squares compromise then presses the touching pad in, harder every
        tick.)"""
        hand, hk = self.hand, self.hk
        positions, _ = tick.positions()
        touching = np.flatnonzero(tick.touching)
        # About the touching palm pad (a finger that brushes the object on
        # the way is not a pivot), or what touches if no pad does.
        pads = [i for i in hand.palm_pads if tick.touching[i]]
        p_T = positions[pads or touching].mean(axis=0)
        # A touching region that presses harder than PIVOT_LIGHT_FORCE makes
        # the palm back off along its normal (an admittance): the pivot's
        # axis is not the contact's line on a face that is not square to the
        # object, and turning about it presses the face's other end in.
        excess = max(0.0, float(tick.force[touching].max()) - PIVOT_LIGHT_FORCE)
        back = min(speed, PIVOT_ADMITTANCE * excess) * z_W
        X_WP = hk.palm_pose()
        free = [k for k, i in enumerate(hand.palm_pads) if not tick.touching[i]]
        centres = hand.palm_pad_points[free] if free else hand.palm_pad_points
        r = X_WP.multiply(centres.mean(axis=0)) - p_T
        w = np.cross(r, z_W)
        if np.linalg.norm(w) < 1e-9 or np.linalg.norm(r) < 1e-6:
            return qa
        omega = speed * w / (np.linalg.norm(w) * np.linalg.norm(r))
        v_origin = np.cross(omega, X_WP.translation() - p_T) - back
        return hk.spatial_velocity_step(qa, hand.palm_body_index, omega, v_origin,
                                        hand.arm_mask, self.lower, self.upper)

    def close_fingers(self, tick: Tick, s: ControllerState) -> ControllerState:
        """Every hand joint closes, base outward, until what it moves touches;
        a finger stopped short of its tip wraps on (`closing.wrap_rates`)."""
        hand, config = self.hand, self.config
        felt = tick.felt
        blocked = self.blocked(felt)
        direction = hand.closing_direction
        newly = blocked & ~s.stopped & (direction != 0)
        # A joint that trips its guard holds where it is (light contact).
        held = tick.measured + direction * FINGER_PRESS
        qa_start = np.where(newly, held.clip(self.lower, self.upper), s.qa_command)
        qa_start = comply(qa_start, tick.measured, direction, blocked, FINGER_PRESS, self.lower,
                          self.upper, digit_mask(s.wrapping, hand.digits, len(qa_start)))
        stopped = s.stopped | blocked
        touch_points = self._record_touches(tick, s.touch_points, felt)
        qa_start, wrapping = self._wrap(tick, s, qa_start, touch_points, felt)
        qa, stopped = closing_step(qa_start, stopped, direction, self.closed,
                                   self.laws.closing_rate, config.period, self.proximal,
                                   return_goal=s.return_goal,
                                   return_rate=None if s.return_goal is None else
                                   self.laws.return_rates(s, qa_start, tick.measured))
        closing = direction != 0
        s = s.evolve(qa_command=qa, stopped=stopped, touch_points=touch_points,
                     wrapping=wrapping)
        if (stopped[closing].all() and not any(wrapping)) \
                or tick.time - s.phase_start >= config.max_phase_time:
            return self.sensing.sense(tick, s)
        return s

    def _record_touches(self, tick: Tick, recorded: tuple, felt: np.ndarray) -> tuple:
        """`recorded` plus (region, body, p_BQ, n_W) of each region felt
        for the first time in this closing (its sensed contact)."""
        known = {entry[0] for entry in recorded}
        new = [i for i in np.flatnonzero(felt) if i not in known]
        if not new:
            return recorded
        positions, normals = tick.contacts()
        self.hk.sync()
        entries = list(recorded)
        for i in new:
            normal = normals[i]
            if np.linalg.norm(normal) < 0.5:
                continue  # no surface yet: recorded at the next tick
            body = self.hand.region_body_index[i]
            entries.append((int(i), body, self.hk.point_in_body(body, positions[i]),
                            normal.copy()))
        return tuple(entries)

    def _wrap(self, tick: Tick, s: ControllerState, qa: np.ndarray, touch_points: tuple,
              felt: np.ndarray) -> tuple[np.ndarray, tuple]:
        """The wrap of every finger whose distal joint was stopped by a
        segment short of its tip [ours]: its joints move at
        `closing.wrap_rates`, held so that no corner goes faster than
        finger_tip_speed; the finger stops when its tip is felt, a joint
        reaches a limit, or no rate curls it on."""
        wrapping = list(s.wrapping) or [False] * len(self.hand.digits)
        blocked = self.blocked(felt)
        qa = qa.copy()
        for d, (joints, tip) in enumerate(self.hand.digits):
            joints = list(joints)
            last = joints[-1]
            stopped_short = (s.stopped[last] or blocked[last]) and not felt[tip]
            # A wrap starts on the tick the distal joint is stopped short and
            # goes on until it ends; a finger that finished stays finished.
            starts = blocked[last] and not s.stopped[last]
            if len(joints) < 2 or not stopped_short or not (wrapping[d] or starts):
                wrapping[d] = False
                continue
            rates = self._wrap_rates(joints, touch_points)
            if rates is None:
                wrapping[d] = False
                continue
            new = qa[joints] + rates * self.config.period
            clipped = new.clip(self.lower[joints], self.upper[joints])
            qa[joints] = clipped
            wrapping[d] = bool(np.allclose(clipped, new))
        return qa, tuple(wrapping)

    def _wrap_rates(self, joints: list[int], touch_points: tuple):
        hand, hk = self.hand, self.hk
        rows = []
        hk.sync()
        for region, body, p_BQ, n_W in touch_points:
            if hand.joint_region_mask[joints, region].any():
                J = hk.points_jacobian(body, p_BQ[None, :])[:, joints]
                rows.append(n_W @ J)
        if not rows:
            return None
        rates = wrap_rates(self.laws.closing_rate[joints], hand.closing_direction[joints],
                           np.array(rows))
        if rates is None:
            return None
        corner_speed = float(np.abs(rates) @ self.laws.levers[joints])
        if corner_speed > self.config.finger_tip_speed:
            rates = rates * (self.config.finger_tip_speed / corner_speed)
        return rates

    def lift(self, tick: Tick, s: ControllerState) -> ControllerState:
        """The palm backs off along its normal, keeping its orientation; the
        hand joints open."""
        hand, config, hk = self.hand, self.config, self.hk
        hk.sync()
        # [ours] While a finger or thumb region still touches, the palm backs
        # off only at the displacement's gentler gain (backing off fast with
        # fingers wrapped round the far side pulls them into the object); once
        # only the palm's regions touch, or none, at lift_rate_gain.
        fingers_touch = bool(np.any(tick.touching & self.digit_regions))
        gain = config.rate_gain if fingers_touch else config.lift_rate_gain
        qa, worst, *_ = hk.resolved_rate(s.qa_command, s.targets, hand.arm_mask, gain,
                                         self.lower, self.upper, self.lift_clearance(s))
        qa, hand_done = self.laws.open_step(s, qa)
        # [ours] A displacement that moves only the arm (palmar) need not
        # wait for the hand to open: it starts once the palm has lifted and
        # nothing touches, and the hand opens on during it.
        space = self.spaces[s.space_index]
        clear = not self.moves_hand(space) and not tick.touching.any()
        if ((hand_done or clear) and worst < config.lift_tolerance) \
                or tick.time - s.phase_start >= config.max_phase_time:
            return self.sensing.after_lift(tick, s.evolve(qa_command=qa))
        return s.evolve(qa_command=qa)

    def return_to_best(self, tick: Tick, s: ControllerState) -> ControllerState:
        """The palm goes back to the best grasp's lifted pose (three palm
        points by resolved rate on the arm) and the hand joints to their
        command there, at their closing rates; guarded [ours]."""
        config, hk = self.config, self.hk
        hk.sync()
        step = hk.resolved_rate(s.qa_command, s.targets, self.hand.arm_mask,
                                config.rate_gain, self.lower, self.upper,
                                self.laws.corner_clearance(s))
        qa, worst = step.command, step.worst
        goal = s.search.best.q_lift
        hand_joints = ~self.hand.arm_mask
        max_step = self.laws.closing_rate * config.period
        qa[hand_joints] = (s.qa_command + (goal - s.qa_command).clip(-max_step, max_step)
                           )[hand_joints]
        hand_done = bool(np.allclose(qa[hand_joints], goal[hand_joints], atol=1e-6))
        collided = self.collided(tick)
        if collided:
            qa = np.clip(tick.measured, self.lower, self.upper)
        stalled, progress = self._stalled(tick, s, step, self.hand.arm_mask,
                                          config.motion_tolerance)
        elapsed = tick.time - s.phase_start
        if ((worst < config.motion_tolerance or stalled) and hand_done) or collided \
                or elapsed >= config.max_phase_time:
            targets = () if collided else s.after_return
            # The hand is at the best grasp's lift: a displacement that opens
            # the hand on (palmar) has nothing left to open.
            return self.enter(s, Mode.DISPLACE, tick.time, qa_command=qa, targets=targets,
                              after_return=(), lift_goal=qa.copy(), lift_opening=s.qa_command * 0,
                              best_error=float("inf"), best_time=tick.time)
        return s.evolve(qa_command=qa, **progress)

    def _stalled(self, tick: Tick, s: ControllerState, step: RateStep,
                 mask: np.ndarray, tolerance: float) -> tuple[bool, dict]:
        """Whether a resolved-rate motion of the `mask` joints has stopped
        progressing (`motion_end.stalled`), and the state's progress fields
        after this tick (best_error: the smallest largest-point error so
        far; the motion's window)."""
        config = self.config
        best_error, best_time = s.best_error, s.best_time
        if step.worst < best_error:
            best_error, best_time = step.worst, tick.time
        command = step.command[mask]
        progress = motion_end.window(s.progress, s.phase_start, command, tick.measured[mask],
                                     config.period)
        stalled = motion_end.stalled(
            progress, step=command - s.qa_command[mask], realisable=step.realisable,
            tolerance=tolerance, elapsed=tick.time - s.phase_start, period=config.period,
            share=config.stall_share)
        return stalled, dict(best_error=best_error, best_time=best_time, progress=progress)

    def displace(self, tick: Tick, s: ControllerState) -> ControllerState:
        """Resolved-rate motion of the moving contacts by their displacement
        (paper section 3.3), on the joints the active space may move."""
        config, hk = self.config, self.hk
        hk.sync()
        space = self.spaces[s.space_index]
        mask = self.displace_mask(space)
        step = hk.resolved_rate(s.qa_command, s.targets, mask, config.rate_gain,
                                self.lower, self.upper, self.laws.corner_clearance(s))
        qa, worst = step.command, step.worst
        tolerance = motion_end.displacement_tolerance(s.targets, config)
        stalled, progress = self._stalled(tick, s, step, mask, tolerance)
        hand_done = True
        if not self.moves_hand(space):
            # The hand goes on opening (see `lift`); the displacement ends
            # once it is open too.
            qa, hand_done = self.laws.open_step(s, qa)
        collided = self.collided(tick)
        if collided:
            qa = np.clip(tick.measured, self.lower, self.upper)
        moved = not s.targets or worst < tolerance or stalled
        if (moved and hand_done) or collided or tick.time - s.phase_start >= config.max_phase_time:
            if s.targets:
                # Measured where the displacement ends (the scratch context
                # holds this tick's measured configuration).
                ends = [hk.point_world(t.body_index, t.p_BQ) for t in s.targets]
                s = s.evolve(executed_length=executed_length(s.targets, ends))
            return self._start_reacquire(tick, s, qa, collided)
        return s.evolve(qa_command=qa, **progress)

    def _start_reacquire(self, tick: Tick, s: ControllerState, qa: np.ndarray,
                         collided: bool) -> ControllerState:
        """The palm comes back fast only from a clear lift (a displacement
        that ended touching, its guard tripped, approaches slowly); the hand
        joints' return is guarded joint by joint."""
        hand, config = self.hand, self.config
        clear = not collided and not tick.touching.any()
        self.hk.sync()
        approach_fast = self.palm_gap(s.pads_sensed) - config.palm_slow_zone if clear else 0.0
        extra_slow = self.laws.return_plan(s, qa)
        self.hk.measure(tick.q)  # return_plan moved the scratch context
        return_goal = np.where(
            hand.closing_direction != 0,
            reacquire_goal(qa, s.return_opening, hand.closing_direction,
                           self.laws.slow_angle + extra_slow),
            qa)
        return self.enter(s, Mode.APPROACH_PALM, tick.time, qa_command=qa, targets=(),
                          first_palm_touch=-1.0, return_goal=return_goal,
                          approach_fast=approach_fast, approach_travel=0.0)

