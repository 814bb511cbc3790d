"""The robots' descriptions: what a model's names mean, as data.

A `RobotSpec` says which collision geometries of a model are tactile
regions, which bodies are palms and which joints are each arm's, wrist's
and hand's; both worlds' stations, the controller's `describe_hand` and the
trial's set-up read it from the scenario's robot (`robot_spec`), so that one
code path serves one hand or two. The hand-arm's names are `scene`'s
constants; the upper body's are the same with each side's prefix
(`right_`, `left_`: tools/generate_upper_body.py names them so), plus the
chest and the arms' sleeves.
"""

from __future__ import annotations

import dataclasses

from drake_wbgrasp.scenario.robot import HandArm, UpperBody
from drake_wbgrasp.station import scene as hand_arm

#: The wrist's joints among a hand-arm's arm joints (the last two, after
#: the forearm's roll: models/sdf/README.md).
WRIST_JOINTS: tuple[str, ...] = ("wrist_pitch", "wrist_yaw")


@dataclasses.dataclass(frozen=True)
class HandSpec:
    """One hand on its arm.

    Attributes:
        name: the side ("right", "left"; "hand" on the hand-arm).
        palm_body: the palm's body.
        palm_pads: the two palm pads of the palmar opposition [paper Fig. 2b].
        arm_joints: the arm's joints, shoulder first, the wrist's last.
        wrist_joints: the wrist's joints (a subset of arm_joints).
        regions: the tactile regions on this hand and arm.
        digits: finger -> (its closing joints base first, its tip region).
    """

    name: str
    palm_body: str
    palm_pads: tuple[str, str]
    arm_joints: tuple[str, ...]
    wrist_joints: tuple[str, ...]
    regions: tuple[str, ...]
    digits: dict


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """A robot's names, as `populate_scene` and the controller read them.

    Attributes:
        tactile_regions: every tactile region, in the sensor's order.
        hands: the hands, in order (the first is the controller's
            "the palm" where one is meant).
        closing_direction: hand joint -> +1/-1, the direction it closes.
        preshape: hand joint -> its start position, rad.
        ik_seed: arm joint -> the start's inverse-kinematics seed, rad.
    """

    tactile_regions: tuple[str, ...]
    hands: tuple[HandSpec, ...]
    closing_direction: dict
    preshape: dict
    ik_seed: dict


#: [ours] The IK seed of a hand-arm start: elbow bent, hand below the
#: shoulder, palm down (trial.starts).
HAND_ARM_IK_SEED = {"shoulder_pitch": -1.0, "elbow": 2.0, "wrist_pitch": 0.5}

#: The upper body's proximal regions: the chest (on the welded torso) and a
#: sleeve on each upper arm and forearm (models/sdf/README.md).
CHEST = "chest"
SIDES = ("right", "left")


def _hand_arm_spec() -> RobotSpec:
    hand = HandSpec(name="hand", palm_body=hand_arm.PALM_BODY, palm_pads=hand_arm.PALM_PADS,
                    arm_joints=hand_arm.ARM_JOINTS, wrist_joints=WRIST_JOINTS,
                    regions=hand_arm.TACTILE_REGIONS, digits=dict(hand_arm.DIGITS))
    return RobotSpec(tactile_regions=hand_arm.TACTILE_REGIONS, hands=(hand,),
                     closing_direction=dict(hand_arm.CLOSING_DIRECTION),
                     preshape=dict(hand_arm.HAND_PRESHAPE), ik_seed=dict(HAND_ARM_IK_SEED))


def sleeves(side: str) -> tuple[str, str]:
    """The side's arm sleeves: upper arm, forearm."""
    return (f"{side}_upper_arm_sleeve", f"{side}_forearm_sleeve")


def _upper_body_spec() -> RobotSpec:
    hands, regions = [], []
    closing, preshape, seed = {}, {}, {}
    for side in SIDES:
        p = f"{side}_"
        hand_regions = tuple(p + r for r in hand_arm.TACTILE_REGIONS) + sleeves(side)
        hands.append(HandSpec(
            name=side, palm_body=p + hand_arm.PALM_BODY,
            palm_pads=tuple(p + r for r in hand_arm.PALM_PADS),
            arm_joints=tuple(p + j for j in hand_arm.ARM_JOINTS),
            wrist_joints=tuple(p + j for j in WRIST_JOINTS), regions=hand_regions,
            digits={finger: (tuple(p + j for j in joints), p + tip)
                    for finger, (joints, tip) in hand_arm.DIGITS.items()}))
        regions.extend(hand_regions)
        closing.update({p + j: v for j, v in hand_arm.CLOSING_DIRECTION.items()})
        preshape.update({p + j: v for j, v in hand_arm.HAND_PRESHAPE.items()})
        seed.update({p + j: v for j, v in HAND_ARM_IK_SEED.items()})
    return RobotSpec(tactile_regions=(*regions, CHEST), hands=tuple(hands),
                     closing_direction=closing, preshape=preshape, ik_seed=seed)


_SPECS = {HandArm: _hand_arm_spec(), UpperBody: _upper_body_spec()}


def robot_spec(robot) -> RobotSpec:
    """The description of a robot config (`scenario.robot`)."""
    return _SPECS[type(robot)]


def model_url(scenario) -> str:
    """The model file of the scenario's robot: `Scenario.model_url` for the
    hand-arm, the upper body's own field otherwise."""
    robot = scenario.robot
    return robot.model_url if isinstance(robot, UpperBody) else scenario.model_url


def scene_spec(scene) -> RobotSpec:
    """The robot description a scene was built with (the hand-arm's for a
    scene built without one)."""
    return scene.spec if scene.spec is not None else _SPECS[HandArm]


def scene_kwargs(scenario) -> dict:
    """`populate_scene`'s robot arguments for a scenario: its spec and model."""
    return dict(spec=robot_spec(scenario.robot), url=model_url(scenario))
