"""The object the hand grasps: one typed field of the scenario, with a shape.

`Scenario.object` holds exactly one of `Cylinder` (the paper's, the
default), `Box`, `Sphere`, `Capsule` or `Mesh`; in YAML the shape is the
mapping's tag (pydrake's `yaml_load_typed` reads a typed union so):

    object: !Box {size: [0.06, 0.06, 0.20]}

Each shape has its sizes and the same four fields: position, rpy_deg,
mesh_resolution_hint and mu. The object's frame O has its z along the
shape's axis (a cylinder's or capsule's, a box's third size, a mesh's z);
the default rpy_deg (0, 90, 0) lays that axis along the world's x. An
untagged mapping (`object: {radius: 0.05}`) sets fields of the shape the
layers before it chose (`scenario.object_layer`). docs/objects.md has an
example of each.
"""

# No `from __future__ import annotations`: pydrake's YAML reader needs the
# fields' types as types.
import math
from dataclasses import dataclass, field

from drake_wbgrasp.scenario.errors import InputError


def _origin() -> list[float]:
    return [0.0, 0.0, 0.0]


def _lying() -> list[float]:
    return [0.0, 90.0, 0.0]


# The four fields every shape has; each class's docstring ends with them.
_COMMON = """
        position: the object frame's origin in the world, m [x, y, z].
        rpy_deg: roll, pitch, yaw of the object frame in the world, degrees
            (its z is the shape's axis; (0, 90, 0) lays it along world x).
        mesh_resolution_hint: resolution of the rigid hydroelastic mesh
            Drake makes of the shape, m (a box and a mesh use their own faces:
            there it is not used).
        mu: Coulomb friction coefficient of its surface (static and dynamic).
"""


@dataclass(kw_only=True)
class Cylinder:
    __doc__ = """A cylinder, the paper's object (the default).

    Attributes:
        radius: radius, m (the paper's is 0.04).
        length: length along its axis (O's z), m.""" + _COMMON

    radius: float = 0.04
    length: float = 0.30
    position: list[float] = field(default_factory=_origin)
    rpy_deg: list[float] = field(default_factory=_lying)
    mesh_resolution_hint: float = 0.01
    mu: float = 1.0


@dataclass(kw_only=True)
class Box:
    __doc__ = """A box.

    Attributes:
        size: its edge lengths along O's x, y and z, m.""" + _COMMON

    size: list[float] = field(default_factory=lambda: [0.06, 0.06, 0.20])
    position: list[float] = field(default_factory=_origin)
    rpy_deg: list[float] = field(default_factory=_lying)
    mesh_resolution_hint: float = 0.01
    mu: float = 1.0


@dataclass(kw_only=True)
class Sphere:
    __doc__ = """A sphere.

    Attributes:
        radius: radius, m.""" + _COMMON

    radius: float = 0.05
    position: list[float] = field(default_factory=_origin)
    rpy_deg: list[float] = field(default_factory=_lying)
    # [ours] 5 mm: at 10 mm the tessellated sphere's facets turned the sensed
    # normals up to 5.7 degrees from the true sphere's (3.3 at 5 mm).
    mesh_resolution_hint: float = 0.005
    mu: float = 1.0


@dataclass(kw_only=True)
class Capsule:
    __doc__ = """A capsule: a cylinder with hemispherical ends (Drake's Capsule).

    Attributes:
        radius: radius of the cylinder and of its end caps, m.
        length: length of its cylindrical part along O's z, m (the capsule
            is this plus two radii long).""" + _COMMON

    radius: float = 0.04
    length: float = 0.22
    position: list[float] = field(default_factory=_origin)
    rpy_deg: list[float] = field(default_factory=_lying)
    mesh_resolution_hint: float = 0.01
    mu: float = 1.0


@dataclass(kw_only=True)
class Mesh:
    __doc__ = """A closed triangle mesh from an OBJ file (rigid hydroelastic from
    its own triangles, which Drake supports for a rigid Mesh, convex or not).

    Attributes:
        url: the OBJ file: `package://drake_wbgrasp/meshes/NAME.obj` (the
            project's, models/meshes/README.md), another package:// or
            file:// URL, or a file path.
        scale: uniform scale from the file's units to metres.""" + _COMMON

    url: str = "package://drake_wbgrasp/meshes/handrail.obj"
    scale: float = 1.0
    position: list[float] = field(default_factory=_origin)
    rpy_deg: list[float] = field(default_factory=_lying)
    mesh_resolution_hint: float = 0.01
    mu: float = 1.0


#: The scenario's object: one of the shapes (the first, Cylinder, is what an
#: untagged mapping loads as).
ObjectConfig = Cylinder | Box | Sphere | Capsule | Mesh

#: Shape name (`--object NAME`) -> its class.
SHAPES: dict[str, type] = {cls.__name__.lower(): cls
                           for cls in (Cylinder, Box, Sphere, Capsule, Mesh)}


def shape_name(config) -> str:
    """"cylinder", "box", "sphere", "capsule" or "mesh"."""
    return type(config).__name__.lower()


def shape_tag(config_or_class) -> str:
    """The shape's YAML tag: "!Cylinder", "!Box", ..."""
    cls = config_or_class if isinstance(config_or_class, type) else type(config_or_class)
    return "!" + cls.__name__


def _cm(value: float) -> str:
    return f"{100 * value:.3g}"


def describe(config) -> str:
    """The object in a few words, for reports and figure titles."""
    if isinstance(config, Cylinder):
        return f"cylinder, radius {_cm(config.radius)} cm, length {_cm(config.length)} cm"
    if isinstance(config, Box):
        return "box " + " × ".join(_cm(size) for size in config.size) + " cm"
    if isinstance(config, Sphere):
        return f"sphere, radius {_cm(config.radius)} cm"
    if isinstance(config, Capsule):
        return f"capsule, radius {_cm(config.radius)} cm, length {_cm(config.length)} cm"
    scale = "" if config.scale == 1.0 else f", scale {config.scale:g}"
    return f"mesh {config.url.rsplit('/', 1)[-1]}{scale}"


def _positive(path: str, value) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not (
            math.isfinite(value) and value > 0):
        raise InputError(path, repr(value), "must be a positive number")


def validate_object(config) -> None:
    """Checks what the schema's types cannot: positive sizes, 3-vectors, a
    friction coefficient >= 0. A mesh's file is checked where the world is
    built (`station.object_files.check_object_files`).

    Raises:
        InputError: naming the field (object.radius, object.url, ...).
    """
    sizes = {"size": None} if isinstance(config, Box) else {}
    for name in ("radius", "length", "scale", "mesh_resolution_hint"):
        if hasattr(config, name):
            _positive(f"object.{name}", getattr(config, name))
    for name in ("position", "rpy_deg", *sizes):
        if len(getattr(config, name)) != 3:
            raise InputError(f"object.{name}", repr(getattr(config, name)),
                             "must be 3 numbers")
    for index, size in enumerate(getattr(config, "size", ())):
        _positive(f"object.size[{index}]", size)
    mu = config.mu
    if not isinstance(mu, (int, float)) or not (math.isfinite(mu) and mu >= 0):
        raise InputError("object.mu", repr(mu), "must be a number >= 0")
