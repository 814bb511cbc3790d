"""Writes models/sdf/upper_body.sdf, the project's humanoid upper body: a
torso with a tactile chest and two Robonaut-like 7-DOF arms, each with the
project's 12-DOF hand (the paper's section 6: "two-armed grasping ... with
proximal contact points on humanoid arms and chest").

The SDF is committed; this script is how it was made:

    python tools/generate_upper_body.py

The right arm and hand are exactly tools/generate_hand_arm.py's (read from
its model text), every name prefixed `right_`, hung from the right shoulder
instead of the hand-arm's base; the left is their mirror image through the
torso's sagittal plane (every pose and axis reflected, y -> -y), names
prefixed `left_`, so that the same joint positions give mirrored
configurations. Numbers marked [R2] are from NASA's Robonaut 2 description
(repository traclabs/nasa_r2_common, r2_description/urdf/r2.right_arm.xacro
and r2.left_arm.xacro, r2.body.xacro); [ours] are this project's choices;
models/sdf/README.md lists each number with its source.
"""

from __future__ import annotations

import importlib.util
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "models" / "sdf" / "upper_body.sdf"


def _hand_arm_module():
    """tools/generate_hand_arm.py as a module (its numbers and helpers)."""
    spec = importlib.util.spec_from_file_location("generate_hand_arm",
                                                  HERE / "generate_hand_arm.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("generate_hand_arm", module)
    spec.loader.exec_module(module)
    return module


HAND_ARM = _hand_arm_module()

# [R2] The shoulder's distance from the chest's centre: r2.right_arm.xacro's
# joint1 lies 0.320929 m along joint0's axis from chest_base (the left arm's
# 0.316611); its axis is 0.26 rad from the lateral, so the shoulder stands
# 0.31 m to the side. [ours] 0.32 m to each side, level with each other.
SHOULDER_HALF_WIDTH = 0.32
# [ours] The shoulders' height above the world origin, where the objects'
# centres lie by default: the hand-arm's base height, so that an arm reaches
# an object in front of the chest with the elbow bent, as the hand-arm does.
SHOULDER_HEIGHT = HAND_ARM.BASE_HEIGHT
# [ours] The torso: a box between the shoulders, its front face (the chest)
# TORSO_DEPTH / 2 in front of the shoulders' plane; 0.36 wide leaves 0.11 m
# between its side and each upper arm's axis (the upper arm is 0.07 wide).
TORSO_SIZE = (0.24, 0.36, 0.60)  # depth (x), width (y), height (z), m
TORSO_TOP = 0.06  # the torso's top above the shoulders' axis height, m
# [ours] The chest: a tactile pad on the torso's front face, 0.30 wide and
# 0.36 tall, 1 cm thick, its top 0.08 m below the shoulders.
CHEST_SIZE = (0.010, 0.30, 0.36)
CHEST_TOP_BELOW_SHOULDER = 0.08
# [ours] The arm's tactile sleeves: a pad covering each upper arm's and
# forearm's link box, 5 mm proud of it on every side, so that the arm senses
# a contact anywhere on its surface (the hand-arm's arm links do not collide).
SLEEVE = 0.005

SIDES = ("right", "left")
DRAKE_NS = "http://drake.mit.edu"
DRAKE = "{" + DRAKE_NS + "}"
ET.register_namespace("drake", DRAKE_NS)


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split()]


def _fmt(values) -> str:
    """As the hand-arm's numbers are written, without negative zeros."""
    return HAND_ARM._fmt([value + 0.0 for value in values])


def _mirror_pose(text: str) -> str:
    """A pose reflected through the xz plane: (x, -y, z, -roll, pitch, -yaw)
    (M R M for M = diag(1, -1, 1) takes Rz(y) Ry(p) Rx(r) to
    Rz(-y) Ry(p) Rx(-r))."""
    x, y, z, roll, pitch, yaw = _floats(text)
    return _fmt((x, -y, z, -roll, pitch, -yaw))


def _mirror_axis(text: str) -> str:
    """A joint axis reflected as an axial vector: -M a, so that the mirrored
    joint at the same angle turns the mirrored link the mirrored way."""
    ax, ay, az = _floats(text)
    return _fmt((-ax, ay, -az))


def _arm_and_hand(side: str) -> list[ET.Element]:
    """The hand-arm's links and joints, renamed for `side`, hung from the
    torso's `side` shoulder, mirrored for the left."""
    model = ET.fromstring(HAND_ARM.model_text()).find("model")
    prefix = f"{side}_"
    mirror = side == "left"
    elements = []
    for element in model:
        name = element.get("name")
        if name in ("base", "base_weld"):
            continue  # the hand-arm's base: here the torso's shoulder mount
        element.set("name", prefix + name)
        for tag in ("parent", "child"):
            child = element.find(tag)
            if child is not None:
                child.text = "torso" if child.text == "base" else prefix + child.text
        for node in element.iter():
            if node.tag in ("collision", "visual"):
                node.set("name", prefix + node.get("name"))
            if node.tag == "pose":
                relative = node.get("relative_to")
                if relative is not None:
                    node.set("relative_to", "torso" if relative == "base" else prefix + relative)
                    if relative == "base":
                        # The arm's first link: at the shoulder, not at the base.
                        node.text = HAND_ARM._fmt(
                            (0.0, -SHOULDER_HALF_WIDTH, SHOULDER_HEIGHT, 0.0, 0.0, 0.0))
                if mirror:
                    node.text = _mirror_pose(node.text)
            if node.tag == "xyz" and mirror:
                node.text = _mirror_axis(node.text)
            if node.tag == DRAKE + "mimic":
                node.set("joint", prefix + node.get("joint"))
        elements.append(element)
    return elements


def _sleeves(side: str) -> dict[str, str]:
    """The tactile sleeve of each arm link of `side` (link name -> the
    collision and visual text to add to it); the links' frames are at their
    upper ends, along -z, mirrored or not alike."""
    sleeves = {}
    for link_name, width, length in (("upper_arm", 0.07, 0.355 + 0.054), ("forearm", 0.06, 0.357)):
        size = (width + 2 * SLEEVE, width + 2 * SLEEVE, length)
        box = HAND_ARM.Box(f"{side}_{link_name}_sleeve", size, (0, 0, -length / 2, 0, 0, 0),
                           True, HAND_ARM.PAD)
        sleeves[f"{side}_{link_name}"] = HAND_ARM._collision(box) + HAND_ARM._visual(box)
    return sleeves


def _torso() -> str:
    depth, _, height = TORSO_SIZE
    centre_z = SHOULDER_HEIGHT + TORSO_TOP - height / 2
    body = HAND_ARM.Box("torso", TORSO_SIZE, (0, 0, centre_z, 0, 0, 0), False, HAND_ARM.METAL)
    chest_z = SHOULDER_HEIGHT - CHEST_TOP_BELOW_SHOULDER - CHEST_SIZE[2] / 2
    chest = HAND_ARM.Box("chest", CHEST_SIZE, (depth / 2 + CHEST_SIZE[0] / 2, 0, chest_z, 0, 0, 0),
                         True, HAND_ARM.PAD)
    text = HAND_ARM.link("torso", None, (0, 0, 0, 0, 0, 0), 20.0, [body], collide=False,
                         com=(0, 0, centre_z))
    # The chest collides (a tactile region); the torso's box does not.
    text = text.replace("    </link>\n", HAND_ARM._collision(chest) + HAND_ARM._visual(chest)
                        + "    </link>\n", 1)
    text += ('    <joint name="torso_weld" type="fixed">'
             '<parent>world</parent><child>torso</child></joint>\n')
    return text


def model_text() -> str:
    """The SDF of the upper body with the module's current numbers."""
    parts = [_torso()]
    for side in SIDES:
        sleeves = _sleeves(side)
        for element in _arm_and_hand(side):
            text = "    " + ET.tostring(element, encoding="unicode").rstrip() + "\n"
            text = text.replace(f' xmlns:drake="{DRAKE_NS}"', "")
            name = element.get("name")
            if element.tag == "link" and name in sleeves:
                text = text.replace("    </link>\n", sleeves[name] + "    </link>\n")
            parts.append(text)
    return (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by tools/generate_upper_body.py; edit that, not this. -->\n"
        '<sdf version="1.9" xmlns:drake="http://drake.mit.edu">\n'
        '  <model name="upper_body">\n'
        + "".join(parts)
        + "  </model>\n</sdf>\n"
    )


def main(argv=None) -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(OUT))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.write_text(model_text())
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
