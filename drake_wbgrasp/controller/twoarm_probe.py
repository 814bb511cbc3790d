"""One probe of a robot with two hands in the kinematic world: each hand's
phases done in turn, the displacement on both at once.

[paper section 4.3] "The robot first grasps the object with two arms, each
arm terminated with a single virtual finger ... the thumb and fingers are
recognised as two separate virtual fingers. These contacts are displaced on
the object surface without significantly moving the arms". As for one hand
(`kinematic_probe`, docs/method.md "A probe, phase by phase"), every probe
closes the whole robot on the object whatever the active stage: both
hands' lifts, then the stage's displacement (one resolved-rate motion on the
augmented Jacobian of every displaced contact, paper eq. 4, over the joints
the stage may move: `hand_model.space_joint_mask`), then each hand's palm
return, approach and pivot, its fingers' return and closing, right hand
first; sensing is scored by the rule both worlds share
(`sensing.score_probe`). Each hand's motions are the one-hand world's
(`kinematic_motions.KinematicMotions` on that hand's view of the robot:
its palm, its arm, its closing joints, the regions it feels).

[ours] A displacement that the world stops (a region would go inside the
object) ends there; the one-hand world instead lifts its palm further and
goes on (`KinematicMotions.resolved_rate(lift_clear=True)`), which moves
one palm only.

[ours] The hug: in an experiment one of whose stages uses the arms' sleeves
(the drum's arms and chest), every probe first closes each arm as the
fingers close: before its palm's approach, the arm's joints drive its
forearm sleeve's centre toward the body's midline (the robot's own sagittal
plane: it knows its body, not the object) with the palm's three points held
where they are (one resolved-rate target set, the least-squares compromise
of both: the elbow swings in about the hand), a guarded motion that stops
where the sleeve touches or other geometry would go inside, the sleeve's
centre asked to move HUG_REACH.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_wbgrasp.controller.hand_model import space_joint_mask
from drake_wbgrasp.controller.kinematic_motions import KinematicMotions, MotionLog
from drake_wbgrasp.controller.kinematic_probe import (
    KinematicState,
    KinematicStats,
    closed_probe_stats,
    return_and_displace,
    score_sensed,
)
from drake_wbgrasp.controller.probe import MotionTarget

#: [ours] The farthest a hug moves a forearm sleeve's centre, m: a safety
#: bound (a forearm beside the object a start's clearance away touches it
#: long before).
HUG_REACH = 0.10


def forearm_sleeve(hand, own: np.ndarray) -> int | None:
    """The index of the forearm sleeve among the regions `own` (a hand's
    view's own regions), or None."""
    sleeves = [r for r, name in enumerate(hand.region_names)
               if own[r] and name.endswith("forearm_sleeve")]
    return sleeves[0] if sleeves else None


def hug_point(hk, hand, r: int) -> tuple:
    """(body index, p_BQ, p_WQ, inward) of sleeve r's centre for a hug: the
    unit direction toward the robot's midline (its sagittal plane, y = 0),
    at the scratch context's configuration."""
    body, p_BQ = hand.region_body_index[r], np.mean(hand.region_corners[r], axis=0)
    p_WQ = hk.point_world(body, p_BQ)
    return body, p_BQ, p_WQ, np.array([0.0, -np.sign(p_WQ[1]), 0.0])


class TwoArmProbe:
    """Runs one probe of a two-handed robot (see the module).

    Args:
        full: the motions on the whole robot's description (the
            displacement, the returns to a best grasp).
        sides: each hand's motions (its own view of the robot).
        spaces: the stages the sequencer's indices name.
        config: the controller's parameters.
        probes: probes per trial.
        moment_length: L of eps = f'f + m'm / L^2, m.
    """

    def __init__(self, full: KinematicMotions, sides: tuple[KinematicMotions, ...], *,
                 spaces, config, probes: int, moment_length: float):
        self.full, self.sides = full, tuple(sides)
        self.spaces = list(spaces)
        self.config = config
        self.probes = int(probes)
        self.moment_length = moment_length
        self.oracle = full.oracle
        names = full.hand.region_names
        self.hug = any(names[i].endswith("_sleeve") for space in self.spaces
                       for i in [names.index(r) for r in space.regions()])

    def _share_log(self, log: MotionLog) -> None:
        for motions in (self.full, *self.sides):
            motions.log = log

    def run(self, s: KinematicState, qa: np.ndarray, space_index: int,
            time: float) -> KinematicState:
        """The next probe from configuration qa (the mechanism's)."""
        log = MotionLog(**dataclasses.asdict(s.stats.log))
        self._share_log(log)
        checks = self.oracle.checks
        search, moved, unmoved = s.search, None, False
        if s.probes_done > 0:
            qa, search, moved, opening, pads, unmoved = self._after_probe(s, qa)
        arms = self.full.hand.arm_mask
        if unmoved:
            qa = np.where(arms, s.qa, qa)
        elif s.probes_done > 0:
            for side, side_pads in zip(self.sides, pads, strict=True):
                qa = side.palm_return(qa, side_pads)
        reach = self.config.palm_speed * self.config.palm_close_time
        for side in self.sides:
            if self.hug:
                qa = self._hug(side, qa)
            qa, touch = side.approach(qa, reach)
        if s.probes_done > 0:
            if unmoved and np.array_equal(qa[arms], s.qa[arms]):
                qa = s.qa.copy()
            else:
                for side in self.sides:
                    qa = side.hand_return(qa, opening, self.oracle.feel(qa))
        touch = self.oracle.feel(qa)
        for side in self.sides:
            qa, touch = side.close(qa, touch)
        stats = closed_probe_stats(s, touch, self.oracle.checks - checks, log, moved)
        return self._sense(s, qa, touch, space_index, time, search,
                           moved.executed if moved else 0.0, stats)

    def _hug(self, side: KinematicMotions, qa: np.ndarray) -> np.ndarray:
        """The arm's closing (the module's hug): its forearm sleeve's centre
        toward the midline, guarded, on the arm's joints proximal to the
        wrist."""
        hand = side.hand
        r = forearm_sleeve(hand, side.own)
        if r is None or self.oracle.feel(qa).touching[r]:
            return qa
        side.hk.set_configuration(qa)
        body, p_BQ, p_WQ, inward = hug_point(side.hk, hand, r)
        target = MotionTarget(hand.region_names[r], body, p_BQ, p_WQ + HUG_REACH * inward,
                              p_WQ)
        palm = side.hk.palm_targets(np.zeros(3))
        goal = side.iterate(qa, (target, *palm), hand.arm_mask)
        watch = np.zeros(len(hand.region_names), dtype=bool)
        watch[r] = True
        return self.oracle.advance(qa, goal, watch=watch).qa

    def _after_probe(self, s: KinematicState, qa: np.ndarray):
        """Both hands' lifts, then the stage's `return_and_displace`
        (`KinematicProbe`'s order) with every hand's motions. Returns what it
        returns (the pads' sensed centres (S, 2, 3))."""
        lifted = qa
        for side in self.sides:
            lifted, _ = side.lift(lifted)
        mask = space_joint_mask(self.spaces[s.space_index], self.full.hand)
        return return_and_displace(self.full, s, lifted, mask, lift_clear=False)

    def _sense(self, s: KinematicState, qa, touch, space_index: int, time: float, search,
               executed: float, stats: KinematicStats) -> KinematicState:
        """Sense the touching regions' contacts and score the probe, as
        `KinematicProbe._sense` does (`score_sensed`); the pads and the
        lift's opening are every hand's."""
        pads = []
        for side in self.sides:
            side.hk.set_configuration(qa)
            X_WP = side.hk.palm_pose()
            pads.append([X_WP.multiply(p) for p in side.hand.palm_pad_points])
        opening = np.sum([side.lift_opening(qa) for side in self.sides], axis=0)
        return score_sensed(self, self.full, s, qa, touch, space_index, time, search,
                            executed, stats, pads=np.array(pads), opening=opening)
