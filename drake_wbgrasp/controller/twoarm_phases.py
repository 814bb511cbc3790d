"""The probe's phases for a robot with two hands, on physics.

[paper section 4.3] "The robot first grasps the object with two arms, each
arm terminated with a single virtual finger ... the thumb and fingers are
recognised as two separate virtual fingers. These contacts are displaced on
the object surface without significantly moving the arms". The one-hand
phases (`phases.Phases`) drive one palm, one arm and one set of fingers.
`TwoArmPhases` runs the same phases on the whole robot with these changes:

- The re-acquisition (the palm's approach and pivot, the fingers' return
  and closing) runs once per hand, both hands at once [ours: the two arms
  reach together, as a person's do; the object is welded in a trial, so
  one hand's touch does not move it under the other]. Each hand runs the
  one-hand phases on its own view of the robot (`robot_description.
  describe_sides`: its palm, its arm, its closing joints) and feels only its
  hand's own tactile regions (its palm's and its digits'; its arm's
  sleeves are the hug's and the arm guard's); its commands change only its
  own joints. The probe is sensed once both hands have closed.
- The lift backs both palms off along their own normals; a return to the
  best grasp holds both palms' three points (`lift_targets`,
  `hold_targets`).
- A displacement moves the joints the active stage may move
  (`hand_model.space_joint_mask`: "without significantly moving the arms"
  is the arm's joints held, the wrist's free where the space says so), as
  the kinematic world's two-armed probe does.
- The arm's guard [ours]: a hand's palm approach (and pivot) ends as soon
  as a region on its arm short of the palm (a sleeve) presses
  harder than `phases.GUARD_FORCE`, the arm's command taken back to where
  the arm is measured, and its fingers close from there. The one-hand robot
  has no arm regions; the kinematic world ends every guarded motion where
  geometry would go inside. Without it a sleeve that holds a palm off the
  box is pressed on by the approach probe after probe (4.2 mm deep by the
  third probe of the box's trial 1, found in the first full box run).
- The lift keeps every tactile corner off the contacts sensed at the
  last probe, as the displacement does (`SpeedLaws.corner_clearance`): a
  corner at a sensed contact moves along its plane or away [ours: two palms
  backing off on arms with sleeves are not a palm moving straight back; in
  the same trial the lifts pressed the sleeve 3.4 mm in by probe 7].
- The hug [ours, as the kinematic world's `twoarm_probe`]: in an experiment
  one of whose stages uses the arms' sleeves (the drum's arms and chest),
  each hand's re-acquisition starts by closing its arm: its forearm sleeve's
  centre moves toward the body's midline (the robot's sagittal plane: it
  knows its body, not the object) at palm_speed, the palm's three points
  held still (one resolved-rate target set, the least-squares compromise of
  both), guarded: it ends when the sleeve touches, when any of the hand's
  regions presses harder than `phases.GUARD_FORCE`, or once the sleeve's
  centre has been asked to move `twoarm_probe.HUG_REACH`.
- A region that no joint moves (the chest) is a constant contact: it is
  sensed, but the lift, the displacement and the return to the best grasp
  do not feel it (it would make "nothing touches" false for good).

Sensing, scoring and the search are shared unchanged (`sensing.Sensing`).
"""

from __future__ import annotations

import numpy as np

from drake_wbgrasp.controller.hand_model import HandKinematics, space_joint_mask
from drake_wbgrasp.controller.phases import GUARD_FORCE, Phases
from drake_wbgrasp.controller.probe import ControllerState, Mode, Tick
from drake_wbgrasp.controller.robot_description import own_regions
from drake_wbgrasp.controller.speed_laws import SpeedLaws
from drake_wbgrasp.controller.twoarm_probe import HUG_REACH, forearm_sleeve, hug_point


class _Closed:
    """A hand's sensing stand-in: its closing's end marks the hand done (the
    probe is sensed on the whole robot once every hand is)."""

    @staticmethod
    def sense(tick, s: ControllerState) -> ControllerState:
        return s.evolve(mode=Mode.DONE, phase_start=tick.time)


class TwoArmPhases(Phases):
    """The phases of a two-handed robot (see the module).

    Args:
        hk, laws: the whole robot's kinematics and speed laws (its
            description's palm is the first hand's; its arm mask both arms).
        sides: one `HandDescription` view per hand (`describe_sides`).
        preshape: the open preshape (each hand's speed laws take their
            levers there).
        config, spaces, probes, moment_length: as `Phases`.
    """

    def __init__(self, hk: HandKinematics, laws: SpeedLaws, *, sides, preshape: np.ndarray,
                 config, spaces, probes: int, moment_length: float):
        super().__init__(hk, laws, config=config, spaces=spaces, probes=probes,
                         moment_length=moment_length)
        self.sides = []
        for view in sides:
            side_hk = HandKinematics(hk.kin, view, damping=config.damping, period=config.period)
            side_hk.set_hand_levers(preshape)
            side = Phases(side_hk, SpeedLaws(side_hk, config, preshape), config=config,
                          spaces=spaces, probes=probes, moment_length=moment_length)
            side.sensing = _Closed()
            self.sides.append(side)
        self.own_regions = [own_regions(side.hand) for side in self.sides]
        # Each hand's arm regions (its sleeves): on a link of its arm short of
        # the palm, moved by none of its hand's joints.
        self.arm_regions = [
            own & ~side.hand.joint_region_mask[~side.hand.arm_mask].any(axis=0)
            & (np.asarray(side.hand.region_body_index) != side.hand.palm_body_index)
            for own, side in zip(self.own_regions, self.sides, strict=True)]
        # The hand's own regions less its arm's: what its one-hand phases feel.
        self.hand_regions = [own & ~arm for own, arm in
                             zip(self.own_regions, self.arm_regions, strict=True)]
        # Regions no joint moves (the chest): a constant contact, sensed but
        # no part of any motion's guard or of "nothing touches".
        self.fixed_regions = ~self.hand.joint_region_mask.any(axis=0)
        self.own_joints = [side.hand.arm_mask | (side.hand.closing_direction != 0)
                           for side in self.sides]
        used = {r for space in self.spaces for r in space.regions()}
        self.hug = any(name.endswith("_sleeve") for name in used)
        self.sleeves = [forearm_sleeve(self.hand, own) for own in self.own_regions]

    def handler(self, mode: Mode):
        if mode in (Mode.APPROACH_PALM, Mode.CLOSE_FINGERS):
            return self.reacquire
        phase = super().handler(mode)
        return lambda tick, s: phase(self._masked(tick, ~self.fixed_regions), s)

    # ------------------------------------------- what differs from one hand
    def displace_mask(self, space) -> np.ndarray:
        return space_joint_mask(space, self.hand)

    def lift_clearance(self, s: ControllerState):
        """The displacement's corner bounds for the lift too: a tactile
        corner at a contact sensed at the last probe (a sleeve on the
        object) moves along its plane or away, never into it."""
        self.hk.sync()
        return self.laws.corner_clearance(s)

    def moves_hand(self, space) -> bool:
        return bool(self.displace_mask(space)[~self.hand.arm_mask].any())

    def lift_targets(self) -> tuple:
        """Every palm's three points backed off along its own normal."""
        self._sync_sides()
        return tuple(t for side in self.sides for t in side.lift_targets())

    def hold_targets(self) -> tuple:
        """Every palm's three points where they are (the scratch context's
        configuration, which the whole robot's caller set)."""
        self._sync_sides()
        return tuple(t for side in self.sides for t in side.hold_targets())

    def pads_world(self) -> np.ndarray:
        """(S, 2, 3) every hand's palm pads, world, m."""
        self._sync_sides()
        return np.array([side.pads_world() for side in self.sides])

    def palm_gap(self, pads_sensed: np.ndarray) -> np.ndarray:
        """(S,) each palm's gap behind where it sensed (`Phases.palm_gap`)."""
        self._sync_sides()
        return np.array([side.palm_gap(pads) for side, pads in
                         zip(self.sides, pads_sensed, strict=True)])

    def _sync_sides(self) -> None:
        """Each hand's scratch context at the whole robot's."""
        self.hk.sync()
        q = self.hk.plant.GetPositions(self.hk.scratch, self.hk.kin.robot)
        for side in self.sides:
            side.hk.measure(q)
            side.hk.sync()

    # ------------------------------------------------------ the re-acquire
    def _start_sides(self, tick: Tick, s: ControllerState) -> tuple:
        """Each hand's state at the start of a re-acquisition."""
        fast = np.broadcast_to(np.asarray(s.approach_fast, dtype=float), (len(self.sides),))
        first = Mode.HUG if self.hug else Mode.APPROACH_PALM
        return tuple(s.evolve(mode=first, phase_start=tick.time, approach_fast=float(f),
                              approach_travel=0.0, first_palm_touch=-1.0)
                     for f in fast)

    @staticmethod
    def _masked(tick: Tick, felt: np.ndarray) -> Tick:
        """`tick` with only the `felt` regions' force and touch."""
        return Tick(time=tick.time, q=tick.q, measured=tick.measured,
                    force=np.where(felt, tick.force, 0.0), touching=tick.touching & felt,
                    space_index=tick.space_index, contacts=tick.contacts,
                    positions_only=tick.positions_only)

    def reacquire(self, tick: Tick, s: ControllerState) -> ControllerState:
        """One tick of every hand's re-acquisition; the probe is sensed on
        the whole robot once every hand has closed."""
        sides = s.sides or self._start_sides(tick, s)
        qa = s.qa_command
        new_sides = []
        for k, (side, side_s) in enumerate(zip(self.sides, sides, strict=True)):
            if side_s.mode == Mode.DONE:
                new_sides.append(side_s)
                continue
            side.hk.measure(tick.q)
            side_s = side_s.evolve(qa_command=qa)
            if side_s.mode == Mode.HUG:
                new = self.hug_arm(side, self.sleeves[k],
                                   self._masked(tick, self.own_regions[k]), side_s)
            elif side_s.mode == Mode.APPROACH_PALM and np.any(
                    tick.force[self.arm_regions[k]] > GUARD_FORCE):
                qa_arm = np.where(side.hand.arm_mask, tick.measured, side_s.qa_command)
                new = side.enter(side_s, Mode.CLOSE_FINGERS, tick.time, first_palm_touch=-1.0,
                                 qa_command=np.clip(qa_arm, side.lower, side.upper),
                                 stopped=np.zeros_like(side_s.stopped), touch_points=(),
                                 wrapping=(False,) * len(side.hand.digits))
            else:
                new = side.handler(side_s.mode)(self._masked(tick, self.hand_regions[k]),
                                                side_s)
            qa = np.where(self.own_joints[k], new.qa_command, qa)
            new_sides.append(new)
        if all(side_s.mode == Mode.DONE for side_s in new_sides):
            touch_points = tuple(p for side_s in new_sides for p in side_s.touch_points)
            return self.sensing.sense(tick, s.evolve(qa_command=qa, sides=(),
                                                     touch_points=touch_points))
        mode = Mode.APPROACH_PALM if any(side_s.mode in (Mode.HUG, Mode.APPROACH_PALM)
                                         for side_s in new_sides) else Mode.CLOSE_FINGERS
        return s.evolve(mode=mode, qa_command=qa, sides=tuple(new_sides))

    def switched_joints(self, s: ControllerState, new: ControllerState) -> np.ndarray:
        """(J,) the joints of every hand whose phase changed this tick (their
        command steps as a phase's last or first does: no rate is fed
        forward on them, as on every joint when the whole robot's does)."""
        switched = np.zeros_like(self.hand.arm_mask)
        if len(s.sides) == len(new.sides):
            for k, (old, now) in enumerate(zip(s.sides, new.sides, strict=True)):
                if old.mode != now.mode:
                    switched |= self.own_joints[k]
        return switched

    def hug_arm(self, side: Phases, sleeve: int | None, tick: Tick,
                s: ControllerState) -> ControllerState:
        """One tick of an arm's hug (see the module); then its approach."""
        config, hand, hk = self.config, side.hand, side.hk
        done = sleeve is None or bool(tick.touching[sleeve]) \
            or bool(np.any(tick.force > GUARD_FORCE)) \
            or s.approach_travel >= HUG_REACH \
            or tick.time - s.phase_start >= config.max_phase_time
        if done:
            # Where the arm is, so that no lag is stored against the object.
            qa = np.where(hand.arm_mask, tick.measured, s.qa_command) \
                if sleeve is not None and tick.force.any() else s.qa_command
            return side.enter(s, Mode.APPROACH_PALM, tick.time, qa_command=qa,
                              approach_travel=0.0)
        hk.sync()
        body, p_BQ, _, inward = hug_point(hk, hand, sleeve)
        points = [(body, p_BQ)] + [(hand.palm_body_index, p) for p in hk.palm_points()]
        velocities = [config.palm_speed * inward] + [np.zeros(3)] * 3
        qa = hk.point_velocity_step(s.qa_command, points, velocities, hand.arm_mask,
                                    side.lower, side.upper)
        return s.evolve(qa_command=qa,
                        approach_travel=s.approach_travel + config.palm_speed * config.period)

