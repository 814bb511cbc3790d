"""Writes models/sdf/hand_arm.sdf, the project's Robonaut-like hand-arm.

The SDF is committed; this script is how it was made, so that a change of a
dimension is one edit here and a re-run:

    python tools/generate_hand_arm.py

Numbers marked [G] are from GraspIt!'s Robonaut model
(graspit-simulator/graspit, models/robots/Robonaut/Robonaut.xml and its iv/
meshes), [R2] from NASA's Robonaut 2 description and simulator files
(traclabs/nasa_r2_common, plskeggs/nasa_r2_simulator), [ours] are this
project's choices; models/sdf/README.md lists each number with its source
and what was simplified.

Options write the variants that the sensitivity sweep compares
(`--ring-coupling`, `--cup-ratio`, `--pads`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "models" / "sdf" / "hand_arm.sdf"

# [ours] Contact parameters of every tactile region (compliant hydroelastic).
# 5 MPa boxes were measured cheap and stable (docs/tuning.md, first release); a
# softer 1 MPa skin let a box corner sink 3.6 mm into the cylinder at under 1 N;
# mu = 1 is a rubber-like pad.
HYDROELASTIC_MODULUS = 5.0e6  # Pa
HUNT_CROSSLEY_DISSIPATION = 5.0  # s/m
MU = 1.0


def _fmt(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _box_inertia(mass: float, size) -> str:
    x, y, z = size
    ixx = mass / 12.0 * (y * y + z * z)
    iyy = mass / 12.0 * (x * x + z * z)
    izz = mass / 12.0 * (x * x + y * y)
    return (
        f"<inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz>"
        "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>"
    )


@dataclass
class Box:
    name: str
    size: tuple[float, float, float]
    pose: tuple[float, float, float, float, float, float]
    tactile: bool = True
    color: str = "0.85 0.75 0.6 1"


def _collision(box: Box) -> str:
    props = ""
    if box.tactile:
        props = (
            "<drake:proximity_properties>"
            "<drake:compliant_hydroelastic/>"
            f"<drake:hydroelastic_modulus>{HYDROELASTIC_MODULUS:g}</drake:hydroelastic_modulus>"
            f"<drake:hunt_crossley_dissipation>{HUNT_CROSSLEY_DISSIPATION:g}</drake:hunt_crossley_dissipation>"
            f"<drake:mu_dynamic>{MU:g}</drake:mu_dynamic>"
            f"<drake:mu_static>{MU:g}</drake:mu_static>"
            "</drake:proximity_properties>"
        )
    return (
        f'      <collision name="{box.name}">\n'
        f"        <pose>{_fmt(box.pose)}</pose>\n"
        f"        <geometry><box><size>{_fmt(box.size)}</size></box></geometry>\n"
        f"        {props}\n"
        "      </collision>\n"
    )


def _visual(box: Box) -> str:
    return (
        f'      <visual name="{box.name}_visual">\n'
        f"        <pose>{_fmt(box.pose)}</pose>\n"
        f"        <geometry><box><size>{_fmt(box.size)}</size></box></geometry>\n"
        f"        <material><diffuse>{box.color}</diffuse></material>\n"
        "      </visual>\n"
    )


def link(name, parent, pose, mass, boxes, *, com=(0, 0, 0), inertia_size=None,
         collide=True) -> str:
    """One link whose frame is given relative to its parent link's frame."""
    if inertia_size is None:
        inertia_size = boxes[0].size if boxes else (0.02, 0.02, 0.02)
    text = f'    <link name="{name}">\n'
    rel = f' relative_to="{parent}"' if parent else ""
    text += f"      <pose{rel}>{_fmt(pose)}</pose>\n"
    text += (
        f"      <inertial><pose>{_fmt(com)} 0 0 0</pose><mass>{mass:.6g}</mass>"
        f"{_box_inertia(mass, inertia_size)}</inertial>\n"
    )
    for box in boxes:
        text += _visual(box)
        if collide:
            text += _collision(box)
    text += "    </link>\n"
    return text


def joint(name, parent, child, axis, lower, upper, *, effort, p=0.0, d=0.0,
          mimic=None, velocity=None) -> str:
    """A revolute joint at the child's frame origin; axis in the child frame.

    velocity: the joint's velocity limit, rad/s (default: ARM_VELOCITY for the
    arm's joints, HAND_VELOCITY for the hand's). The plant does not enforce
    it; the grasp controller never commands a joint faster.

    effort > 0 makes an actuator with PD gains (p, d); a mimic joint gets no
    actuator and is tied to its driver by a Drake coupler constraint.
    """
    if velocity is None:
        velocity = ARM_VELOCITY if name in ARM_JOINT_NAMES else HAND_VELOCITY
    text = f'    <joint name="{name}" type="revolute">\n'
    text += f"      <parent>{parent}</parent><child>{child}</child>\n"
    text += f"      <axis><xyz>{_fmt(axis)}</xyz>\n"
    text += (
        f"        <limit><lower>{lower:.6g}</lower><upper>{upper:.6g}</upper>"
        f"<effort>{effort:g}</effort><velocity>{velocity:g}</velocity></limit>\n"
    )
    text += "        <dynamics><damping>0.0</damping></dynamics>\n"
    text += "      </axis>\n"
    if effort > 0:
        text += f'      <drake:controller_gains p="{p:g}" d="{d:g}"/>\n'
    if mimic is not None:
        driver, multiplier, offset = mimic
        text += (
            f'      <drake:mimic joint="{driver}" multiplier="{multiplier:g}"'
            f' offset="{offset:g}"/>\n'
        )
    text += "    </joint>\n"
    return text


# Arm PD gains [ours]: with the robot's gravity off (it is as if
# gravity-compensated, docs/method.md "The simulation around it") the arm only has to track the
# controller's desired state; 1500 N*m/rad keeps the palm within a millimetre
# of its command under light contact.
ARM_P, ARM_D, ARM_EFFORT = 1500.0, 150.0, 200.0
# Finger PD gains [ours]: soft enough that a finger frozen at first touch
# presses lightly (2 N*m effort cap), stiff enough to track a 2 rad/s closing.
FINGER_P, FINGER_D, FINGER_EFFORT = 4.0, 0.04, 2.0

# Velocity limits [ours]: 3 rad/s for the arm (its resolved-rate motions stay
# under 1 rad/s); 12 rad/s for the hand, the fastest the controller moves a
# finger (its re-grasp return through space the hand has just opened).
ARM_VELOCITY, HAND_VELOCITY = 3.0, 12.0
ARM_JOINT_NAMES = ("shoulder_yaw", "shoulder_pitch", "shoulder_roll", "elbow",
                   "forearm_roll", "wrist_pitch", "wrist_yaw")

# [ours] The base hangs 0.5 m above the world origin, where the default
# cylinder lies, so the arm reaches it with the elbow bent.
BASE_HEIGHT = 0.5

SKIN = "0.85 0.72 0.6 1"
PAD = "0.25 0.55 0.85 1"
METAL = "0.7 0.7 0.75 1"


def arm() -> str:
    """7 joints: shoulder yaw/pitch/roll, elbow, forearm roll, wrist pitch/yaw.

    [ours] The arm hangs from a base 0.5 m above the cylinder's centre, its
    first axis vertical through that centre, so any hand yaw about the
    vertical is reachable; links along -z at q = 0.
    """
    text = link("base", None, (0, 0, BASE_HEIGHT, 0, 0, 0), 5.0,
                [Box("base", (0.12, 0.12, 0.06), (0, 0, 0.03, 0, 0, 0), False, METAL)],
                collide=False)
    text += '    <joint name="base_weld" type="fixed"><parent>world</parent><child>base</child></joint>\n'
    # Robonaut 2 proxies: shoulder offset 0.321 is the torso-to-shoulder
    # distance and has no role with a fixed base; upper arm 0.355 + 0.054.
    upper, forearm = 0.355 + 0.054, 0.357
    text += link("shoulder_yaw_link", "base", (0, 0, 0, 0, 0, 0), 1.0,
                 [Box("shoulder_yaw_link", (0.08, 0.08, 0.05), (0, 0, -0.025, 0, 0, 0), False, METAL)],
                 collide=False)
    text += joint("shoulder_yaw", "base", "shoulder_yaw_link", (0, 0, 1), -3.1, 3.1,
                  effort=ARM_EFFORT, p=ARM_P, d=ARM_D)
    text += link("shoulder_pitch_link", "shoulder_yaw_link", (0, 0, -0.05, 0, 0, 0), 1.0,
                 [Box("shoulder_pitch_link", (0.07, 0.07, 0.06), (0, 0, 0, 0, 0, 0), False, METAL)],
                 collide=False)
    text += joint("shoulder_pitch", "shoulder_yaw_link", "shoulder_pitch_link", (0, 1, 0),
                  -2.0, 2.0, effort=ARM_EFFORT, p=ARM_P, d=ARM_D)
    text += link("upper_arm", "shoulder_pitch_link", (0, 0, 0, 0, 0, 0), 2.5,
                 [Box("upper_arm", (0.07, 0.07, upper), (0, 0, -upper / 2, 0, 0, 0), False, METAL)],
                 com=(0, 0, -upper / 2), collide=False)
    text += joint("shoulder_roll", "shoulder_pitch_link", "upper_arm", (0, 0, 1), -3.0, 3.0,
                  effort=ARM_EFFORT, p=ARM_P, d=ARM_D)
    text += link("elbow_link", "upper_arm", (0, 0, -upper, 0, 0, 0), 0.8,
                 [Box("elbow_link", (0.06, 0.06, 0.06), (0, 0, 0, 0, 0, 0), False, METAL)],
                 collide=False)
    text += joint("elbow", "upper_arm", "elbow_link", (0, 1, 0), 0.0, 2.6,
                  effort=ARM_EFFORT, p=ARM_P, d=ARM_D)
    text += link("forearm", "elbow_link", (0, 0, 0, 0, 0, 0), 2.0,
                 [Box("forearm", (0.06, 0.06, forearm), (0, 0, -forearm / 2, 0, 0, 0), False, METAL)],
                 com=(0, 0, -forearm / 2), collide=False)
    text += joint("forearm_roll", "elbow_link", "forearm", (0, 0, 1), -3.0, 3.0,
                  effort=ARM_EFFORT, p=ARM_P, d=ARM_D)
    text += link("wrist_pitch_link", "forearm", (0, 0, -forearm, 0, 0, 0), 0.3,
                 [Box("wrist_pitch_link", (0.04, 0.05, 0.03), (0, 0, 0, 0, 0, 0), False, METAL)],
                 collide=False)
    text += joint("wrist_pitch", "forearm", "wrist_pitch_link", (0, 1, 0), -1.22, 1.22,
                  effort=ARM_EFFORT, p=ARM_P, d=ARM_D)
    return text


# Phalanx lengths, m. [G] Robonaut.xml's DH link lengths a: index and middle
# 45.72 and 26.67 mm, ring and little 40.6908 and 26.67 mm, the thumb's
# proximal 46.8376 mm, the finger yaw link 8.0518 mm; the fingertip 17.78 mm
# (iv/bph3.iv reaches 0.700 in past the distal joint); [R2] the thumb's
# distal joint to its tip 33.02 mm (r2c.right_hand.xacro).
INDEX_LENGTHS = (0.04572, 0.02667, 0.01778)
RING_LENGTHS = (0.0406908, 0.02667, 0.01778)
THUMB_LENGTHS = (0.0468376, 0.03302)
YAW_LINK = 0.0080518
# The couplings. Ring and little: one flexion DOF each on the real hand,
# whose ratios are not published; [R2]'s simulator splits one ring (little)
# command equally over its three joints (r2sim_full_params.yaml, factors
# 0.5, 0.5, 0.5), so the middle and distal joints follow the proximal at
# 1.0 (equal flexion, as one tendon would give). The palm cup turns the
# ring's base by CUP_RATIO of the little's [G].
RING_COUPLING = (1.0, 1.0)
CUP_RATIO = 0.5
# The palm pads' (roll, pitch, yaw), rad [ours]: the groove. `--pads
# graspit-tilts` gives them instead the normals of [G]'s palm surface fitted
# at the thenar crest, (0.1244, -0.0091, 0.9922), and under the index and
# middle knuckles, (0.2529, 0.0125, 0.9674) (roll = -asin(n_y), pitch =
# atan2(n_x, n_z)), at the same places: a variant for the sensitivity sweep.
PAD_TILTS = ((-0.15, 0.5, 0.0), (0.0, -0.45, 0.0))
GRASPIT_PAD_TILTS = ((0.0091, 0.1247, 0.0), (-0.0125, 0.2556, 0.0))
# `--pads graspit`: [G]'s own palm (models/sdf/README.md, "The GraspIt!
# palm"): the two pads' faces on [G]'s palm surface as fitted from
# iv/right_palm.iv, centred at the thenar crest (40.29, -20.09, 19.84) mm
# and under the index and middle knuckles (76.41, -15.56, -2.55) mm with the
# fitted normals, the thenar pad thick enough to stand on the palm; [G]'s
# finger and thumb bases 16.6 mm below its palm frame; [ours] the palm's and
# the palm cup's backings lowered under the finger-base pad (faces at
# -8 mm), the ulnar pad's face at the finger-base pad's height. None: the
# project's groove.
GRASPIT_PADS = (
    ((0.040, 0.034, 0.020), (0.04029, -0.02009, 0.01984), (0.1244, -0.0091, 0.9922)),
    ((0.026, 0.050, 0.010), (0.07641, -0.01556, -0.00255), (0.2529, 0.0125, 0.9674)),
)
GRASPIT_FINGER_AXIS_Z = -0.0166
GRASPIT_BACKING_FACE_Z = -0.008
PALM_SHAPE = None


def _pad_pose(size, face_centre, normal) -> tuple:
    """The pose (x, y, z, roll, pitch, yaw) of a box pad whose outer face
    (+z) is centred at face_centre with this outward normal."""
    n = [v / math.sqrt(sum(c * c for c in normal)) for v in normal]
    roll, pitch = -math.asin(n[1]), math.atan2(n[0], n[2])
    centre = [c - n_i * size[2] / 2 for c, n_i in zip(face_centre, n, strict=True)]
    return (*centre, roll, pitch, 0.0)


# Palm frame P [ours]: origin at the wrist, x toward the fingers, z out of the
# palm face (toward a grasped object), y = z cross x toward the little finger.
# At q = 0 P has x along the forearm's -z and z along the forearm's +x.
PALM_FACE_Z = 0.0  # the palm backing's face; pads stand proud of it
FINGER_AXIS_Z = -0.002


def _palm_pads() -> list:
    if PALM_SHAPE == "graspit":
        return [Box(name, size, _pad_pose(size, centre, normal), True, PAD)
                for name, (size, centre, normal) in zip(
                    ("palm_thumb_base", "palm_finger_base"), GRASPIT_PADS, strict=True)]
    return [
        # Thenar pad (base of the thumb) [ours]: raised and tilted toward the
        # palm's centre (about +y by 0.5 rad, so its normal leans toward the
        # fingers, and a little toward the ulnar side), so that with the
        # finger-base pad it forms a groove across the palm that a cylinder
        # can sit in (models/sdf/README.md: why not [G]'s palm).
        Box("palm_thumb_base", (0.040, 0.034, 0.012), (0.028, -0.021, 0.010, *PAD_TILTS[0]),
            True, PAD),
        # Finger-base pad: under the index and middle knuckles, tilted back
        # toward the palm's centre.
        Box("palm_finger_base", (0.026, 0.050, 0.010), (0.074, -0.015, 0.008, *PAD_TILTS[1]),
            True, PAD),
    ]


def hand() -> str:
    text = ""
    backing_z = (GRASPIT_BACKING_FACE_Z if PALM_SHAPE == "graspit" else PALM_FACE_Z) - 0.01
    # Palm: the rigid part (thumb side, index and middle bases).  The backing
    # is recessed below the two pads; like every collision surface of the
    # hand it is tactile [ours: the paper's simulation senses every contact,
    # and a surface the closing guard cannot feel is pressed on unguarded].
    palm_boxes = [
        Box("palm_backing", (0.095, 0.0525, 0.02), (0.0475, -0.01425, backing_z, 0, 0, 0),
            True, SKIN),
        *_palm_pads(),
    ]
    text += link("palm", "wrist_pitch_link", (0, 0, 0, 0, math.pi / 2, 0), 0.4,
                 palm_boxes, com=(0.0475, -0.01, -0.005), inertia_size=(0.095, 0.0525, 0.03))
    text += joint("wrist_yaw", "wrist_pitch_link", "palm", (0, 0, 1), -0.785, 0.785,
                  effort=ARM_EFFORT, p=ARM_P, d=ARM_D)

    # Palm cup: the ulnar side, carrying ring and little; its axis runs along
    # the palm's x between middle and ring [ours], curling the ulnar side
    # toward z. [G] drives the little finger's metacarpal by the palm cup's
    # value and the ring's by half of it (`d9`, `d9*0.5`): here the little
    # finger and the ulnar pad ride on `palm_cup`, the ring on `ring_cup`,
    # coupled to it at CUP_RATIO.
    cup_y = 0.012
    ulnar_z = GRASPIT_PADS[1][1][2] - 0.004 if PALM_SHAPE == "graspit" else 0.002
    cup_boxes = [
        Box("palm_cup_backing", (0.090, 0.0285, 0.02), (0.045, 0.01425, backing_z, 0, 0, 0),
            True, SKIN),
        Box("palm_ulnar", (0.050, 0.024, 0.008), (0.040, 0.015, ulnar_z, 0, 0, 0), True, PAD),
    ]
    text += link("palm_cup", "palm", (0, cup_y, 0, 0, 0, 0), 0.1, cup_boxes,
                 com=(0.045, 0.014, -0.005), inertia_size=(0.09, 0.0285, 0.02))
    text += joint("palm_cup_joint", "palm", "palm_cup", (1, 0, 0), 0.0, 0.5236,
                  effort=FINGER_EFFORT, p=FINGER_P, d=FINGER_D)
    text += link("ring_cup", "palm", (0, cup_y, 0, 0, 0, 0), 0.01,
                 [Box("ring_cup", (0.010, 0.010, 0.010), (0.088, 0.009, 0, 0, 0, 0), False, SKIN)],
                 collide=False)
    text += joint("ring_cup_joint", "palm", "ring_cup", (1, 0, 0), 0.0, 0.5236 * CUP_RATIO,
                  effort=0, mimic=("palm_cup_joint", CUP_RATIO, 0.0))

    # Index and middle: yaw on an 8.05 mm link [G], then three phalanges
    # [G]; the distal joint is driven by the middle one at 1:1 with [G]'s
    # +5.9 degrees.
    flex_axis = (0, -1, 0)  # flexion curls the finger toward +z (the palm side)
    axis_z = _finger_axis_z()
    for name, base in (("index", (0.088, -0.027)), ("middle", (0.088, -0.003))):
        text += link(f"{name}_yaw_link", "palm", (base[0], base[1], axis_z, 0, 0, 0), 0.01,
                     [Box(f"{name}_yaw_link", (YAW_LINK, 0.016, 0.016), (YAW_LINK / 2, 0, 0, 0, 0, 0),
                          False, SKIN)],
                     collide=False)
        text += joint(f"{name}_yaw", "palm", f"{name}_yaw_link", (0, 0, 1), -0.35, 0.17,
                      effort=FINGER_EFFORT, p=FINGER_P, d=FINGER_D)
        text += _phalanges(name, f"{name}_yaw_link", YAW_LINK,
                           lengths=INDEX_LENGTHS, flex_axis=flex_axis,
                           middle_driver=None, distal_mimic=(f"{name}_middle_joint", 1.0, math.radians(5.9)))
    # Ring and little: one flexion DOF drives all three phalanges, the
    # middle and distal joints at RING_COUPLING of the proximal one.
    for name, base, parent in (("ring", (0.093, 0.021 - cup_y), "ring_cup"),
                               ("little", (0.090, 0.042 - cup_y), "palm_cup")):
        text += _phalanges(name, parent, None, base=(base[0], base[1], axis_z),
                           lengths=RING_LENGTHS, flex_axis=flex_axis,
                           middle_driver=(f"{name}_proximal_joint", RING_COUPLING[0], 0.0),
                           distal_mimic=(f"{name}_proximal_joint", RING_COUPLING[1], 0.0))
    text += _thumb()
    return text


def _finger_axis_z() -> float:
    return GRASPIT_FINGER_AXIS_Z if PALM_SHAPE == "graspit" else FINGER_AXIS_Z


def _phalanges(name, parent, offset_x, *, lengths, flex_axis, middle_driver, distal_mimic,
               base=None) -> str:
    widths = (0.020, 0.017, 0.013)  # proximal .020, distal .013 (models/sdf/README.md); middle between
    masses = (0.040, 0.020, 0.010)
    text = ""
    pose = (offset_x, 0, 0, 0, 0, 0) if base is None else (*base, 0, 0, 0)
    previous = parent
    for segment, length, width, mass in zip(
            ("proximal", "middle", "distal"), lengths, widths, masses, strict=True):
        body = f"{name}_{segment}"
        box = Box(body, (length, width, width), (length / 2, 0, 0, 0, 0, 0), True, SKIN)
        text += link(body, previous, pose, mass, [box], com=(length / 2, 0, 0))
        if segment == "proximal":
            text += joint(f"{body}_joint", previous, body, flex_axis, 0.0, 1.48,
                          effort=FINGER_EFFORT, p=FINGER_P, d=FINGER_D)
        elif segment == "middle":
            if middle_driver is None:
                text += joint(f"{body}_joint", previous, body, flex_axis, 0.0, 1.48,
                              effort=FINGER_EFFORT, p=FINGER_P, d=FINGER_D)
            else:
                text += joint(f"{body}_joint", previous, body, flex_axis, 0.0, 1.48, effort=0,
                              mimic=middle_driver)
        else:
            text += joint(f"{body}_joint", previous, body, flex_axis, 0.0, 1.6, effort=0,
                          mimic=distal_mimic)
        previous = body
        pose = (length, 0, 0, 0, 0, 0)
    return text


def _thumb() -> str:
    """Thumb: yoke, proximal and distal flexion.

    [ours] At q = 0 the thumb lies in the palm plane pointing along -y (out of
    the radial edge). The yoke turns it about the palm normal toward the
    wrist (negative; the range -1.05..0.09 of GraspIt's thumb joint 0, models/sdf/README.md); flexion, about
    the link's -x, curls it toward the palm side. Yoked toward the wrist and
    flexed, it wraps the near side of an object lying across the palm while
    the fingers wrap the far side: thumb-fingers opposition. The base is
    moved from an earlier (0.046, -0.027) to the palm's radial edge
    (0.046, -0.040) so that the thumb does not pass through the thenar pad.
    """
    text = link("thumb_yoke_link", "palm", (0.046, -0.040, _finger_axis_z(), 0, 0, 0), 0.02,
                [Box("thumb_yoke_link", (0.016, 0.010, 0.016), (0, -0.005, 0, 0, 0, 0), False, SKIN)],
                collide=False)
    text += joint("thumb_yoke", "palm", "thumb_yoke_link", (0, 0, 1), -1.05, 0.09,
                  effort=FINGER_EFFORT, p=FINGER_P, d=FINGER_D)
    axis = (-1, 0, 0)
    length_p, length_d = THUMB_LENGTHS
    text += link("thumb_proximal", "thumb_yoke_link", (0, -0.010, 0, 0, 0, 0), 0.04,
                 [Box("thumb_proximal", (0.020, length_p, 0.020), (0, -length_p / 2, 0, 0, 0, 0), True, SKIN)],
                 com=(0, -length_p / 2, 0))
    text += joint("thumb_proximal_joint", "thumb_yoke_link", "thumb_proximal", axis, -0.52, 1.48,
                  effort=FINGER_EFFORT, p=FINGER_P, d=FINGER_D)
    text += link("thumb_distal", "thumb_proximal", (0, -length_p, 0, 0, 0, 0), 0.02,
                 [Box("thumb_distal", (0.016, length_d, 0.016), (0, -length_d / 2, 0, 0, 0, 0), True, SKIN)],
                 com=(0, -length_d / 2, 0))
    text += joint("thumb_distal_joint", "thumb_proximal", "thumb_distal", axis, 0.0, 1.31,
                  effort=FINGER_EFFORT, p=FINGER_P, d=FINGER_D)
    return text


def model_text() -> str:
    """The SDF of the hand-arm with the module's current numbers."""
    return (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by tools/generate_hand_arm.py; edit that, not this. -->\n"
        '<sdf version="1.9" xmlns:drake="http://drake.mit.edu">\n'
        '  <model name="hand_arm">\n'
        + arm()
        + hand()
        + "  </model>\n</sdf>\n"
    )


def main(argv=None) -> None:
    import argparse

    global RING_COUPLING, CUP_RATIO, PAD_TILTS, PALM_SHAPE
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ring-coupling", metavar="MIDDLE,DISTAL",
                        help="ring and little coupling ratios (default 1.0,1.0)")
    parser.add_argument("--cup-ratio", type=float, help="ring cup ratio (default 0.5)")
    parser.add_argument("--pads", choices=("groove", "graspit-tilts", "graspit"),
                        default="groove",
                        help="the palm pads (default: the project's groove; graspit-tilts: "
                        "[G]'s normals at the project's places; graspit: [G]'s palm)")
    parser.add_argument("--out", default=str(OUT))
    args = parser.parse_args(argv)
    if args.pads == "graspit-tilts":
        PAD_TILTS = GRASPIT_PAD_TILTS
    if args.pads == "graspit":
        PALM_SHAPE = "graspit"
    if args.ring_coupling:
        RING_COUPLING = tuple(float(v) for v in args.ring_coupling.split(","))
    if args.cup_ratio is not None:
        CUP_RATIO = args.cup_ratio
    out = Path(args.out)
    out.write_text(model_text())
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
