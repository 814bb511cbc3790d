"""Which robot a run uses: one typed field of the scenario.

`Scenario.robot` names the robot by its YAML tag, as `Scenario.world` names
the world:

    robot: !HandArm {}      # the paper's hand on its arm (the default)
    robot: !UpperBody {}    # a torso with a chest and two hand-arms

Both worlds' stations and the controller read the robot's description (its
tactile regions, palms, arm and wrist joints, fingers: `station.robots`)
from this choice; the model file is `Scenario.model_url` for the hand-arm
and `UpperBody.model_url` for the upper body.
"""

# No `from __future__ import annotations`: pydrake's YAML reader needs the
# fields' types as types.
import math
from dataclasses import dataclass, field

from drake_wbgrasp.scenario.errors import InputError


@dataclass(kw_only=True)
class HandArm:
    """The Robonaut-like 12-DOF hand on its 7-DOF arm (paper section 5),
    models/sdf/hand_arm.sdf or a variant: its file is `Scenario.model_url`.
    No fields of its own."""


@dataclass(kw_only=True)
class UpperBody:
    """A humanoid upper body: a torso welded to the world with a tactile
    chest, two hand-arms (the right one the hand-arm's, the left its
    mirror), tactile sleeves on both upper arms and forearms (paper section
    6: "two-armed grasping ... with proximal contact points on humanoid arms
    and chest"; models/sdf/README.md).

    Attributes:
        model_url: the model, a package:// URL or a file path.
        start_clearance: at a trial's start each palm's seat point stands
            this far from the object along the palm's normal, m.
        start_tilt_deg_max: the largest random tilt of each palm about
            its own two in-plane axes at the start, degrees (drawn per
            palm from the trial's generator).
        object_offset_max: the object's random offset from its scenario
            position at a trial's start, at most this along each world
            axis, m [x, y, z] (the object is placed by the experimenter:
            "a box in front of the chest, at a random pose").
        object_yaw_deg_max: the object's random turn about the world's
            vertical at a trial's start, at most this, degrees.
        start_wrist_rear: where each palm starts along the object's depth:
            true, its wrist just behind the object's rear (a box: the
            forearm clear of its side, `twoarm_starts.WRIST_BEHIND`);
            false, its seat point level with the object's centre (a drum
            hugged: the forearm along its side, where the arms' contact
            is).
    """

    model_url: str = "package://drake_wbgrasp/sdf/upper_body.sdf"
    # [ours] The one-hand start's clearance (RobotStartConfig.clearance).
    start_clearance: float = 0.015
    # [ours] The one-hand start's tilt (RobotStartConfig.tilt_deg_max).
    start_tilt_deg_max: float = 10.0
    # [ours] The one-hand start's offsets (1-2 cm) and tilt (10 degrees),
    # applied to the object instead: the torso is welded, so the object's
    # pose is what varies from trial to trial.
    object_offset_max: list[float] = field(default_factory=lambda: [0.02, 0.02, 0.02])
    object_yaw_deg_max: float = 10.0
    start_wrist_rear: bool = True


#: The scenario's robot: one of the robots' configs (the first, HandArm, is
#: what an untagged mapping loads as).
RobotConfig = HandArm | UpperBody


def robot_name(config) -> str:
    """The robot's name in reports: "hand_arm" or "upper_body"."""
    return {HandArm: "hand_arm", UpperBody: "upper_body"}[type(config)]


def validate_robot(config) -> None:
    """Checks what the schema's types cannot.

    Raises:
        InputError: naming the field (robot.model_url, ...).
    """
    if not isinstance(config, UpperBody):
        return
    if not isinstance(config.model_url, str) or not config.model_url:
        raise InputError("robot.model_url", repr(config.model_url),
                         "a package:// URL or a file path")
    offsets = config.object_offset_max
    if not isinstance(offsets, list) or len(offsets) != 3 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            and v >= 0 for v in offsets):
        raise InputError("robot.object_offset_max", repr(offsets), "3 numbers >= 0, m")
    if not isinstance(config.start_wrist_rear, bool):
        raise InputError("robot.start_wrist_rear", repr(config.start_wrist_rear),
                         "must be true or false")
    for name in ("start_clearance", "start_tilt_deg_max", "object_yaw_deg_max"):
        value = getattr(config, name)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not (
                math.isfinite(value) and value >= 0):
            raise InputError(f"robot.{name}", repr(value), "must be a number >= 0")
