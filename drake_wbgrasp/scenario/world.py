"""Which world a run's trials happen in: one typed field of the scenario.

`Scenario.world` names the world whose station the grasp diagram plugs into
(`station.worlds` maps each type to its station factory). In YAML the world
is the mapping's tag, as Drake's hardware_sim names its drivers:

    world: !Hydroelastic {}
    world: !Kinematic {closing: together}

An untagged mapping (`world: {}`, `world: {closing: together}`) sets fields
of the world the layers before it chose (`scenario.world_layer`).
"""

# No `from __future__ import annotations`: pydrake's YAML reader needs the
# fields' types as types.
import math
from dataclasses import dataclass

from drake_wbgrasp.scenario.errors import InputError


@dataclass(kw_only=True)
class Hydroelastic:
    """The default world: Drake's MultibodyPlant with hydroelastic contact
    (the scenario's plant_config: SAP, 10 ms), PD-controlled actuators, and
    a tactile sensor reading the plant's contact surfaces. It has no fields
    of its own: the plant_config, the model, the object and max_penetration
    describe it."""


#: The closing orders of the kinematic world (`Kinematic.closing`).
CLOSING_ORDERS = ("base_outward", "together")


@dataclass(kw_only=True)
class Kinematic:
    """The paper's own setting (section 5: "We simulated the kinematics of
    both the Robonaut hand and arm as a single mechanism"): the hand-arm is
    a mechanism whose joints are set, within their limits and couplings, by
    guarded motions; contact is found by signed-distance queries on the
    scene graph; nothing is integrated over time. docs/kinematic.md has the
    rules and where each number comes from.

    Attributes:
        contact_distance: a tactile region touches the object when its
            signed distance to it is in [0, contact_distance], m (GraspIt!'s
            Contact::THRESHOLD, 0.2 mm).
        contact_tolerance: a motion step that would put robot geometry
            inside the object is bisected back until the geometry that
            stops it lies within [0, contact_tolerance] of the object, m
            (GraspIt!'s 0.1 mm); the motion stops there.
        max_corner_travel: the longest any tactile corner moves between two
            checks of a guarded motion, m (half the thinnest tactile box,
            8 mm: no region can pass through a surface between checks).
        min_corner_travel: the shortest increment a guarded motion takes
            near the object, m: each increment moves a region's corners at
            most half its clearance, but not less than this (GraspIt!'s own
            increment, 0.01 rad at a 9 cm fingertip lever: about 1 mm).
        closing: how the hand closes: "base_outward" (the hydroelastic
            world's own rule: each finger from its base outward, a touching
            segment stops the joints that move it, a finger stopped short
            of its tip wraps on) or "together" (GraspIt!'s autoGrasp: every
            closing joint at one rate, a touching link stops its own joint
            and every joint before it in its chain, the joints beyond close
            on; no wrap).
        motion_tolerance: a resolved-rate motion (lift, displacement, return)
            ends when every point it drives is within this of its target, m.
        max_iterations: the most resolved-rate iterations (and wrap or pivot
            increments) one motion may take: a safety bound.
    """

    contact_distance: float = 0.0002
    contact_tolerance: float = 0.0001
    max_corner_travel: float = 0.004
    min_corner_travel: float = 0.001
    closing: str = "base_outward"
    motion_tolerance: float = 1e-6
    max_iterations: int = 100


#: The scenario's world: one of the worlds' configs (the first, Hydroelastic,
#: is what an untagged mapping loads as).
WorldConfig = Hydroelastic | Kinematic

#: World name (`--world NAME`) -> its class.
WORLD_TYPES: dict[str, type] = {cls.__name__.lower(): cls for cls in (Hydroelastic, Kinematic)}


def world_name(config) -> str:
    """The world's name in reports: "hydroelastic" or "kinematic"."""
    return type(config).__name__.lower()


def world_tag(config_or_class) -> str:
    """The world's YAML tag: "!Hydroelastic", "!Kinematic"."""
    cls = config_or_class if isinstance(config_or_class, type) else type(config_or_class)
    return "!" + cls.__name__


def validate_world(config) -> None:
    """Checks what the schema's types cannot.

    Raises:
        InputError: naming the field (world.contact_distance, ...).
    """
    if not isinstance(config, Kinematic):
        return
    for name in ("contact_distance", "contact_tolerance", "max_corner_travel",
                 "min_corner_travel", "motion_tolerance"):
        value = getattr(config, name)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not (
                math.isfinite(value) and value > 0):
            raise InputError(f"world.{name}", repr(value), "must be a positive number")
    if not config.contact_tolerance <= config.contact_distance:
        raise InputError("world.contact_tolerance", repr(config.contact_tolerance),
                         f"must be <= world.contact_distance ({config.contact_distance!r})")
    if not config.min_corner_travel <= config.max_corner_travel:
        raise InputError("world.min_corner_travel", repr(config.min_corner_travel),
                         f"must be <= world.max_corner_travel ({config.max_corner_travel!r})")
    if config.closing not in CLOSING_ORDERS:
        raise InputError("world.closing", repr(config.closing),
                         "one of " + ", ".join(CLOSING_ORDERS))
    if not isinstance(config.max_iterations, int) or isinstance(config.max_iterations, bool) \
            or config.max_iterations < 1:
        raise InputError("world.max_iterations", repr(config.max_iterations),
                         "must be an integer >= 1")
