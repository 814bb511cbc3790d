"""Drawing a grasp's contacts in Meshcat: sensed contact points and normals,
the net force and moment as arrows, live (`ContactVisualizer`, a LeafSystem
that only publishes) or for one probe (`draw_probe`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatCone, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_wbgrasp.controller.probe import ProbeSnapshot
from drake_wbgrasp.grasp import grasp_math

#: The Meshcat folder (under /drake/) of the live contact drawing.
CONTACTS_PREFIX = "contacts"
#: The Meshcat folder (under /drake/) of `draw_probe`'s drawing.
PROBE_PREFIX = "probe"
#: A sensed normal shorter than this is no contact (the sensor's zeros).
MIN_NORMAL = 0.5
#: Arrows shorter than this are hidden, m.
_MIN_ARROW = 1e-4


@dataclasses.dataclass(frozen=True, kw_only=True)
class ContactStyle:
    """Sizes, scales and colours of the contact drawing.

    Attributes:
        point_radius: radius of a contact's sphere, m.
        normal_length: drawn length of a unit sensed normal, m.
        force_scale: drawn length of the net force per newton, m/N.
        moment_scale: drawn length of the net moment per N·m, m/(N·m).
        shaft_radius: radius of an arrow's shaft, m.

    Colours are (r, g, b, a) in 0..1:
        metric_rgba: contacts among the scenario's metric regions (the
            paper's "all contacts" of Figs. 3 and 4).
        other_rgba: other contacts in touch (proximal and middle phalanges).
        normal_rgba: sensed normals.
        force_rgba: the net force.
        moment_rgba: the net moment.
        displacement_rgba: a probe's displacements (`draw_probe`).
    """

    point_radius: float = 0.003
    normal_length: float = 0.025
    force_scale: float = 0.02
    moment_scale: float = 0.5
    shaft_radius: float = 0.0008
    metric_rgba: tuple = (1.0, 0.85, 0.0, 1.0)
    other_rgba: tuple = (0.6, 0.6, 0.6, 1.0)
    normal_rgba: tuple = (0.1, 0.75, 0.2, 1.0)
    force_rgba: tuple = (0.9, 0.1, 0.1, 1.0)
    moment_rgba: tuple = (0.15, 0.35, 1.0, 1.0)
    displacement_rgba: tuple = (0.0, 0.8, 0.9, 1.0)


# --- Arrows and contacts in Meshcat. -----------------------------------------
#
# An arrow at `path` is three nodes: `path` holds its pose (origin at the
# tail, +z along the arrow), `path/shaft` is scaled along z to the arrow's
# length over a unit cylinder from z = 0 to 1, and `path/head` is a cone
# placed at the tip. A contact at `path` is a node posed at the contact with
# +z along its normal, holding a sphere and a fixed-length normal arrow. Pose,
# scale and visibility are all transforms or properties, so a recording
# replays them (meshcat animations cannot change objects).


def add_arrow(meshcat: Meshcat, path: str, rgba: tuple, shaft_radius: float, *,
               double_head: bool = False, length: float | None = None) -> None:
    """Adds a hidden arrow; with `length` its length is fixed here."""
    rgba = Rgba(*rgba)
    head_length, head_radius = 6 * shaft_radius, 2.5 * shaft_radius
    meshcat.SetObject(f"{path}/shaft/cylinder", Cylinder(shaft_radius, 1.0), rgba)
    meshcat.SetTransform(f"{path}/shaft/cylinder", RigidTransform([0.0, 0.0, 0.5]))
    heads = ("head", "head2") if double_head else ("head",)
    for k, head in enumerate(heads):
        meshcat.SetObject(f"{path}/{head}/cone",
                          MeshcatCone(head_length, head_radius, head_radius), rgba)
        # The cone's apex is its origin and it opens along +z: flipped, the
        # apex is the tip; the second head sits one head length behind.
        meshcat.SetTransform(f"{path}/{head}/cone", RigidTransform(
            RotationMatrix.MakeXRotation(math.pi), [0.0, 0.0, -k * head_length]))
    if length is not None:
        _set_arrow_length(meshcat, path, length, None, double_head)
    meshcat.SetProperty(path, "visible", False)


def _set_arrow_length(meshcat: Meshcat, path: str, length: float, time: float | None,
                      double_head: bool) -> None:
    meshcat.SetProperty(f"{path}/shaft", "scale", [1.0, 1.0, length], time)
    for head in ("head", "head2") if double_head else ("head",):
        meshcat.SetTransform(f"{path}/{head}", RigidTransform([0.0, 0.0, length]), time)


def set_arrow(meshcat: Meshcat, path: str, origin: np.ndarray, vector: np.ndarray,
               time: float | None = None, double_head: bool = False) -> None:
    """Poses and sizes an arrow from `origin` along `vector` (hidden if ~0)."""
    length = float(np.linalg.norm(vector))
    visible = length > _MIN_ARROW
    meshcat.SetProperty(path, "visible", visible, time)
    if not visible:
        return
    R = RotationMatrix.MakeFromOneVector(np.asarray(vector) / length, 2)
    meshcat.SetTransform(path, RigidTransform(R, origin), time)
    _set_arrow_length(meshcat, path, length, time, double_head)


def _add_contact(meshcat: Meshcat, path: str, rgba: tuple, style: ContactStyle) -> None:
    """Adds a hidden contact: a sphere and its normal arrow."""
    meshcat.SetObject(f"{path}/point", Sphere(style.point_radius), Rgba(*rgba))
    add_arrow(meshcat, f"{path}/normal", style.normal_rgba, style.shaft_radius,
               length=style.normal_length)
    meshcat.SetProperty(f"{path}/normal", "visible", True)
    meshcat.SetProperty(path, "visible", False)


def _set_contact(meshcat: Meshcat, path: str, position: np.ndarray | None,
                 normal: np.ndarray | None = None, time: float | None = None) -> None:
    """Shows a contact at `position` along `normal`, or hides it (None)."""
    meshcat.SetProperty(path, "visible", position is not None, time)
    if position is not None:
        R = RotationMatrix.MakeFromOneVector(np.asarray(normal), 2)
        meshcat.SetTransform(path, RigidTransform(R, position), time)


def net_wrench(positions: np.ndarray, normals: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f, m, x̄): net force, net moment about the centroid x̄, and x̄.

    As the logger computes them [paper eqs. 1-2, docs/method.md]; zeros for no
    contact.
    """
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    if len(normals) == 0:
        return np.zeros(3), np.zeros(3), np.zeros(3)
    return (grasp_math.net_force(normals), grasp_math.net_moment(positions, normals),
            grasp_math.contact_centroid(positions))


class ContactVisualizer(LeafSystem):
    """Draws the sensed contacts and their net wrench in Meshcat, live.

    A region counts as in contact as the controller counts it: its force is
    above the light-contact threshold and its sensed normal is non-zero. The
    net force and moment drawn are over the contacts in touch among the
    metric regions (the paper's "all contacts" that Figs. 3 and 4 plot),
    drawn from the contacts' centroid, the moment's reference point.

    Input ports:
        tactile_force: per region contact force magnitude (R values), N.
        tactile_position: per region contact position (3R), world, m.
        tactile_normal: per region unit normal, robot into object (3R).

    No outputs and no state: it only publishes (periodically, at
    initialization, and when forced), so it cannot change the simulation.
    Each publish passes the sim time to Meshcat, so a Meshcat recording
    (Meshcat.StartRecording) replays the drawing with the robot.

    Meshcat paths, under /drake/{prefix}/: {region} (holding point and
    normal) for each tactile region, net_force, net_moment.

    Args:
        meshcat: where to draw.
        region_names: the tactile regions, in the sensor's order.
        metric_regions: the regions whose contacts make the net wrench.
        force_threshold: light-contact force threshold, N.
        period: publish period, s.
        prefix: the Meshcat folder.
        style: sizes and colours.
    """

    def __init__(self, meshcat: Meshcat, *, region_names, metric_regions,
                 force_threshold: float, period: float, prefix: str = CONTACTS_PREFIX,
                 style: ContactStyle = ContactStyle()):
        super().__init__()
        self._meshcat = meshcat
        self._regions = list(region_names)
        metric = set(metric_regions)
        self._is_metric = np.array([name in metric for name in self._regions])
        self._threshold = float(force_threshold)
        self._prefix = prefix
        self._style = style
        n = len(self._regions)
        self._force = self.DeclareVectorInputPort("tactile_force", n)
        self._position = self.DeclareVectorInputPort("tactile_position", 3 * n)
        self._normal = self.DeclareVectorInputPort("tactile_normal", 3 * n)
        self.DeclareInitializationPublishEvent(self._initialize)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _initialize(self, context):
        meshcat, style, prefix = self._meshcat, self._style, self._prefix
        meshcat.Delete(prefix)
        for name, metric in zip(self._regions, self._is_metric, strict=True):
            _add_contact(meshcat, f"{prefix}/{name}",
                         style.metric_rgba if metric else style.other_rgba, style)
        add_arrow(meshcat, f"{prefix}/net_force", style.force_rgba,
                   1.6 * style.shaft_radius)
        add_arrow(meshcat, f"{prefix}/net_moment", style.moment_rgba,
                   1.6 * style.shaft_radius, double_head=True)
        return self._publish(context)

    def _publish(self, context):
        meshcat, style, prefix = self._meshcat, self._style, self._prefix
        time = context.get_time()
        touching = self._force.Eval(context) > self._threshold
        positions = np.zeros((len(self._regions), 3))
        normals = np.zeros((len(self._regions), 3))
        if touching.any():
            # The normal visits the contact surfaces' faces: read it only
            # when something touches.
            positions = self._position.Eval(context).reshape(-1, 3)
            normals = self._normal.Eval(context).reshape(-1, 3)
            touching &= np.linalg.norm(normals, axis=1) > MIN_NORMAL
        for i, name in enumerate(self._regions):
            if touching[i]:
                _set_contact(meshcat, f"{prefix}/{name}", positions[i], normals[i], time)
            else:
                _set_contact(meshcat, f"{prefix}/{name}", None, time=time)
        chosen = touching & self._is_metric
        f, m, centroid = net_wrench(positions[chosen], normals[chosen])
        set_arrow(meshcat, f"{prefix}/net_force", centroid, style.force_scale * f, time)
        set_arrow(meshcat, f"{prefix}/net_moment", centroid, style.moment_scale * m,
                   time, double_head=True)


def draw_probe(meshcat: Meshcat, snapshot: ProbeSnapshot, *, metric_regions=None,
               prefix: str = PROBE_PREFIX, displacement_scale: float = 5.0,
               style: ContactStyle = ContactStyle()) -> None:
    """Draws one probe in Meshcat (not animated): its contacts and normals,
    each region's displacement (cyan, drawn `displacement_scale` times its
    length) and the net force and moment of the metric contacts.

    Args:
        meshcat: where to draw.
        snapshot: the probe.
        metric_regions: regions of the net wrench (all in contact if None).
        prefix: the Meshcat folder (replaced).
        displacement_scale: drawn length per metre of displacement.
        style: sizes and colours.
    """
    meshcat.Delete(prefix)
    metric = set(snapshot.regions if metric_regions is None else metric_regions)
    chosen = [i for i, name in enumerate(snapshot.regions) if name in metric]
    for i, name in enumerate(snapshot.regions):
        path = f"{prefix}/{name}"
        _add_contact(meshcat, path,
                     style.metric_rgba if name in metric else style.other_rgba, style)
        _set_contact(meshcat, path, snapshot.positions[i], snapshot.normals[i])
        add_arrow(meshcat, f"{path}_displacement", style.displacement_rgba,
                   style.shaft_radius)
        set_arrow(meshcat, f"{path}_displacement", snapshot.positions[i],
                   displacement_scale * snapshot.displacements[i])
    f, m, centroid = net_wrench(snapshot.positions[chosen], snapshot.normals[chosen])
    add_arrow(meshcat, f"{prefix}/net_force", style.force_rgba, 1.6 * style.shaft_radius)
    set_arrow(meshcat, f"{prefix}/net_force", centroid, style.force_scale * f)
    add_arrow(meshcat, f"{prefix}/net_moment", style.moment_rgba,
               1.6 * style.shaft_radius, double_head=True)
    set_arrow(meshcat, f"{prefix}/net_moment", centroid, style.moment_scale * m,
               double_head=True)
