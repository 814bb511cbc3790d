"""Sensing a probe, scoring it, and what the search does next.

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

import numpy as np

from drake_wbgrasp.opposition import SpaceProbe, evaluate_space
from drake_wbgrasp.probe import ControllerState, Mode, MotionTarget, ProbeSnapshot
from drake_wbgrasp.search import Decision, SearchState, judge_probe, remember


class Sensing:
    """Sensing and the search's decisions, for one `phases.Phases`."""

    def __init__(self, phases):
        self.ph = phases

    def _evaluate(self, space, sensed, scale: float) -> SpaceProbe:
        config = self.ph.config
        return evaluate_space(space, sensed, step_size=config.step_size * scale,
                              assumed_radius=config.assumed_radius,
                              moment_length=self.ph.moment_length)

    def sense(self, tick, s: ControllerState) -> ControllerState:
        """Sense, score, decide; then lift (or end after the last probe)."""
        ph, hand, config = self.ph, self.ph.hand, self.ph.config
        ph.hk.sync()
        positions, normals = tick.contacts()
        in_contact = [i for i in range(len(hand.region_names))
                      if tick.touching[i] and np.linalg.norm(normals[i]) > 0.5]
        space = ph.spaces[tick.space_index]
        sensed = {hand.region_names[i]: (positions[i], normals[i]) for i in in_contact}
        evaluation = self._evaluate(space, sensed, 1.0)
        lift = self._lift_plan(s)
        if not evaluation.complete and s.attempts < config.max_reacquire:
            # Not a grasp of the space: let go and close again, unscored.
            return ph.enter(s, Mode.LIFT, tick.time, attempts=s.attempts + 1, pending=(),
                            reacquiring=True, space_index=tick.space_index, **lift)
        probe = s.probes_done + 1
        decision, search = judge_probe(
            s.search or SearchState(), probe=probe, error=evaluation.error,
            complete=evaluation.complete, space_index=tick.space_index,
            noise=space.regrasp_noise, shrink=config.backtrack_shrink,
            min_scale=config.min_step_scale)
        full = self._pending(in_contact, positions, evaluation)
        search = remember(search, probe, pending=full, lift_opening=lift["lift_opening"],
                          pads_sensed=lift["pads_sensed"],
                          corners_sensed=lift["corners_sensed"])
        step = evaluation
        if decision is Decision.STEP and search.scale < 1.0:
            step = self._evaluate(space, sensed, search.scale)
        pending = self._pending(in_contact, positions, step) \
            if decision is Decision.STEP else ()
        snapshot = self._snapshot(tick, s, probe, in_contact, positions, normals, evaluation,
                                  step, decision, search)
        mode = Mode.DONE if probe >= ph.probes else Mode.LIFT
        return ph.enter(s, mode, tick.time, probes_done=probe, last_probe=snapshot,
                        space_error=evaluation.error, search=search, decision=decision.value,
                        attempts=0, pending=pending, reacquiring=False,
                        space_index=tick.space_index, **lift)

    def _lift_plan(self, s: ControllerState) -> dict:
        """The lift's targets and what the next re-acquisition needs: the
        palm backs off along its normal keeping its orientation (three palm
        points); the closing joints open by finger_lift; where the pads and
        every tactile corner were at sensing (measured configuration)."""
        ph, hand, config = self.ph, self.ph.hand, self.ph.config
        X_WP = ph.hk.palm_pose()
        back = -config.lift_distance * ph.hk.palm_normal_world()
        lift_goal = np.where(
            hand.closing_direction != 0,
            np.clip(s.qa_command - hand.closing_direction * config.finger_lift,
                    ph.open_lower, ph.open_upper),
            s.qa_command)
        return dict(
            targets=ph.hk.palm_targets(back), lift_goal=lift_goal,
            lift_opening=s.qa_command - lift_goal, return_opening=s.qa_command - lift_goal,
            pads_sensed=np.array([X_WP.multiply(p) for p in hand.palm_pad_points]),
            corners_sensed=ph.hk.corners_world(), qa_command=s.qa_command)

    def _pending(self, in_contact, positions, evaluation: SpaceProbe) -> tuple:
        """(region, body index, p_BQ, δ) of each region asked to move."""
        hand, hk = self.ph.hand, self.ph.hk
        pending = []
        for i in in_contact:
            name = hand.region_names[i]
            delta = evaluation.displacements.get(name)
            if delta is None or not np.any(delta):
                continue
            body = hand.region_body_index[i]
            pending.append((name, body, hk.point_in_body(body, positions[i]), np.asarray(delta)))
        return tuple(pending)

    def _snapshot(self, tick, s, probe, in_contact, positions, normals, evaluation, step,
                  decision: Decision, search: SearchState) -> ProbeSnapshot:
        hand = self.ph.hand
        zeros = np.zeros(3)
        if decision is Decision.STEP:
            displacements = np.array([step.displacements.get(hand.region_names[i], zeros)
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
            probe=probe, time=tick.time, space_index=tick.space_index,
            regions=tuple(hand.region_names[i] for i in in_contact),
            positions=positions[in_contact].copy(), normals=normals[in_contact].copy(),
            forces=tick.force[in_contact].copy(), displacements=displacements,
            complete=evaluation.complete, missing=evaluation.missing_regions,
            attempts=s.attempts, space_error=evaluation.error, decision=decision.value,
            step_scale=search.scale, step_length=length, moment_share=share,
            best_probe=best.probe if best else 0,
            best_error=best.error if best else 0.0)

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
            targets = hk.palm_targets(np.zeros(3))
            after_return = tuple(
                MotionTarget(name, body, p_BQ, hk.point_world(body, p_BQ) + search.scale * delta)
                for name, body, p_BQ, delta in best.pending)
            hk.measure(tick.q)
            return ph.enter(s, Mode.RETURN_TO_BEST, tick.time, targets=targets,
                            after_return=after_return, pending=(),
                            return_opening=best.lift_opening, pads_sensed=best.pads_sensed,
                            corners_sensed=best.corners_sensed, best_error=float("inf"),
                            best_time=tick.time)
        hk.set_configuration(s.qa_command)
        targets = tuple(MotionTarget(name, body, p_BQ, hk.point_world(body, p_BQ) + delta)
                        for name, body, p_BQ, delta in s.pending)
        hk.measure(tick.q)
        return ph.enter(s, Mode.DISPLACE, tick.time, targets=targets, pending=(),
                        best_error=float("inf"), best_time=tick.time)
