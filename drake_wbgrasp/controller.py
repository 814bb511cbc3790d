"""The grasp controller: the probe/regrasp state machine of paper section 3.

`GraspController` commands the hand-arm's PD-controlled actuators (a desired
state into the plant) and knows the object only through the tactile sensor's
outputs. Its phases and their logic are in `drake_wbgrasp.probe`; the maths of
the errors, gradients and virtual fingers in `grasp_math` and `opposition`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_wbgrasp.kinematics import ActuatedKinematics, damped_least_squares
from drake_wbgrasp.opposition import OppositionSpace, space_displacements, space_wrench
from drake_wbgrasp.probe import (
    ControllerState,
    Mode,
    MotionTarget,
    ProbeSnapshot,
    closing_step,
    joints_blocked,
    next_mode,
    palm_approach_done,
    proximal_joints,
    ramped_return_rate,
    reacquire_goal,
    return_step,
)
from drake_wbgrasp.scenario import ControllerConfig

# [ours] Resolved-rate motions move contact points no faster than this, m/s:
# 1 mm per 10 ms step, far under half a phalanx's thickness (DESIGN.md
# section 4: faster closing tunnels).
MAX_POINT_SPEED = 0.10
# [ours] A resolved-rate motion that cannot get closer (the joints' command
# moves less than this, rad/s) has reached its kinematic best: end it.
STALL_JOINT_SPEED = 0.02
# [ours] ... or whose largest point error has not shrunk by STALL_PROGRESS
# (a fraction) in STALL_TIME (s; a free motion at rate_gain 10 shrinks it by
# 40 % in that time): targets that no motion of the moving joints meets
# together (two palm pads asked to move apart on one rigid palm) leave a
# least-squares compromise that damped least squares only creeps toward.
STALL_PROGRESS = 0.1
STALL_TIME = 0.05
# [ours] After the first palm pad touches, the palm pivots about it this long
# to bring the second pad down before the fingers close anyway, s.
PALM_SETTLE_TIME = 0.15
# [ours] A hand joint whose guard trips holds this far past where it is, so
# that its phalanx keeps a light touch (0.02 N*m at 4 N*m/rad gains: about
# 0.2 N at a 9 cm fingertip lever), rad. 0.02 pressed an index fingertip's
# box corner 2.86 mm in with the 10 ms plant step (2.68 mm with 0.005 on
# that trial): the guard sees a touch when the corner is already up to a
# step's travel in, and the press adds to that.
FINGER_PRESS = 0.005
# [ours] A displacement that runs into the object (any region
# pressing harder than this, N) ends at once, with the arm's command taken
# back to where the arm is: the motion is a guarded move too.
GUARD_FORCE = 5.0
# [ours] When its approach ends the palm presses this much further along its
# normal, m: with the arm's stiffness a light preload of a few newtons, so
# that the pads stay in touch while the fingers' reactions push on the hand.
PALM_PRESS = 0.0005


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
        arm_mask: (J,) bool, actuated joints of the arm.
        closing_direction: (J,) +1/-1 the direction each hand joint closes,
            0 for joints that do not close (arm, finger yaw).
        joint_region_mask: (J, R) bool, joint j moves region r.
        region_corners: per region, the (8, 3) corners of its box in its
            body's frame, m (the geometry's origin, 8 times, if not a box).
    """

    region_names: tuple[str, ...]
    region_body_index: tuple[int, ...]
    palm_body_index: int
    palm_pads: tuple[int, int]
    palm_pad_points: np.ndarray
    arm_mask: np.ndarray
    closing_direction: np.ndarray
    joint_region_mask: np.ndarray
    region_corners: tuple = ()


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


class GraspController(LeafSystem):
    """Probes the object again and again, descending the net-wrench error.

    Input ports:
        robot_state: the robot's positions and velocities (plant order), rad
            and rad/s.
        tactile_force: per region contact force magnitude, N.
        tactile_position: per region contact position (3 each), world, m.
        tactile_normal: per region unit normal (3 each), world.
        active_space: index of the active opposition space (from the
            sequencer).

    Output ports:
        desired_state: commanded positions and velocities of the actuated
            joints (into the plant's PD-controlled actuators), rad, rad/s.
        probes_done: number of probes sensed so far.
        mode: the phase (a `probe.Mode` value).
        last_probe: the `ProbeSnapshot` of the last probe (or None).
        space_error: the active space's error at the last probe,
            N^2 + (N*m)^2.

    State:
        one abstract `ControllerState` (mode, commands, targets, counters);
        discrete: the desired state and the probe count (the outputs).
    """

    def __init__(self, *, kinematics: ActuatedKinematics, hand: HandDescription,
                 spaces: list[OppositionSpace], config: ControllerConfig,
                 probes: int, initial_command: np.ndarray):
        super().__init__()
        self._kin = kinematics
        self._plant = kinematics.plant
        # Scratch context for kinematics only; nothing in it outlives a call.
        self._scratch = self._plant.CreateDefaultContext()
        self._q_pending = None
        self._hand = hand
        self._spaces = list(spaces)
        self._config = config
        self._probes = int(probes)
        self._bodies = {i: self._plant.get_body(BodyIndex(i)) for i in
                        set(hand.region_body_index) | {hand.palm_body_index}}
        self._region_frames = [self._bodies[b].body_frame() for b in hand.region_body_index]
        n_regions = len(hand.region_names)
        nq = self._nq = self._plant.num_positions()
        nv = self._plant.num_velocities()
        self._lower = kinematics.lower + config.joint_limit_margin
        self._upper = kinematics.upper - config.joint_limit_margin
        self._closed = np.where(hand.closing_direction > 0, self._upper, self._lower)
        # The lift opens the hand joints to finger_open_margin inside their
        # open limits (see the scenario's note on SAP's limit constraints).
        open_margin = max(config.joint_limit_margin, config.finger_open_margin)
        direction = hand.closing_direction
        self._open_lower = np.minimum(
            np.where(direction > 0, kinematics.lower + open_margin, self._lower), self._upper)
        self._open_upper = np.maximum(
            np.where(direction < 0, kinematics.upper - open_margin, self._upper), self._open_lower)
        self._proximal = proximal_joints(hand.joint_region_mask, hand.closing_direction)
        # [ours] Each hand joint closes at finger_speed, or slower where that
        # would move a tactile corner faster than finger_tip_speed: the guard
        # sees a touch one tick late, so what limits the penetration of a
        # guarded close is how far the fastest point moves in a tick (a
        # finger's base joint swings its tip on a long lever). The levers are
        # taken at the open preshape.
        self._corner_levers = corner_levers(kinematics, self._scratch, hand,
                                            np.clip(initial_command, self._lower, self._upper))
        levers = self._corner_levers.max(axis=(1, 2))
        self._levers = levers
        corners = np.array(hand.region_corners, dtype=float)  # (R, 8, 3)
        self._corners_h = np.concatenate(  # homogeneous, (R, 8, 4)
            [corners, np.ones((*corners.shape[:2], 1))], axis=2)
        # Every rate the controller generates also stays within the model's
        # velocity limits (the plant does not enforce them).
        vmax = kinematics.velocity_limit
        self._closing_rate = np.minimum(vmax, np.where(
            levers > 0, np.minimum(config.finger_speed,
                                   config.finger_tip_speed / np.maximum(levers, 1e-9)),
            config.finger_speed))
        # The fast return, through space the hand has just opened through,
        # is held to finger_return_tip_speed the same way (per joint alone;
        # `_return_rates` shares it among joints returning together).
        self._return_rate = np.minimum(vmax, np.where(
            levers > 0, np.minimum(config.finger_return_speed,
                                   config.finger_return_tip_speed / np.maximum(levers, 1e-9)),
            config.finger_return_speed))
        # ... near its goal; farther away it may run faster, up to this
        # (finger_return_ramp_time: the rate tapers to the one above over
        # the return's last ticks).
        self._return_max_rate = np.minimum(vmax, config.finger_return_speed)
        # Per set of returning joints (as bytes): `_shared_levers`.
        self._shared_cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._blocked_cache: dict[bytes, np.ndarray] = {}  # `_blocked`
        self._open_rate = np.minimum(vmax, config.finger_open_speed)
        # The fast return stops this far short (rad) of where the lift
        # began, so that the fastest corner each joint moves has
        # finger_slow_zone (m) left to travel slowly.
        self._slow_angle = np.where(levers > 0,
                                    config.finger_slow_zone / np.maximum(levers, 1e-9), 0.0)

        self._robot_state = self.DeclareVectorInputPort("robot_state", nq + nv)
        self._force = self.DeclareVectorInputPort("tactile_force", n_regions)
        self._position = self.DeclareVectorInputPort("tactile_position", 3 * n_regions)
        self._normal = self.DeclareVectorInputPort("tactile_normal", 3 * n_regions)
        self._active_space = self.DeclareVectorInputPort("active_space", 1)

        initial = ControllerState(
            mode=Mode.APPROACH_PALM, phase_start=0.0,
            qa_command=np.clip(initial_command, self._lower, self._upper),
            stopped=np.zeros(kinematics.num_actuated, dtype=bool))
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        # The two outputs read at every tick (the plant's desired state, the
        # logger's and sequencer's probe count) are also kept as discrete
        # state, so that they are state output ports, read without a call
        # into Python.
        na = kinematics.num_actuated
        self._desired_index = self.DeclareDiscreteState(
            np.concatenate([initial.qa_command, np.zeros(na)]))
        self._probes_index = self.DeclareDiscreteState(1)
        self._handlers = {
            Mode.APPROACH_PALM: self._approach_palm,
            Mode.CLOSE_FINGERS: self._close_fingers,
            Mode.LIFT: self._lift,
            Mode.DISPLACE: self._displace,
        }
        self.DeclarePeriodicUnrestrictedUpdateEvent(config.period, 0.0, self._update)
        # The commanded rate is fed forward as the desired velocity, so the
        # PD's damping does not make the joints lag (a lagging arm stores
        # force that is released into the object when a guard trips).
        self.DeclareStateOutputPort("desired_state", self._desired_index)
        self.DeclareStateOutputPort("probes_done", self._probes_index)
        self.DeclareVectorOutputPort(
            "mode", 1, lambda c, o: o.SetFromVector([int(self._state(c).mode)]),
            prerequisites_of_calc={self.abstract_state_ticket(self._state_index)})
        self.DeclareAbstractOutputPort(
            "last_probe", lambda: AbstractValue.Make(None),
            lambda c, o: o.set_value(self._state(c).last_probe),
            prerequisites_of_calc={self.abstract_state_ticket(self._state_index)})
        self.DeclareVectorOutputPort(
            "space_error", 1, lambda c, o: o.SetFromVector([self._state(c).space_error]),
            prerequisites_of_calc={self.abstract_state_ticket(self._state_index)})

    # ------------------------------------------------------------------ helpers
    def _state(self, context) -> ControllerState:
        return context.get_abstract_state(self._state_index).get_value()

    def set_initial_command(self, context, qa: np.ndarray) -> None:
        """Sets the starting command (the trial's initial configuration)."""
        state = self._state(context).evolve(qa_command=np.clip(qa, self._lower, self._upper))
        context.get_mutable_abstract_state(self._state_index).set_value(state)
        context.get_mutable_discrete_state(self._desired_index).SetFromVector(
            np.concatenate([state.qa_command, np.zeros_like(state.qa_command)]))

    def _return_rates(self, s: ControllerState, qa: np.ndarray,
                      measured: np.ndarray) -> np.ndarray:
        """Per joint, the fast return's rate this tick, rad/s [ours].

        The base rate holds no corner above finger_return_tip_speed; above
        it, a joint may go as fast as the tactile planes allow: the object
        is taken to be convex (the paper's cylinder), so it lies behind the
        tangent plane of every contact the hand sensed at the last probe
        (position and normal as sensed), and a corner in front of one of
        those planes by a distance d is at least d from the object. A joint
        may then carry its corners at most d - finger_return_clearance past
        where they are measured: its command's lead over the measured joint
        (the PD follows about a tick behind: at 12 rad/s 0.12 rad, 17 mm at a
        ring fingertip) plus this tick's step, so that a touch the guard
        sees a tick late has not pressed in, and a fast joint slows down
        before its lead runs out, not after; its rate also tapers to the
        base rate over the return's last ticks (finger_return_ramp_time)
        and stays within finger_return_speed and the model's velocity
        limit. Where no plane clears a corner by
        more than the margin, the joint returns at the base rate (faster
        than the clearance allows: the slow zone and the guard are what
        protect that part, as before). Needs the scratch context at the
        measured configuration `measured` (actuated positions, rad).
        """
        config = self._config
        direction = self._hand.closing_direction
        returning = (direction != 0) & (direction * (s.return_goal - qa) > 0)
        # [ours] A corner that k joints move while they return together (an
        # index fingertip: the base and the middle joint; a ring fingertip:
        # the ring joint and the palm cup) gets 1/k of its speed and of its
        # reach from each, so that together they hold it to
        # finger_return_tip_speed and to its reach (each at the full speed
        # took an index fingertip 3.9 mm in: 8 mm in one 10 ms step).
        shared, base = self._shared_levers(returning)
        if config.finger_return_ramp_time <= 0.0 or s.last_probe is None \
                or len(s.last_probe.positions) == 0 or not returning.any():
            return base
        ramped = ramped_return_rate(qa, s.return_goal, base,
                                    self._return_max_rate, config.finger_return_ramp_time)
        # Only joints whose ramp would take them above the base rate need
        # the planes (the others return at the base rate whatever they say).
        rows = np.flatnonzero(returning & (ramped > base))
        if len(rows) == 0:
            return base
        self._sync_kinematics()
        corners = self._corners_world().reshape(-1, 3)  # measured configuration
        probe = s.last_probe
        # In front of plane c: -(n_c . (x - p_c)) (n_c points into the object).
        ahead = -((corners[:, None, :] - probe.positions[None, :, :]) * probe.normals[None, :, :]
                  ).sum(axis=2)
        clearance = ahead.max(axis=1).reshape(self._corners_h.shape[:2])  # (R, 8)
        reach = np.maximum(clearance - config.finger_return_clearance, 0.0)
        # Per joint, the angle that carries its fastest-closing corner
        # relative to its share of the reach that far (corner levers taken at
        # the open preshape, where a finger is straight and they are
        # longest), less the command's lead, over a tick.
        shared = shared[rows]
        angle = np.divide(reach[None], shared, out=np.full(shared.shape, np.inf),
                          where=shared > 0).min(axis=(1, 2))
        lead = np.maximum(direction[rows] * (qa[rows] - measured[rows]), 0.0)
        allowed = np.maximum(angle - lead, 0.0) / config.period
        rates = base.copy()
        rates[rows] = np.maximum(base[rows], np.minimum(ramped[rows], allowed))
        return rates

    def _shared_levers(self, returning: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For one set of returning joints: each joint's share of every
        corner lever, (J, R, 8), m/rad, and its base return rate, (J,),
        rad/s (see `_return_rates`). They depend on the set alone, and a
        trial's returns go through 15-30 sets, so each is worked out once
        (every tick, they cost about 45 us of each call's 210)."""
        key = returning.tobytes()
        cached = self._shared_cache.get(key)
        if cached is None:
            if len(self._shared_cache) >= 512:  # 20 kB each; a trial adds about ten
                self._shared_cache.clear()
            levers = self._corner_levers
            moving = returning[:, None, None] & (levers > 0)
            shared = levers * np.maximum(moving.sum(axis=0), 1)[None]  # (J, R, 8)
            longest = shared.max(axis=(1, 2))
            base = np.where(longest > 0, np.minimum(
                self._return_max_rate,
                self._config.finger_return_tip_speed / np.maximum(longest, 1e-9)),
                self._return_rate)
            shared.flags.writeable = False
            base.flags.writeable = False
            cached = self._shared_cache[key] = (shared, base)
        return cached

    def _sync_kinematics(self) -> None:
        """Puts this tick's measured positions into the scratch context."""
        if self._q_pending is not None:
            self._plant.SetPositions(self._scratch, self._kin.robot, self._q_pending)
            self._q_pending = None

    def _point_world(self, body_index: int, p_BQ: np.ndarray) -> np.ndarray:
        body = self._bodies[body_index]
        return body.body_frame().CalcPoseInWorld(self._scratch).multiply(p_BQ)

    def _resolved_rate(self, qa: np.ndarray, targets, mask: np.ndarray,
                       gain: float) -> tuple[np.ndarray, float, float]:
        """One resolved-rate step on the augmented Jacobian (paper eq. 4),
        each point's rate `gain` times its error, capped at MAX_POINT_SPEED.

        Returns:
            (new command, largest point error (m), joint speed (rad/s)).
        """
        dt = self._config.period
        rows, rates, worst = [], [], 0.0
        # Consecutive targets on one body share one pose and one Jacobian call.
        for _, group in itertools.groupby(targets, key=lambda g: g.body_index):
            group = list(group)
            frame = self._bodies[group[0].body_index].body_frame()
            X_WB = frame.CalcPoseInWorld(self._scratch)
            points = np.array([target.p_BQ for target in group])
            for target, p_BQ in zip(group, points, strict=True):
                error = target.p_WQ_target - X_WB.multiply(p_BQ)
                # sqrt of the dot: what np.linalg.norm computes for a vector.
                worst = max(worst, math.sqrt(error @ error))
                rate = gain * error
                speed = math.sqrt(rate @ rate)
                if speed > MAX_POINT_SPEED:
                    rate *= MAX_POINT_SPEED / speed
                rates.append(rate)
            rows.append(self._kin.points_jacobian(self._scratch, frame, points))
        if not rows:
            return qa, 0.0, 0.0
        J = np.vstack(rows)[:, mask]
        dq = damped_least_squares(J, np.concatenate(rates), self._config.damping)
        step = np.zeros_like(qa)
        step[mask] = dq * dt
        new = (qa + step).clip(self._lower, self._upper)
        return new, worst, float(np.linalg.norm(dq))

    def _point_velocity_step(self, qa: np.ndarray, points, velocities, mask) -> np.ndarray:
        rows = [self._kin.points_jacobian(self._scratch, self._bodies[b].body_frame(),
                                          np.array([p for _, p in group]))
                for b, group in itertools.groupby(points, key=lambda point: point[0])]
        J = np.vstack(rows)[:, mask]
        dq = damped_least_squares(J, np.concatenate(velocities), self._config.damping)
        step = np.zeros_like(qa)
        step[mask] = dq * self._config.period
        return (qa + step).clip(self._lower, self._upper)

    # ------------------------------------------------------------------ update
    def _update(self, context, state):
        s = self._state(context)
        if s.mode == Mode.DONE:
            return EventStatus.ReachedTermination(self, "all probes taken")
        t = context.get_time()
        q = self._robot_state.Eval(context)[:self._nq]
        # The scratch context gets these positions only if the phase needs
        # kinematics (closing the fingers does not, until it senses).
        self._q_pending = q
        measured = self._kin.actuated_positions(q)
        touching = self._force.Eval(context) > self._config.contact_force_threshold
        new = self._handlers[s.mode](context, s, t, touching, measured)
        if new.mode != s.mode:
            rate = np.zeros_like(new.qa_command)
        else:
            rate = (new.qa_command - s.qa_command) / self._config.period
        state.get_mutable_abstract_state(self._state_index).set_value(new)
        desired = state.get_mutable_discrete_state(self._desired_index).get_mutable_value()
        na = len(rate)
        desired[:na] = new.qa_command
        desired[na:] = rate
        if new.probes_done != s.probes_done:
            state.get_mutable_discrete_state(self._probes_index).SetFromVector(
                [new.probes_done])
        # Entering DONE is a normal step: the next tick terminates, so that the
        # logger, ticking with it, still records the last probe.
        return EventStatus.Succeeded()

    def _enter(self, s: ControllerState, mode: Mode, t: float, **changes) -> ControllerState:
        return s.evolve(mode=mode, phase_start=t, **changes)

    def _approach_palm(self, context, s, t, touching, measured):
        """Guarded approach of the palm along its normal [ours].

        Resolved-rate on the arm: each palm pad not yet touching moves along
        the palm's normal at palm_speed; every region that touches holds its
        contact point still, so the palm pivots about it to bring the other
        pad down. Ends when both pads touch, `PALM_SETTLE_TIME` after the
        first touch, or after palm_close_time; the arm then presses
        PALM_PRESS further so that the pads keep a light contact while the
        fingers close.
        """
        hand, config = self._hand, self._config
        self._sync_kinematics()
        pads = [bool(touching[i]) for i in hand.palm_pads]
        first = s.first_palm_touch
        qa_start = s.qa_command
        if touching.any() and first < 0:
            first = t
            # The guard trips: take the arm's command back to where the arm
            # is, so that no force stored in its lag presses on the object.
            qa_start = np.where(hand.arm_mask, measured, s.qa_command)
        palm = self._bodies[hand.palm_body_index]
        X_WP = palm.body_frame().CalcPoseInWorld(self._scratch)
        z_W = X_WP.rotation().col(2)
        done = palm_approach_done(t, s.phase_start, sum(pads), first,
                                  settle_time=PALM_SETTLE_TIME,
                                  max_time=config.palm_close_time)
        speed = config.palm_speed
        if first < 0 and s.approach_travel < s.approach_fast:
            # Re-acquisition [ours]: the palm comes back fast over its measured
            # gap to where it sensed (less a slow zone), then slows down for
            # the contact.
            speed = config.palm_return_speed
        if done:
            # One last step that presses the palm in by PALM_PRESS.
            speed = PALM_PRESS / config.period
        points, velocities = [], []
        for k in range(len(hand.palm_pads)):
            points.append((hand.palm_body_index, hand.palm_pad_points[k]))
            velocities.append(speed * z_W if (done or not pads[k]) else np.zeros(3))
        if not touching.any():
            # The wrist comes along, so the palm translates without turning.
            points.append((hand.palm_body_index, np.zeros(3)))
            velocities.append(speed * z_W)
        elif not done:
            positions = self._position.Eval(context).reshape(-1, 3)
            for i in np.flatnonzero(touching):
                if i in hand.palm_pads:
                    continue
                body_index = hand.region_body_index[i]
                X_WB = self._bodies[body_index].body_frame().CalcPoseInWorld(self._scratch)
                points.append((body_index, X_WB.inverse().multiply(positions[i])))
                velocities.append(np.zeros(3))
        qa = self._point_velocity_step(qa_start, points, velocities, hand.arm_mask)
        if s.return_goal is not None:
            # Re-acquisition [ours]: while the palm comes back, the hand joints
            # return through their lift's opening (less the slow zone, which
            # CLOSE_FINGERS takes slowly in the proximal-to-distal order);
            # guarded like every closing motion.
            # (return_step leaves the arm's joints alone: they do not close.)
            blocked = self._blocked(context)
            qa = return_step(qa, hand.closing_direction, s.return_goal,
                             self._return_rates(s, qa, measured), config.period, blocked)
        if done:
            return self._enter(s, Mode.CLOSE_FINGERS, t, first_palm_touch=-1.0,
                               qa_command=qa, stopped=np.zeros_like(s.stopped))
        return s.evolve(qa_command=qa, first_palm_touch=first,
                        approach_travel=s.approach_travel + speed * config.period)

    def _close_fingers(self, context, s, t, touching, measured):
        hand, config = self._hand, self._config
        blocked = self._blocked(context)
        newly = blocked & ~s.stopped & (hand.closing_direction != 0)
        # A joint that trips its guard holds where it is (light contact).
        held = measured + hand.closing_direction * FINGER_PRESS
        qa_start = np.where(newly, held.clip(self._lower, self._upper), s.qa_command)
        stopped = s.stopped | blocked
        qa, stopped = closing_step(qa_start, stopped, hand.closing_direction,
                                   self._closed, self._closing_rate, config.period,
                                   self._proximal, return_goal=s.return_goal,
                                   return_rate=None if s.return_goal is None else
                                   self._return_rates(s, qa_start, measured))
        closing = hand.closing_direction != 0
        if stopped[closing].all() or t - s.phase_start >= config.max_phase_time:
            return self._sense(context, s.evolve(qa_command=qa), t, touching)
        return s.evolve(qa_command=qa, stopped=stopped)

    def _sense(self, context, s, t, touching):
        """Sense, compute the active space's displacement, and start lifting."""
        hand, config = self._hand, self._config
        self._sync_kinematics()
        positions = self._position.Eval(context).reshape(-1, 3)
        normals = self._normal.Eval(context).reshape(-1, 3)
        forces = self._force.Eval(context)
        in_contact = [i for i in range(len(hand.region_names))
                      if touching[i] and np.linalg.norm(normals[i]) > 0.5]
        space_index = int(round(self._active_space.Eval(context)[0]))
        space = self._spaces[space_index]
        sensed = {hand.region_names[i]: (positions[i], normals[i]) for i in in_contact}
        deltas = space_displacements(
            space, sensed, step_size=config.step_size, max_step=config.max_step,
            assumed_radius=config.assumed_radius)
        f, m = space_wrench(space, sensed)
        snapshot = ProbeSnapshot(
            probe=s.probes_done + 1, time=t, space_index=space_index,
            regions=tuple(hand.region_names[i] for i in in_contact),
            positions=positions[in_contact].copy(), normals=normals[in_contact].copy(),
            forces=forces[in_contact].copy(),
            displacements=np.array([deltas.get(hand.region_names[i], np.zeros(3))
                                    for i in in_contact]).reshape(-1, 3))
        probes_done = s.probes_done + 1
        mode = next_mode(Mode.CLOSE_FINGERS, probes_done=probes_done,
                         probes_total=self._probes)
        pending = []
        for i in in_contact:
            name = hand.region_names[i]
            delta = deltas.get(name)
            if delta is None or not np.any(delta):
                continue
            body_index = hand.region_body_index[i]
            body = self._bodies[body_index]
            p_BQ = body.body_frame().CalcPoseInWorld(self._scratch).inverse().multiply(
                positions[i])
            pending.append((name, body_index, p_BQ, np.asarray(delta)))
        # Lift: the palm backs off along its normal, keeping its orientation
        # (three points of the palm move together); hand joints open.
        palm = self._bodies[hand.palm_body_index]
        X_WP = palm.body_frame().CalcPoseInWorld(self._scratch)
        back = -config.lift_distance * X_WP.rotation().col(2)
        lift_targets = tuple(
            MotionTarget("palm", hand.palm_body_index, p, X_WP.multiply(p) + back)
            for p in (hand.palm_pad_points[0], hand.palm_pad_points[1], np.zeros(3)))
        # Where the palm pads were when the hand sensed (in touch, or nearly):
        # after the displacement the palm may come back fast over its gap
        # from there along its normal, less the slow zone (the controller's
        # own motion and kinematics, no object geometry).
        pads_sensed = np.array([X_WP.multiply(p) for p in hand.palm_pad_points])
        # Every tactile corner where the hand sensed (measured configuration):
        # the fast return stops short of these by how far the hand's own
        # motion since has carried them (see `_return_plan`).
        corners_sensed = self._corners_world()
        lift_goal = np.where(
            hand.closing_direction != 0,
            np.clip(s.qa_command - hand.closing_direction * config.finger_lift,
                    self._open_lower, self._open_upper),
            s.qa_command)
        return self._enter(
            s, mode, t, probes_done=probes_done, last_probe=snapshot, lift_goal=lift_goal,
            lift_opening=s.qa_command - lift_goal, pads_sensed=pads_sensed,
            corners_sensed=corners_sensed,
            space_error=float(f @ f + m @ m), targets=lift_targets,
            pending=tuple(pending), qa_command=s.qa_command)

    def _lift(self, context, s, t, touching, measured):
        hand, config = self._hand, self._config
        self._sync_kinematics()
        # [ours] While a finger or thumb region still touches, the palm backs
        # off only at the displacement's gentler gain (backing off fast with
        # fingers wrapped round the far side pulls them into the object);
        # once only palm pads touch, or none, at lift_rate_gain.
        fingers_touch = bool(np.any(np.delete(touching, hand.palm_pads)))
        gain = config.rate_gain if fingers_touch else config.lift_rate_gain
        qa, worst, _ = self._resolved_rate(s.qa_command, s.targets, hand.arm_mask, gain)
        qa, hand_done = self._open_hand(s, qa)
        # [ours] A displacement that moves only the arm (palmar) need not
        # wait for the hand to open: it starts once the palm has lifted and
        # nothing touches, and the hand opens on during it.
        space = self._spaces[s.last_probe.space_index]
        clear = not space.move_hand and not touching.any()
        elapsed = t - s.phase_start
        if ((hand_done or clear) and worst < config.lift_tolerance) \
                or elapsed >= config.max_phase_time:
            targets = []
            self._plant.SetPositions(self._scratch, self._kin.robot, self._kin.full_positions(qa))
            for name, body_index, p_BQ, delta in s.pending:
                targets.append(MotionTarget(name, body_index, p_BQ,
                                            self._point_world(body_index, p_BQ) + delta))
            return self._enter(s, Mode.DISPLACE, t, qa_command=qa, targets=tuple(targets),
                               pending=(), best_error=float("inf"), best_time=t)
        return s.evolve(qa_command=qa)

    def _open_hand(self, s: ControllerState, qa: np.ndarray) -> tuple[np.ndarray, bool]:
        """One tick of the hand's opening toward the lift goal set at
        sensing, ramped from the closing rate up to finger_open_speed and back
        down near the goal (opening cannot hit the object).

        Returns:
            (qa with the closing joints stepped, whether they are there).
        """
        opening = self._hand.closing_direction != 0
        config = self._config
        # [ours] The opening starts at the closing rate and rises by the
        # angle opened so far over finger_open_ramp_time, up to
        # finger_open_speed, and tapers back to the closing rate by the angle
        # still to open over the same time. SAP adds a joint's limit
        # constraint only when the step's start state is near the limit, so
        # a joint that meets it fast passes it by about its speed times one
        # 10 ms step: opening every joint at full rate in one tick released
        # all the contacts in one step, and the jolt took the palm cup
        # 0.021 rad past its open limit; arriving at its (open-limit) goal
        # at 12 rad/s took it 0.022 rad past.
        rate = self._open_rate
        if config.finger_open_ramp_time > 0.0:
            opened = np.abs(s.qa_command - (s.lift_goal + s.lift_opening))
            rate = np.minimum(
                ramped_return_rate(s.qa_command, s.lift_goal, self._closing_rate,
                                   self._open_rate, config.finger_open_ramp_time),
                self._closing_rate + opened / config.finger_open_ramp_time)
        max_step = rate * config.period
        step = (s.lift_goal - s.qa_command).clip(-max_step, max_step)
        qa = qa.copy()
        qa[opening] = s.qa_command[opening] + step[opening]
        return qa, bool(np.all(np.abs(s.lift_goal - qa)[opening] < 1e-6))

    def _palm_gap(self, pads_sensed: np.ndarray) -> float:
        """How far (m) the palm pads now are behind where they sensed, along
        the palm's normal (the nearer pad; measured configuration)."""
        X_WP = self._bodies[self._hand.palm_body_index].body_frame().CalcPoseInWorld(
            self._scratch)
        z_W = X_WP.rotation().col(2)
        return min(float((sensed - X_WP.multiply(p)) @ z_W)
                   for sensed, p in zip(pads_sensed, self._hand.palm_pad_points, strict=True))

    def _corners_world(self) -> np.ndarray:
        """(R, 8, 3) every tactile region's corners in the world at the
        scratch context's configuration, m."""
        scratch = self._scratch
        poses = np.array([frame.CalcPoseInWorld(scratch).GetAsMatrix34()
                          for frame in self._region_frames])
        return np.einsum("rij,rkj->rki", poses, self._corners_h)

    def _corners_at(self, qa: np.ndarray) -> np.ndarray:
        """`_corners_world` at actuated configuration qa (leaves the scratch
        context there)."""
        self._plant.SetPositions(self._scratch, self._kin.robot, self._kin.full_positions(qa))
        return self._corners_world()

    def _per_joint(self, per_region: np.ndarray) -> np.ndarray:
        """Per actuated joint, the largest of `per_region` over the regions
        it moves (0 for joints that do not close)."""
        hand = self._hand
        per_joint = np.where(hand.joint_region_mask, per_region[None, :], 0.0).max(axis=1)
        return np.where(hand.closing_direction != 0, per_joint, 0.0)

    def _return_plan(self, s: ControllerState, qa: np.ndarray) -> np.ndarray:
        """Per closing joint, the re-grasp's extra slow zone (rad): how far
        the tactile corners it moves have been carried between sensing
        (`s.corners_sensed`, measured) and the full return's configuration
        (qa, the command at the displacement's end, with the closing joints
        back through their lift's opening), over its lever; 0 for other
        joints. Forward kinematics of the controller's own commands: the
        palm's motion, the displacement's joint motion and the guard's
        press, no object geometry. Leaves the scratch context at qa_full.
        """
        closing = self._hand.closing_direction != 0
        qa_full = np.where(closing, qa + s.lift_opening, qa)
        moved = np.linalg.norm(self._corners_at(qa_full) - s.corners_sensed, axis=2).max(axis=1)
        return np.where(self._levers > 0,
                        self._per_joint(moved) / np.maximum(self._levers, 1e-9), 0.0)

    def _felt(self, context) -> np.ndarray:
        """(R,) bool: the regions with any contact force this tick.

        [ours] The closing guard trips on these, not only on light contact
        (contact_force_threshold, which sensing uses): a phalanx's box corner
        1.4 mm into the object can bear less than 0.05 N, and the finger went
        on another 1.6 mm (3.04 mm in) before it counted as touching.
        """
        return self._force.Eval(context) > 0.0

    def _blocked(self, context) -> np.ndarray:
        """(J,) bool: `joints_blocked` by the regions `_felt` this tick (kept
        per touch pattern, read-only: a trial meets a few hundred)."""
        felt = self._felt(context)
        key = felt.tobytes()
        blocked = self._blocked_cache.get(key)
        if blocked is None:
            if len(self._blocked_cache) >= 4096:
                self._blocked_cache.clear()
            blocked = joints_blocked(felt, self._hand.joint_region_mask)
            blocked.flags.writeable = False
            self._blocked_cache[key] = blocked
        return blocked

    def _collided(self, context) -> bool:
        return bool(np.any(self._force.Eval(context) > GUARD_FORCE))

    def _displace_mask(self, space: OppositionSpace) -> np.ndarray:
        mask = np.zeros_like(self._hand.arm_mask)
        if space.move_arm:
            mask |= self._hand.arm_mask
        if space.move_hand:
            mask |= ~self._hand.arm_mask
        return mask

    def _displace(self, context, s, t, touching, measured):
        config = self._config
        self._sync_kinematics()
        space = self._spaces[s.last_probe.space_index]
        qa, worst, speed = self._resolved_rate(s.qa_command, s.targets,
                                               self._displace_mask(space), config.rate_gain)
        elapsed = t - s.phase_start
        best_error, best_time = s.best_error, s.best_time
        if worst < best_error * (1.0 - STALL_PROGRESS):
            best_error, best_time = worst, t
        stalled = elapsed > 2 * config.period and (
            speed < STALL_JOINT_SPEED or t - best_time >= STALL_TIME)
        hand_done = True
        if not space.move_hand:
            # The hand goes on opening (see _lift); the displacement ends
            # once it is open too.
            qa, hand_done = self._open_hand(s, qa)
        collided = self._collided(context)
        if collided:
            qa = np.clip(measured, self._lower, self._upper)
        moved = not s.targets or worst < config.motion_tolerance or stalled
        if (moved and hand_done) or collided or elapsed >= config.max_phase_time:
            # The palm comes back fast only from a clear lift (a displacement
            # that ended touching, its guard tripped, approaches slowly); the
            # hand joints' return is guarded joint by joint.
            hand, clear = self._hand, not collided and not touching.any()
            approach_fast = self._palm_gap(s.pads_sensed) - config.palm_slow_zone \
                if clear else 0.0
            extra_slow = self._return_plan(s, qa)
            return_goal = np.where(
                hand.closing_direction != 0,
                reacquire_goal(qa, s.lift_opening, hand.closing_direction,
                               self._slow_angle + extra_slow),
                qa)
            return self._enter(s, Mode.APPROACH_PALM, t, qa_command=qa, targets=(),
                               first_palm_touch=-1.0, return_goal=return_goal,
                               approach_fast=approach_fast, approach_travel=0.0)
        return s.evolve(qa_command=qa, best_error=best_error, best_time=best_time)
