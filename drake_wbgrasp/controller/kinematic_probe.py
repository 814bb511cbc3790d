"""One probe in the kinematic world, start to end, as one function of the
controller's state: what the kinematic controller's update runs.

[paper section 3] "On each regrasp, the fingers close until they lightly make
contact with the object. The grasp controller uses tactile sensor
information to compute controller error and error gradient ... After making
light contact with the object, the controller lifts the contacts off the
object and displaces them". A probe here, in the order the hydroelastic
world takes it (docs/method.md, "A probe, phase by phase"): the previous
probe's lift, return to the best grasp (after a backtrack) and displacement;
the palm's return over its gap and its approach and pivot; the hand's return
through its lift's opening and its closing; sensing, scored by the one rule
both worlds share (`sensing.score_probe`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_wbgrasp.controller.hand_model import space_joint_mask
from drake_wbgrasp.controller.kinematic_motions import KinematicMotions, MotionLog
from drake_wbgrasp.controller.probe import ProbeSnapshot, executed_length
from drake_wbgrasp.controller.sensing import evaluate, score_probe
from drake_wbgrasp.grasp.search import Decision, SearchState, remember


@dataclasses.dataclass(frozen=True)
class Displacement:
    """One executed displacement: its commanded length (the point asked to
    move most), how far that point went along its command, how far one
    damped least-squares step at the start would carry it (J J+ of the
    command, the first-order realisable part: targets on one rigid palm
    asked to move apart are not all realisable), m, and whether a joint
    limit held the motion."""

    commanded: float
    executed: float
    realisable: float
    limited: bool


@dataclasses.dataclass(frozen=True)
class KinematicStats:
    """What a trial's probes cost and where the rules' bounds bound.

    Attributes:
        checks: configurations the world checked (signed-distance queries).
        log: the motions' counts (`MotionLog`: pivots capped, resolved-rate
            iterations capped, limits binding, collisions, wraps).
        displacements: every displacement, in order.
    """

    checks: int = 0
    log: MotionLog = dataclasses.field(default_factory=MotionLog)
    displacements: tuple[Displacement, ...] = ()


@dataclasses.dataclass(frozen=True)
class KinematicState:
    """The kinematic controller's whole state (kept in the Context).

    Attributes:
        qa: the configuration the mechanism was last set to (the last
            sensed grasp, or the start), rad.
        probes_done: probes sensed so far.
        done: every probe is taken.
        search: the line search's state.
        last_probe: the last probe's snapshot.
        space_error: the active space's error at the last probe.
        decision: the search's decision at the last probe.
        pending: the displacement the last probe asks, (region, body index,
            p_BQ, δ).
        space_index: the opposition space of the last sensing.
        lift_opening: how far the last probe's lift opens each hand joint
            (sensed less lifted), rad.
        pads_sensed: (2, 3) the palm pads' centres at the last sensing, m.
        stats: the trial's costs and counts.
    """

    qa: np.ndarray
    probes_done: int = 0
    done: bool = False
    search: SearchState | None = None
    last_probe: ProbeSnapshot | None = None
    space_error: float = float("nan")
    decision: str = "step"
    pending: tuple = ()
    space_index: int = 0
    lift_opening: np.ndarray | None = None
    pads_sensed: np.ndarray | None = None
    stats: KinematicStats = dataclasses.field(default_factory=KinematicStats)

    def __deepcopy__(self, memo):
        return self  # immutable by construction


class KinematicProbe:
    """Runs one probe (see the module) for one hand, world and config."""

    def __init__(self, motions: KinematicMotions, *, spaces, config, probes: int,
                 moment_length: float):
        self.m = motions
        self.spaces = list(spaces)
        self.config = config
        self.probes = int(probes)
        self.moment_length = moment_length

    def run(self, s: KinematicState, qa: np.ndarray, space_index: int,
            time: float) -> KinematicState:
        """The next probe from configuration qa (the mechanism's)."""
        m, config = self.m, self.config
        m.log = MotionLog(**dataclasses.asdict(s.stats.log))
        checks = m.oracle.checks
        search, moved, unmoved = s.search, None, False
        if s.probes_done > 0:
            qa, search, moved, opening, pads, unmoved = self._after_probe(s, qa)
        arm = m.hand.arm_mask
        if unmoved:
            # Nothing moved since the lift: the palm comes back down the way
            # it lifted, to the very pose it sensed (the hand still open).
            qa = np.where(arm, s.qa, qa)
        elif s.probes_done > 0:
            qa = m.palm_return(qa, pads)
        qa, touch = m.approach(qa, config.palm_speed * config.palm_close_time)
        if s.probes_done > 0:
            if unmoved and np.array_equal(qa[arm], s.qa[arm]):
                qa = s.qa.copy()  # ... and the hand back to what it sensed
            else:
                qa = m.hand_return(qa, opening, touch)
            touch = m.oracle.feel(qa)
        qa, touch = m.close(qa, touch)
        stats = closed_probe_stats(s, touch, m.oracle.checks - checks, m.log, moved)
        return self._sense(s, qa, touch, space_index, time, search,
                           moved.executed if moved else 0.0, stats)

    def _after_probe(self, s: KinematicState, qa: np.ndarray):
        """The last probe's lift, then `return_and_displace`, as the
        hydroelastic world's `after_lift` orders them. Returns what it
        returns."""
        lifted, _ = self.m.lift(qa)
        mask = space_joint_mask(self.spaces[s.space_index], self.m.hand)
        return return_and_displace(self.m, s, lifted, mask, lift_clear=True)

    def _sense(self, s: KinematicState, qa, touch, space_index: int, time: float, search,
               executed: float, stats: KinematicStats) -> KinematicState:
        """Sense the touching regions' contacts and score the probe
        (`score_sensed`). A probe missing a virtual finger is logged at once:
        closing again from where the hand let go would reproduce it
        exactly."""
        m = self.m
        m.hk.set_configuration(qa)
        X_WP = m.hk.palm_pose()
        pads = np.array([X_WP.multiply(p) for p in m.hand.palm_pad_points])
        return score_sensed(self, m, s, qa, touch, space_index, time, search, executed, stats,
                            pads=pads, opening=m.lift_opening(qa))


def closed_probe_stats(s: KinematicState, touch, checks: int, log: MotionLog,
                       moved) -> KinematicStats:
    """The statistics after a probe whose closing ended in `touch` (both the
    one-hand and the two-armed probe): `checks` more configurations checked,
    the motions' `log`, the displacement `moved` (or None). A probe never
    ends with robot geometry inside the object: that raises."""
    if touch.blocked:
        raise RuntimeError("kinematic world: a probe ended with robot geometry inside "
                           "the object")
    return dataclasses.replace(
        s.stats, checks=s.stats.checks + checks, log=dataclasses.replace(log),
        displacements=s.stats.displacements + ((moved,) if moved else ()))


def return_and_displace(m: KinematicMotions, s: KinematicState, lifted: np.ndarray,
                        mask: np.ndarray, *, lift_clear: bool):
    """After the lift, at `lifted`: the lift remembered in the search, the
    return to the best grasp (after a backtrack) and the displacement the
    search asked for, by `m`'s motions on the joints `mask` lets move (both
    the one-hand and the two-armed probe). Returns (configuration, search,
    the displacement or None, the opening and the pads' sensed centres the
    re-acquisition returns by, whether nothing moved after the lift)."""
    at_lift = lifted.copy()
    search = s.search
    if search is not None:
        search = remember(search, s.probes_done, q_lift=lifted.copy())
    best = search.best if search is not None else None
    opening, pads = s.lift_opening, s.pads_sensed
    targets = ()
    if s.decision == Decision.BACKTRACK.value and best is not None \
            and best.q_lift is not None:
        lifted = m.go_to(lifted, best.q_lift)
        targets = m.targets_at(best.q_lift, best.pending, search.scale)
        opening, pads = best.lift_opening, best.pads_sensed
    elif s.decision == Decision.STEP.value:
        targets = m.targets_at(lifted, s.pending)
    moved = None
    if targets:
        realisable = m.realisable_length(lifted, targets, mask)
        lifted, _, limited = m.resolved_rate(lifted, targets, mask, lift_clear=lift_clear)
        commanded = max(float(np.linalg.norm(t.p_WQ_target - t.p_WQ_start))
                        for t in targets)
        moved = Displacement(commanded=commanded,
                             executed=executed_length(targets, m.ends(lifted, targets)),
                             realisable=realisable, limited=limited)
    return lifted, search, moved, opening, pads, np.array_equal(lifted, at_lift)


def score_sensed(probe_executor, m: KinematicMotions, s: KinematicState, qa, touch,
                 space_index: int, time: float, search, executed: float,
                 stats: KinematicStats, *, pads, opening) -> KinematicState:
    """The touching regions' contacts (`touch`, in `m.hand`'s region order)
    evaluated in the active space and the probe scored
    (`sensing.score_probe`), for the one-hand and the two-armed probe
    (`probe_executor`: its spaces, config, moment length and probe count);
    `pads` and `opening` are what the re-acquisition returns by. Returns the
    state after the probe."""
    hand, config = m.hand, probe_executor.config
    moment_length = probe_executor.moment_length
    in_contact = [int(i) for i in np.flatnonzero(touch.touching)]
    space = probe_executor.spaces[space_index]
    sensed = {hand.region_names[i]: (touch.positions[i], touch.normals[i])
              for i in in_contact}
    evaluation = evaluate(space, sensed, config=config, moment_length=moment_length, scale=1.0)
    probe = s.probes_done + 1
    m.hk.set_configuration(qa)
    score = score_probe(
        space=space, space_index=space_index, region_names=hand.region_names,
        region_body_index=hand.region_body_index, in_contact=in_contact,
        positions=touch.positions, normals=touch.normals,
        forces=touch.touching.astype(float), evaluation=evaluation, search=search,
        probe=probe, attempts=0, executed_before=executed, time=time, config=config,
        moment_length=moment_length, point_in_body=m.hk.point_in_body,
        remembered=dict(lift_opening=opening, pads_sensed=pads))
    return KinematicState(
        qa=qa, probes_done=probe, done=probe >= probe_executor.probes, search=score.search,
        last_probe=score.snapshot, space_error=evaluation.error,
        decision=score.decision.value, pending=score.pending, space_index=space_index,
        lift_opening=opening, pads_sensed=pads, stats=stats)
