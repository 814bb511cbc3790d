"""Stages: opposition spaces run together [paper §4.3].

The proximal-to-distal order groups the spaces "at approximately the same
distance from the kinematic root" (`opposition.order_proximal_to_distal`);
a group of more than one, such as the two hands' thumb-fingers of the
paper's box, runs as one `SpaceStage`.
"""

import dataclasses

import numpy as np

from drake_wbgrasp.grasp import grasp_math
from drake_wbgrasp.grasp.opposition import SpaceProbe, evaluate_space, space_wrench


@dataclasses.dataclass(frozen=True)
class SpaceStage:
    """Opposition spaces run together as one stage [paper §4.3: spaces "at
    approximately the same distance from the kinematic root" are one step
    of the proximal-to-distal order; §4.3's box: "opposition between thumb
    and fingers on each hand"].

    [ours] Each space keeps its own opposition: the stage's error is the
    sum of its spaces' errors, its step each space's own step, its net
    force and moment the sums of its spaces' (for the logs). A space's
    virtual fingers never oppose another space's.

    Attributes:
        spaces: the member spaces, with no region in two of them.
    """

    spaces: tuple

    @property
    def name(self) -> str:
        """The members' names joined by '+'."""
        return "+".join(space.name for space in self.spaces)

    @property
    def virtual_fingers(self) -> list:
        """Every member's virtual fingers, in order."""
        return [finger for space in self.spaces for finger in space.virtual_fingers]

    @property
    def regrasp_noise(self) -> float:
        """The sum of the members' noise, N^2 (a bound on the noise of the
        sum of their errors)."""
        return float(sum(space.regrasp_noise for space in self.spaces))

    def regions(self) -> list[str]:
        """Every member region, space by space."""
        return [region for space in self.spaces for region in space.regions()]

    def wrench(self, sensed) -> tuple[np.ndarray, np.ndarray]:
        """The sums of the members' `opposition.space_wrench`."""
        wrenches = [space_wrench(space, sensed) for space in self.spaces]
        return (np.sum([f for f, _ in wrenches], axis=0),
                np.sum([m for _, m in wrenches], axis=0))


def evaluate_stage(stage: SpaceStage, sensed, **step_options) -> SpaceProbe:
    """`evaluate_space` of each member of a stage, combined (`SpaceStage`):
    complete when every member is; the error, force and moment summed; the
    step the members' steps stacked (None if any member has none)."""
    probes = [evaluate_space(space, sensed, **step_options) for space in stage.spaces]
    steps = [probe.step for probe in probes]
    step = None
    if all(s is not None for s in steps):
        step = grasp_math.RegraspStep(
            displacements=np.vstack([s.displacements for s in steps]),
            force_part=np.vstack([s.force_part for s in steps]),
            moment_part=np.vstack([s.moment_part for s in steps]))
    displacements = {}
    for probe in probes:
        displacements.update(probe.displacements)
    return SpaceProbe(
        complete=all(p.complete for p in probes),
        missing_fingers=tuple(n for p in probes for n in p.missing_fingers),
        missing_regions=tuple(n for p in probes for n in p.missing_regions),
        force=np.sum([p.force for p in probes], axis=0),
        moment=np.sum([p.moment for p in probes], axis=0),
        error=float(sum(p.error for p in probes)), step=step if all(
            p.complete for p in probes) else None, displacements=displacements)

