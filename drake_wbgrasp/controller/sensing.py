"""Sensing a probe, scoring it, and what the search does next.

`score_probe` is the one rule both worlds' controllers call: the line
search's judgement of the sensed probe, the displacement it asks, and the
probe's `ProbeSnapshot` (the physics controller's `Sensing` below, and the
kinematic world's `kinematic_controller`).

At the end of a closing the controller reads the tactile contacts [paper
section 5: "position and surface normal information is available at each
contact point"], evaluates the active opposition space on them
(`opposition.evaluate_space`), and then either lets go and closes again (a
virtual finger had no member in touch: no grasp of the space, docs/method.md
"Complete probes"), or scores the probe and asks the line search
(`search.judge_probe`) whether to step on from here or go back to the best
grasp with a smaller step.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_wbgrasp.controller.probe import ControllerState, Mode, MotionTarget, ProbeSnapshot
from drake_wbgrasp.grasp.opposition import SpaceProbe, evaluate_space
from drake_wbgrasp.grasp.search import Decision, SearchState, judge_probe, remember
from drake_wbgrasp.grasp.stages import SpaceStage, evaluate_stage


@dataclasses.dataclass(frozen=True)
class ProbeScore:
    """A scored probe: what the search decided and what the probe asks next.

    Attributes:
        evaluation: the active space at the full step (`SpaceProbe`).
        decision: the line search's decision.
        search: the search's state after this probe (the best grasp's
            full-step targets and the world's extras remembered if it is
            the best).
        pending: the displacement to take from here, (region, body index,
            p_BQ, δ) tuples (empty unless the decision is a step).
        snapshot: the probe's `ProbeSnapshot`.
    """

    evaluation: SpaceProbe
    decision: Decision
    search: SearchState
    pending: tuple
    snapshot: ProbeSnapshot


def evaluate(space, sensed, *, config, moment_length: float, scale: float) -> SpaceProbe:
    """The active space (or `SpaceStage`) on the sensed contacts at `scale`
    of the full step."""
    evaluate_one = evaluate_stage if isinstance(space, SpaceStage) else evaluate_space
    return evaluate_one(space, sensed, step_size=config.step_size * scale,
                          assumed_radius=config.assumed_radius, moment_length=moment_length)


def score_probe(*, space, space_index: int, region_names, region_body_index, in_contact,
                positions: np.ndarray, normals: np.ndarray, forces: np.ndarray,
                evaluation: SpaceProbe, search: SearchState | None, probe: int, attempts: int,
                executed_before: float, time: float, config, moment_length: float,
                point_in_body, remembered: dict) -> ProbeScore:
    """Scores one sensed probe and decides the next step: both worlds' one
    rule (docs/method.md, "Steps that converge", "Step").

    Args:
        space, space_index: the active opposition space and its index.
        region_names, region_body_index: the tactile regions and their
            bodies' indices.
        in_contact: indices of the regions in touch.
        positions, normals, forces: (R, 3), (R, 3), (R,) every region's
            sensed contact (rows outside `in_contact` are not read but for
            the snapshot's copies).
        evaluation: `evaluate` of the sensed contacts at the full step.
        search: the search's state before this probe (None: a new search).
        probe: this probe's number, from 1.
        attempts: re-acquisitions before this sensing.
        executed_before: how far the last displacement carried its point
            asked to move most (`probe.executed_length`), m.
        time: when it was sensed, s.
        config: the controller's parameters.
        moment_length: L of eps = f'f + m'm / L^2, m.
        point_in_body: (body index, p_W) -> p_BQ at the sensed
            configuration.
        remembered: what the world needs to go back to this grasp if it is
            the best (`search.BestGrasp` fields).
    """
    decision, search = judge_probe(
        search or SearchState(), probe=probe, error=evaluation.error,
        complete=evaluation.complete, space_index=space_index,
        noise=space.regrasp_noise, shrink=config.backtrack_shrink,
        min_scale=config.min_step_scale)
    full = _pending(region_names, region_body_index, in_contact, positions, evaluation,
                    point_in_body)
    search = remember(search, probe, pending=full, **remembered)
    step = evaluation
    if decision is Decision.STEP and search.scale < 1.0:
        sensed = {region_names[i]: (positions[i], normals[i]) for i in in_contact}
        step = evaluate(space, sensed, config=config, moment_length=moment_length,
                        scale=search.scale)
    pending = _pending(region_names, region_body_index, in_contact, positions, step,
                       point_in_body) if decision is Decision.STEP else ()
    snapshot = _snapshot(region_names, time, space_index, probe, attempts, executed_before,
                         in_contact, positions, normals, forces, evaluation, step, decision,
                         search)
    return ProbeScore(evaluation=evaluation, decision=decision, search=search,
                      pending=pending, snapshot=snapshot)


def _pending(region_names, region_body_index, in_contact, positions,
             evaluation: SpaceProbe, point_in_body) -> tuple:
    """(region, body index, p_BQ, δ) of each region asked to move."""
    pending = []
    for i in in_contact:
        name = region_names[i]
        delta = evaluation.displacements.get(name)
        if delta is None or not np.any(delta):
            continue
        body = region_body_index[i]
        pending.append((name, body, point_in_body(body, positions[i]), np.asarray(delta)))
    return tuple(pending)


def _snapshot(region_names, time, space_index, probe, attempts, executed_before, in_contact,
              positions, normals, forces, evaluation, step, decision: Decision,
              search: SearchState) -> ProbeSnapshot:
    zeros = np.zeros(3)
    if decision is Decision.STEP:
        displacements = np.array([step.displacements.get(region_names[i], zeros)
                                  for i in in_contact]).reshape(-1, 3)
        length = float(np.linalg.norm(step.step.displacements, axis=1).max()) \
            if step.step is not None else 0.0
        share = step.step.moment_share if step.step is not None else 0.0
    else:
        displacements = np.zeros((len(in_contact), 3))
        best = search.best
        length = search.scale * max((float(np.linalg.norm(d)) for *_, d in best.pending),
                                    default=0.0) if best is not None else 0.0
        share = 0.0
    best = search.best
    return ProbeSnapshot(
        probe=probe, time=time, space_index=space_index,
        regions=tuple(region_names[i] for i in in_contact),
        positions=positions[in_contact].copy(), normals=normals[in_contact].copy(),
        forces=forces[in_contact].copy(), displacements=displacements,
        complete=evaluation.complete, missing=evaluation.missing_regions,
        attempts=attempts, space_error=evaluation.error, decision=decision.value,
        step_scale=search.scale, step_length=length, moment_share=share,
        executed_before=executed_before,
        best_probe=best.probe if best else 0,
        best_error=best.error if best else 0.0)


class Sensing:
    """Sensing and the search's decisions, for one `phases.Phases`."""

    def __init__(self, phases):
        self.ph = phases

    def sense(self, tick, s: ControllerState) -> ControllerState:
        """Sense, score, decide; then lift (or end after the last probe)."""
        ph, hand, config = self.ph, self.ph.hand, self.ph.config
        ph.hk.sync()
        positions, normals = tick.contacts()
        in_contact = [i for i in range(len(hand.region_names))
                      if tick.touching[i] and np.linalg.norm(normals[i]) > 0.5]
        space = ph.spaces[tick.space_index]
        sensed = {hand.region_names[i]: (positions[i], normals[i]) for i in in_contact}
        evaluation = evaluate(space, sensed, config=config, moment_length=ph.moment_length,
                              scale=1.0)
        lift = self._lift_plan(s)
        if not evaluation.complete and s.attempts < config.max_reacquire:
            # Not a grasp of the space: let go and close again, unscored.
            return ph.enter(s, Mode.LIFT, tick.time, attempts=s.attempts + 1, pending=(),
                            reacquiring=True, space_index=tick.space_index, **lift)
        probe = s.probes_done + 1
        score = score_probe(
            space=space, space_index=tick.space_index, region_names=hand.region_names,
            region_body_index=hand.region_body_index, in_contact=in_contact,
            positions=positions, normals=normals, forces=tick.force, evaluation=evaluation,
            search=s.search, probe=probe, attempts=s.attempts,
            executed_before=s.executed_length, time=tick.time, config=config,
            moment_length=ph.moment_length, point_in_body=ph.hk.point_in_body,
            remembered=dict(lift_opening=lift["lift_opening"],
                            pads_sensed=lift["pads_sensed"],
                            corners_sensed=lift["corners_sensed"]))
        mode = Mode.DONE if probe >= ph.probes else Mode.LIFT
        return ph.enter(s, mode, tick.time, probes_done=probe, last_probe=score.snapshot,
                        space_error=evaluation.error, search=score.search,
                        decision=score.decision.value, attempts=0, pending=score.pending,
                        reacquiring=False, executed_length=0.0,
                        space_index=tick.space_index, **lift)

    def _lift_plan(self, s: ControllerState) -> dict:
        """The lift's targets and what the next re-acquisition needs: the
        palm backs off along its normal keeping its orientation (three palm
        points); the closing joints open by finger_lift; where the pads and
        every tactile corner were at sensing (measured configuration)."""
        ph, hand, config = self.ph, self.ph.hand, self.ph.config
        lift_goal = np.where(
            hand.closing_direction != 0,
            np.clip(s.qa_command - hand.closing_direction * config.finger_lift,
                    ph.open_lower, ph.open_upper),
            s.qa_command)
        return dict(
            targets=ph.lift_targets(), lift_goal=lift_goal,
            lift_opening=s.qa_command - lift_goal, return_opening=s.qa_command - lift_goal,
            pads_sensed=ph.pads_world(),
            corners_sensed=ph.hk.corners_world(), qa_command=s.qa_command)

    def after_lift(self, tick, s: ControllerState) -> ControllerState:
        """Where the lift leads: straight to the re-acquisition (a probe that
        lets go to close again, or holds), back to the best grasp, or to this
        probe's displacement."""
        ph, hk = self.ph, self.ph.hk
        search = s.search
        if search is not None and not s.reacquiring:
            # The best probe's own lift: a re-acquisition's lift that follows
            # it (same probe count) happens after its displacement.
            search = remember(search, s.probes_done, q_lift=s.qa_command.copy())
        s = s.evolve(search=search)
        best = search.best if search is not None else None
        if s.reacquiring or s.decision == Decision.HOLD.value:
            return ph.enter(s, Mode.DISPLACE, tick.time, targets=(), pending=(),
                            best_error=float("inf"), best_time=tick.time)
        if s.decision == Decision.BACKTRACK.value and best is not None \
                and best.q_lift is not None:
            hk.set_configuration(best.q_lift)
            targets = ph.hold_targets()
            after_return = tuple(
                MotionTarget(name, body, p_BQ, hk.point_world(body, p_BQ) + search.scale * delta,
                             hk.point_world(body, p_BQ))
                for name, body, p_BQ, delta in best.pending)
            hk.measure(tick.q)
            return ph.enter(s, Mode.RETURN_TO_BEST, tick.time, targets=targets,
                            after_return=after_return, pending=(),
                            return_opening=best.lift_opening, pads_sensed=best.pads_sensed,
                            corners_sensed=best.corners_sensed, best_error=float("inf"),
                            best_time=tick.time)
        hk.set_configuration(s.qa_command)
        targets = tuple(MotionTarget(name, body, p_BQ, hk.point_world(body, p_BQ) + delta,
                                     hk.point_world(body, p_BQ))
                        for name, body, p_BQ, delta in s.pending)
        hk.measure(tick.q)
        return ph.enter(s, Mode.DISPLACE, tick.time, targets=targets, pending=(),
                        best_error=float("inf"), best_time=tick.time)
