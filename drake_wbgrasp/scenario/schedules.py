"""Experiments as data: which opposition spaces an experiment runs and when
it hands over.

The paper's three experiments (palmar, thumb-fingers, proximal-distal) are
named in code (`scenario.names`); a scenario may name more in its
`schedules:` list, as the two-arm scenarios do:

    schedules:
      - {name: box-sequence, spaces: [palms, thumb_fingers_left,
         thumb_fingers_right, fingers_left, fingers_right], stage_ends: [13, 26]}

The spaces are not run in the order written: the grasp diagram groups them
into stages and orders the stages proximal to distal from the robot's
kinematic tree (`grasp.opposition.order_proximal_to_distal`, paper section
4.3); spaces at about the same depth (the two hands' thumb-fingers) run
together as one stage. stage_ends[k] is the last probe of stage k (paper
section 5.3's fixed switch), one fewer than the stages; left empty, the
stages share the probes equally, as the paper's two share 40 probes 20 and
20 (`stage_ends`: stage k of n ends at probe floor(k * probes / n)).
"""

# No `from __future__ import annotations`: pydrake's YAML reader needs the
# fields' types as types.
from dataclasses import dataclass, field

from drake_wbgrasp.scenario.errors import InputError


@dataclass(kw_only=True)
class Schedule:
    """One experiment of the scenario's own.

    Attributes:
        name: the experiment's name (on the command line, in probes.csv).
        spaces: names of the opposition spaces it runs (the scenario's
            `opposition_spaces`), in any order: the stages and their order
            come from the kinematic tree.
        stage_ends: the last probe of each stage but the last, increasing,
            within 1..probes; empty: an equal split of the probes.
    """

    name: str = ""
    spaces: list[str] = field(default_factory=list)
    stage_ends: list[int] = field(default_factory=list)


def validate_schedules(schedules, space_names, probes: int, reserved) -> None:
    """Checks names, spaces and switch probes (the stage count needs the
    robot's tree: `check_stage_count`).

    Raises:
        InputError: naming the field, the value and what is allowed.
    """
    seen = set()
    for i, schedule in enumerate(schedules):
        where = f"schedules[{i}]"
        if not isinstance(schedule.name, str) or not schedule.name or schedule.name in seen \
                or schedule.name in reserved:
            raise InputError(f"{where}.name", repr(schedule.name),
                             "a new, non-empty name (not " + ", ".join(reserved) + ")")
        seen.add(schedule.name)
        if not schedule.spaces:
            raise InputError(f"{where}.spaces", "[]", "at least one opposition space")
        for name in schedule.spaces:
            if name not in space_names:
                raise InputError(f"{where}.spaces", name,
                                 "one of opposition_spaces: " + ", ".join(space_names))
        ends = schedule.stage_ends
        if any(not isinstance(e, int) or isinstance(e, bool) for e in ends) or any(
                not 1 <= e <= probes for e in ends) or ends != sorted(set(ends)):
            raise InputError(f"{where}.stage_ends", repr(ends),
                             f"increasing probes within 1..{probes}")


def stage_ends(schedule: Schedule, stages: int, probes: int) -> list[int]:
    """The last probe of each stage but the last: the schedule's own, or
    [paper 5.3, its 20 of 40] an equal split, floor(k * probes / stages)."""
    if schedule.stage_ends:
        return list(schedule.stage_ends)
    return [k * probes // stages for k in range(1, stages)]


def check_stage_count(index: int, schedule: Schedule, stages: int) -> None:
    """A schedule's stage_ends, if given, must number one fewer than its
    stages.

    Raises:
        InputError: naming schedules[index].stage_ends.
    """
    if schedule.stage_ends and len(schedule.stage_ends) != stages - 1:
        raise InputError(f"schedules[{index}].stage_ends", repr(schedule.stage_ends),
                         f"{stages - 1} switch probes ({schedule.name!r} has {stages} stages "
                         "from the kinematic tree)")
