"""The opposition-space sequencer: which space is active, proximal to distal.

[paper section 4.3] "the most proximal opposition space is used to grasp
first. When an optimal grasp is found for this opposition space, the process
is repeated for the next most proximal opposition space." [paper section 5.3]
The experiment uses a fixed switch instead: palmar for probes 1-20, then
thumb-fingers. Both schedules are here.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


def fixed_stage(next_probe: int, stage_ends: list[int]) -> int:
    """The stage of probe `next_probe` (from 1) under a fixed schedule.

    stage_ends[k] is the last probe of stage k; the last stage runs on.
    """
    for k, end in enumerate(stage_ends):
        if next_probe <= end:
            return k
    return len(stage_ends)


def convergence_step(stage: int, best: float, stale: int, error: float, *,
                     num_stages: int, relative_improvement: float,
                     patience: int) -> tuple[int, float, int]:
    """One probe's update of the convergence-triggered schedule [ours].

    The active space has converged when its error has not improved on its
    best by `relative_improvement` for `patience` probes in a row; the next
    stage then starts with a fresh best.

    Returns:
        (stage, best, stale) after this probe.
    """
    if not math.isfinite(best) or error < best * (1.0 - relative_improvement):
        return stage, error, 0
    stale += 1
    if stale >= patience and stage + 1 < num_stages:
        return stage + 1, math.inf, 0
    return stage, best, stale


class OppositionSpaceSequencer(LeafSystem):
    """Tells the controller which opposition space is active.

    Input ports:
        probes_done: probes sensed so far (from the controller).
        space_error: the active space's error at the last probe.

    Output ports:
        active_space: index (into the scenario's opposition spaces) of the
            space for the next probe.

    State (discrete): [stage, best error, probes without improvement,
    probes seen], updated every `period` under the convergence schedule
    only (a fixed schedule leaves it at its initial value).

    Args:
        stages: space index of each stage, proximal first.
        stage_ends: fixed schedule: last probe of each stage but the last.
            None selects the convergence-triggered schedule.
        relative_improvement, patience: the convergence rule.
    """

    def __init__(self, *, stages: list[int], stage_ends: list[int] | None = None,
                 relative_improvement: float = 0.05, patience: int = 3,
                 period: float = 0.01):
        super().__init__()
        if not stages:
            raise ValueError("stages: []: at least one opposition space is needed")
        self._stages = list(stages)
        self._stage_ends = None if stage_ends is None else list(stage_ends)
        self._relative_improvement = relative_improvement
        self._patience = patience
        self._probes_done = self.DeclareVectorInputPort("probes_done", 1)
        self._space_error = self.DeclareVectorInputPort("space_error", 1)
        self._state_index = self.DeclareDiscreteState([0.0, math.inf, 0.0, 0.0])
        if self._stage_ends is None:
            # Only the convergence schedule has a state to update; a fixed
            # schedule's stage follows from probes_done alone (no event: one
            # Python call less per tick).
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("active_space", 1, self._calc_active,
                                     prerequisites_of_calc={self.all_input_ports_ticket(),
                                                            self.xd_ticket()})
        self.DeclareStateOutputPort("sequencer_state", self._state_index)

    def _calc_active(self, context, output: BasicVector) -> None:
        if self._stage_ends is not None:
            done = int(round(self._probes_done.Eval(context)[0]))
            stage = fixed_stage(done + 1, self._stage_ends)
        else:
            stage = int(context.get_discrete_state(self._state_index).get_value()[0])
        output.SetFromVector([self._stages[min(stage, len(self._stages) - 1)]])

    def _update(self, context, discrete_state) -> None:
        stage, best, stale, seen = context.get_discrete_state(self._state_index).get_value()
        done = int(round(self._probes_done.Eval(context)[0]))
        if done <= seen:
            return
        error = float(self._space_error.Eval(context)[0])
        stage, best, stale = convergence_step(
            int(stage), best, int(stale), error, num_stages=len(self._stages),
            relative_improvement=self._relative_improvement, patience=self._patience)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(
            np.array([stage, best, stale, done], dtype=float))
