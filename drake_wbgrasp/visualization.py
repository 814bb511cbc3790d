"""Meshcat visualization of a grasp trial, and the helpers the notebooks use.

`run_trial_with_meshcat` runs one trial with Drake's MeshcatVisualizer (the
arm-hand, its tactile regions and the cylinder) and a `ContactVisualizer`
that draws, live, what the controller senses: a sphere at each tactile
region's contact position, an arrow along its sensed normal, and the net
force and net moment of the paper's "all contacts" as arrows. With
`record_html` the whole trial is recorded and written as Meshcat's static
HTML, a self-contained file that replays in a browser with no server.

The visualizer is kept out of the physics: `build_visualized_diagram` nests
the unchanged grasp diagram of `drake_wbgrasp.diagram` in an outer diagram
and connects the `ContactVisualizer` to the grasp diagram's exported tactile
ports; it only reads them, in publish events, and has no state or outputs.

The rest is for the notebooks (`notebooks/`): reading the sensed contacts and
the controller's last probe from a context, comparing sensed contacts with the
true cylinder surface, taking one probe apart step by step
(`explain_probe`), and drawing a probe in Meshcat. The true cylinder geometry
is used only here, to judge the sensing; the controller never sees it.
"""

from __future__ import annotations

import base64
import dataclasses
import math
import pathlib
import re

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatCone, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_wbgrasp import grasp_math
from drake_wbgrasp.diagram import GraspDiagram, build_grasp_diagram
from drake_wbgrasp.opposition import OppositionSpace
from drake_wbgrasp.probe import ProbeSnapshot
from drake_wbgrasp.scenario import ControllerConfig, Scenario
from drake_wbgrasp.scene import PALM_BODY, PALM_PADS
from drake_wbgrasp.trial import TrialResult, TrialRunner, sample_initial_condition

#: The Meshcat folder (under /drake/) of the live contact drawing.
CONTACTS_PREFIX = "contacts"
#: The Meshcat folder (under /drake/) of `draw_probe`'s drawing.
PROBE_PREFIX = "probe"
#: [ours] Frames per second of a recorded trial. Meshcat files each publish
#: under the frame of its sim time; 32 keeps a 40-probe replay near 12 MB.
RECORDING_FPS = 32.0
#: [ours] Publish period of the contact drawing, s: one publish per recorded
#: frame. Faster publishes would only overwrite each other in a recording and
#: cost wall time (each publish is ~50 Meshcat calls); the controller itself
#: runs at 10 ms.
CONTACT_PUBLISH_PERIOD = 1.0 / RECORDING_FPS
#: MeshcatVisualizer's path of the cylinder's visual geometry (scene.py).
CYLINDER_VISUAL_PATH = "/drake/visualizer/object/cylinder/object/cylinder_visual"
#: A sensed normal shorter than this is no contact (the sensor's zeros).
_MIN_NORMAL = 0.5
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


def _add_arrow(meshcat: Meshcat, path: str, rgba: tuple, shaft_radius: float, *,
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


def _set_arrow(meshcat: Meshcat, path: str, origin: np.ndarray, vector: np.ndarray,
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
    _add_arrow(meshcat, f"{path}/normal", style.normal_rgba, style.shaft_radius,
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

    As the logger computes them [paper eqs. 1-2, DESIGN §2.2]; zeros for no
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
        _add_arrow(meshcat, f"{prefix}/net_force", style.force_rgba,
                   1.6 * style.shaft_radius)
        _add_arrow(meshcat, f"{prefix}/net_moment", style.moment_rgba,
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
            touching &= np.linalg.norm(normals, axis=1) > _MIN_NORMAL
        for i, name in enumerate(self._regions):
            if touching[i]:
                _set_contact(meshcat, f"{prefix}/{name}", positions[i], normals[i], time)
            else:
                _set_contact(meshcat, f"{prefix}/{name}", None, time=time)
        chosen = touching & self._is_metric
        f, m, centroid = net_wrench(positions[chosen], normals[chosen])
        _set_arrow(meshcat, f"{prefix}/net_force", centroid, style.force_scale * f, time)
        _set_arrow(meshcat, f"{prefix}/net_moment", centroid, style.moment_scale * m,
                   time, double_head=True)


def add_contact_visualizer(grasp: GraspDiagram, meshcat: Meshcat, scenario: Scenario, *,
                           period: float | None = None,
                           style: ContactStyle = ContactStyle()) -> GraspDiagram:
    """Nests a grasp diagram in a new diagram with a `ContactVisualizer`.

    The grasp diagram is added unchanged (as the subsystem "grasp"); the
    visualizer reads its exported tactile_force, tactile_position and
    tactile_normal ports. Every output port of the grasp diagram is exported
    again under the same name.

    Args:
        grasp: a built grasp diagram (build_grasp_diagram).
        meshcat: where to draw.
        scenario: the scenario it was built from (threshold, metric regions).
        period: publish period, s; default CONTACT_PUBLISH_PERIOD.
        style: sizes and colours.

    Returns:
        A GraspDiagram whose .diagram is the outer diagram; its other handles
        are the grasp diagram's (their contexts are found from the outer root
        context with GetMyContextFromRoot as before).
    """
    builder = DiagramBuilder()
    inner = builder.AddNamedSystem("grasp", grasp.diagram)
    visualizer = builder.AddNamedSystem("contact_visualizer", ContactVisualizer(
        meshcat, region_names=grasp.hand.region_names,
        metric_regions=scenario.metric_regions,
        force_threshold=scenario.controller.contact_force_threshold,
        period=period if period is not None else CONTACT_PUBLISH_PERIOD,
        style=style))
    for port in ("force", "position", "normal"):
        builder.Connect(inner.GetOutputPort(f"tactile_{port}"),
                        visualizer.GetInputPort(f"tactile_{port}"))
    for index in range(inner.num_output_ports()):
        port = inner.get_output_port(index)
        builder.ExportOutput(port, port.get_name())
    diagram = builder.Build()
    diagram.set_name(f"{grasp.diagram.get_name()}_visualized")
    return dataclasses.replace(grasp, diagram=diagram)


def build_visualized_diagram(scenario: Scenario, experiment: str, meshcat: Meshcat, *,
                             period: float | None = None,
                             style: ContactStyle = ContactStyle()) -> GraspDiagram:
    """The grasp diagram with a MeshcatVisualizer and a ContactVisualizer.

    Args:
        scenario: the run's scenario.
        experiment: one of drake_wbgrasp.diagram.EXPERIMENTS.
        meshcat: where to draw.
        period: the contact drawing's publish period, s; default
            CONTACT_PUBLISH_PERIOD.
        style: sizes and colours of the contact drawing.
    """
    grasp = build_grasp_diagram(scenario, experiment, meshcat=meshcat)
    return add_contact_visualizer(grasp, meshcat, scenario, period=period, style=style)


def write_static_html(meshcat: Meshcat, path: pathlib.Path) -> pathlib.Path:
    """Writes Meshcat's self-contained HTML (scene and any published
    recording) to `path`, creating its folder; returns the path."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml(), encoding="utf-8")
    return path


class VisualizedTrialRunner(TrialRunner):
    """A TrialRunner whose diagrams draw in Meshcat (see module docstring).

    Trials are the same as TrialRunner's: the visualizer only reads ports.
    Making one points the Meshcat camera at the grasp (`look_at_grasp`).

    Args:
        scenario: the run's scenario.
        meshcat: where to draw; a new Meshcat (pydrake.geometry.StartMeshcat)
            if None.
        record_dir: if given, every trial run is recorded to
            {record_dir}/{experiment}_trial{trial:03d}.html.
        period: the contact drawing's publish period, s; default
            CONTACT_PUBLISH_PERIOD.
        recording_fps: frames per second of a recording.
        style: sizes and colours of the contact drawing.
    """

    def __init__(self, scenario: Scenario, meshcat: Meshcat | None = None, *,
                 record_dir: pathlib.Path | None = None, period: float | None = None,
                 recording_fps: float = RECORDING_FPS,
                 style: ContactStyle = ContactStyle()):
        super().__init__(scenario)
        if meshcat is None:
            from pydrake.geometry import StartMeshcat

            meshcat = StartMeshcat()
        self.meshcat = meshcat
        self.record_dir = None if record_dir is None else pathlib.Path(record_dir)
        self._period = period
        self._recording_fps = recording_fps
        self._style = style
        self._visualized: dict[str, GraspDiagram] = {}
        look_at_grasp(meshcat, scenario)

    def diagram(self, experiment: str) -> GraspDiagram:
        """The experiment's visualized diagram, built once."""
        if experiment not in self._visualized:
            self._visualized[experiment] = build_visualized_diagram(
                self.scenario, experiment, self.meshcat, period=self._period,
                style=self._style)
        return self._visualized[experiment]

    def final_context(self):
        """The root context where the last trial stopped (None before one)."""
        simulator = getattr(self, "last_simulator", None)
        return None if simulator is None else simulator.get_context()

    def run(self, experiment: str, trial: int, *,
            record_html: pathlib.Path | None = None) -> TrialResult:
        """One trial, drawn live; recorded to `record_html` (or into
        record_dir) if given. Never raises for the trial itself; writing the
        HTML may raise OSError."""
        if record_html is None and self.record_dir is not None:
            record_html = self.record_dir / f"{experiment}_trial{trial:03d}.html"
        # So that a trial failing before its simulator exists leaves none.
        self.last_simulator = None
        if record_html is None:
            result = super().run(experiment, trial)
            self._publish_final(experiment)
            return result
        self.meshcat.DeleteRecording()
        self.meshcat.StartRecording(frames_per_second=self._recording_fps)
        try:
            result = super().run(experiment, trial)
            self._publish_final(experiment)
        finally:
            self.meshcat.StopRecording()
        self.meshcat.PublishRecording()
        write_static_html(self.meshcat, record_html)
        return result

    def _publish_final(self, experiment: str) -> None:
        # The periodic publishes may end up to a period before the trial
        # stops: draw (and record) the state it stopped in.
        context = self.final_context()
        if context is not None:
            self.diagram(experiment).diagram.ForcedPublish(context)


def run_trial_with_meshcat(scenario: Scenario, experiment: str, trial: int, *,
                           meshcat: Meshcat | None = None,
                           record_html: pathlib.Path | None = None) -> TrialResult:
    """Runs one trial drawn live in Meshcat, optionally recorded to HTML.

    Meshcat shows the arm-hand with its tactile regions (the blue pads and
    the phalanges), the cylinder, and, updated every CONTACT_PUBLISH_PERIOD
    of sim time, the sensed contact points and normals and the net force
    (red) and net moment (blue, double head) of the metric contacts.

    Args:
        scenario: the run's scenario (probes from scenario.experiment).
        experiment: one of drake_wbgrasp.diagram.EXPERIMENTS.
        trial: the trial index (its random start depends on it alone).
        meshcat: where to draw; a new pydrake.geometry.StartMeshcat() if None.
        record_html: if given, the whole trial is recorded and written there
            as a self-contained HTML replay (opens with no server).

    Returns:
        The TrialResult, the same as TrialRunner.run's.
    """
    runner = VisualizedTrialRunner(scenario, meshcat)
    return runner.run(experiment, trial, record_html=record_html)


def set_cylinder_opacity(meshcat: Meshcat, scenario: Scenario, alpha: float) -> None:
    """Redraws the cylinder see-through (alpha in 0..1), so that the contacts
    and normals on and inside its surface show. The cylinder is welded, so
    only its colour changes; a diagram's initialization redraws it opaque."""
    c = scenario.cylinder
    meshcat.SetObject(CYLINDER_VISUAL_PATH, Cylinder(c.radius, c.length),
                      Rgba(0.9, 0.4, 0.2, alpha))


def look_at_grasp(meshcat: Meshcat, scenario: Scenario, distance: float = 0.35) -> None:
    """Points Meshcat's camera at the top of the cylinder, where the hand
    grasps it, from obliquely along its axis (`distance` away, m)."""
    centre, across, top = _cross_section_basis(scenario)
    axis = np.cross(top, across)
    target = centre + 0.5 * scenario.cylinder.radius * top
    direction = 0.9 * axis - 0.35 * across + 0.1 * top
    meshcat.SetCameraPose(target + distance * direction / np.linalg.norm(direction), target)


def html_commands(html: str) -> list[bytes]:
    """The scene commands embedded in a static HTML export, each as msgpack
    bytes (the export carries each as base64 data that the page decodes)."""
    return [base64.b64decode(blob) for blob in
            re.findall(r"octet-binary;base64,([A-Za-z0-9+/=]+)", html)]


def html_scene_paths(html: str) -> set[str]:
    """The Meshcat paths named in a static HTML export's embedded commands
    (for tests, and for checking a replay without a browser)."""
    paths = set()
    for command in html_commands(html):
        paths.update(match.decode() for match in re.findall(rb"/drake/[\w/<>]+", command))
    return paths


# --- Reading a context (for notebooks). -----------------------------------------


def sensed_contacts(grasp: GraspDiagram, context, scenario: Scenario
                    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """region -> (position, normal) of every region the controller would
    count as in contact (force above the threshold, non-zero normal)."""
    sensor_context = grasp.sensor.GetMyContextFromRoot(context)
    force = grasp.sensor.GetOutputPort("force").Eval(sensor_context)
    threshold = scenario.controller.contact_force_threshold
    return {name: reading for name, reading in grasp.sensor.read(sensor_context).items()
            if force[grasp.sensor.region_names.index(name)] > threshold
            and np.linalg.norm(reading[1]) > _MIN_NORMAL}


def last_probe(grasp: GraspDiagram, context) -> ProbeSnapshot | None:
    """The controller's last ProbeSnapshot in a context (None before one)."""
    controller_context = grasp.controller.GetMyContextFromRoot(context)
    return grasp.controller.GetOutputPort("last_probe").Eval(controller_context)


def show_start(runner: TrialRunner, experiment: str, trial: int):
    """Puts a trial's diagram in its start configuration and publishes it.

    Returns:
        (grasp, context): the diagram and a context at the start (the same
        set-up as TrialRunner's, without simulating).
    """
    grasp = runner.diagram(experiment)
    context = grasp.diagram.CreateDefaultContext()
    qa = runner.initial_configuration(
        grasp, sample_initial_condition(runner.scenario, trial), context)
    plant_context = grasp.scene.plant.GetMyMutableContextFromRoot(context)
    grasp.scene.plant.SetPositions(plant_context, grasp.scene.robot,
                                   grasp.kinematics.full_positions(qa))
    grasp.diagram.ForcedPublish(context)
    return grasp, context


def cylinder_pose(scenario: Scenario) -> RigidTransform:
    """X_WC of the scenario's cylinder (its axis is C's z)."""
    c = scenario.cylinder
    return RigidTransform(RollPitchYaw(np.radians(c.rpy_deg)), c.position)


@dataclasses.dataclass(frozen=True)
class SurfaceError:
    """How one sensed contact compares with the true cylinder surface.

    Attributes:
        region: the tactile region.
        distance_m: the contact position's distance from the surface,
            negative inside the cylinder, m.
        normal_error_deg: angle between the sensed normal and the true
            inward surface normal at the nearest surface point, degrees.
        on_side: False when the contact is nearer an end cap than the side.
    """

    region: str
    distance_m: float
    normal_error_deg: float
    on_side: bool


def surface_errors(scenario: Scenario, sensed: dict[str, tuple[np.ndarray, np.ndarray]]
                   ) -> list[SurfaceError]:
    """Compares sensed contacts with the true cylinder side surface.

    Uses the true geometry (scenario.cylinder) to judge the sensing; the
    controller never sees it.
    """
    X_WC = cylinder_pose(scenario)
    X_CW = X_WC.inverse()
    R_WC = X_WC.rotation()
    radius, half = scenario.cylinder.radius, scenario.cylinder.length / 2
    errors = []
    for region, (p_W, n_W) in sensed.items():
        p_C = X_CW.multiply(p_W)
        radial = np.array([p_C[0], p_C[1], 0.0])
        r = float(np.linalg.norm(radial))
        inward_W = R_WC.multiply(-radial / r) if r > 0 else np.zeros(3)
        cosine = float(np.clip(inward_W @ n_W / max(np.linalg.norm(n_W), 1e-12), -1, 1))
        errors.append(SurfaceError(
            region=region, distance_m=r - radius,
            normal_error_deg=math.degrees(math.acos(cosine)),
            on_side=half - abs(p_C[2]) > abs(r - radius)))
    return errors


def _cross_section_basis(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre, across, up): a view down the cylinder's axis with "up" the
    world's up (without its part along the axis) and across = axis × up."""
    X_WC = cylinder_pose(scenario)
    axis = np.array(X_WC.rotation().col(2))
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    if np.linalg.norm(up) < 1e-6:  # a vertical axis: any horizontal "up"
        up = np.array([1.0, 0.0, 0.0])
    up /= np.linalg.norm(up)
    return X_WC.translation(), np.cross(axis, up), up


def probe_contacts(snapshot: ProbeSnapshot) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """region -> (position, normal) of a probe's sensed contacts."""
    return {name: (snapshot.positions[i], snapshot.normals[i])
            for i, name in enumerate(snapshot.regions)}


def plot_sensed_vs_true(scenario: Scenario, sensed: dict[str, tuple[np.ndarray, np.ndarray]],
                        axes=None, arrow_length: float = 0.015):
    """Plots sensed contacts against the true surface, in a cross-section of
    the cylinder seen down its axis, the world's up at the top.

    Each contact is projected along the axis: a dot at its sensed position, a
    green arrow along its sensed normal and a grey arrow along the true
    inward normal there; the black circle is the true surface.

    Args:
        scenario: gives the cylinder.
        sensed: region -> (position, normal), world frame.
        axes: matplotlib axes to draw in (a new figure if None).
        arrow_length: drawn length of a unit normal, m.

    Returns:
        The axes.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(figsize=(6, 6))
    radius = scenario.cylinder.radius
    centre, across, up = _cross_section_basis(scenario)
    basis = np.vstack([across, up])  # world -> the view's 2-D coordinates
    angle = np.linspace(0, 2 * np.pi, 200)
    axes.plot(radius * np.cos(angle), radius * np.sin(angle), color="black",
              linewidth=1.5, label="true surface")
    for k, (region, (p_W, n_W)) in enumerate(sorted(sensed.items())):
        p = basis @ (np.asarray(p_W) - centre)
        n = basis @ np.asarray(n_W)
        r = float(np.linalg.norm(p))
        true_n = -p / r if r > 0 else np.zeros(2)
        axes.plot(*p, "o", color="tab:orange", markersize=4)
        axes.annotate(region, p, fontsize=7, xytext=(4, 4), textcoords="offset points")
        axes.arrow(*p, *(arrow_length * true_n), color="0.55", width=0.0003,
                   head_width=0.0015, length_includes_head=True,
                   label="true normal" if k == 0 else None)
        axes.arrow(*p, *(arrow_length * n), color="tab:green", width=0.0003,
                   head_width=0.0015, length_includes_head=True,
                   label="sensed normal" if k == 0 else None)
    axes.set_aspect("equal")
    limit = 1.8 * radius
    axes.set_xlim(-limit, limit)
    axes.set_ylim(-limit, limit)
    axes.set_xlabel("across the axis, m")
    axes.set_ylabel("up, m")
    axes.set_title("sensed contacts vs the true surface (down the axis)")
    axes.legend(fontsize=8, loc="lower right")
    return axes


def fingers_across_axis_deg(grasp: GraspDiagram, context, scenario: Scenario) -> float:
    """Angle between the palm's finger direction (its x) and the plane across
    the cylinder's axis, degrees: 0 when the fingers wrap around the
    cylinder, 90 when they lie along it (true geometry, to judge a grasp)."""
    plant = grasp.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    # Each pose is held in a variable: a column of a temporary's rotation
    # would outlive the memory it views.
    X_WP = plant.GetFrameByName(PALM_BODY).CalcPoseInWorld(plant_context)
    x_P = np.array(X_WP.rotation().col(0))
    X_WC = cylinder_pose(scenario)
    axis = np.array(X_WC.rotation().col(2))
    return math.degrees(math.asin(float(np.clip(abs(x_P @ axis), 0.0, 1.0))))


def opposition_angle_deg(net_force_of_two: float) -> float:
    """Angle between two unit normals whose sum has norm `net_force_of_two`,
    degrees (180 when they oppose exactly): |n1 + n2| = 2 cos(θ/2)."""
    return math.degrees(2 * math.acos(float(np.clip(net_force_of_two / 2, -1.0, 1.0))))


def palm_pads_angle_deg(row: dict) -> float:
    """The angle between the two palm pads' sensed normals at a palmar probe,
    degrees, from its logged row (the palmar space's net force is that of the
    two pad normals); NaN unless the row is palmar with both pads in touch."""
    touching = set(row["contacts"].split(";"))
    if row["opposition_space"] != "palmar" or not set(PALM_PADS) <= touching:
        return math.nan
    return opposition_angle_deg(row["space_net_force"])


def plot_probe_curves(results: dict, *, switch_probe: int | None = None,
                      fields=("net_force", "net_moment"), axes=None):
    """Plots per-probe values of several trials side by side.

    Args:
        results: label -> TrialResult (e.g. one per experiment, same start).
        switch_probe: if given, a dotted line after this probe.
        fields: probe-row keys to plot, one panel each (see logger.probe_row).
        axes: a sequence of matplotlib axes, one per field (new if None).

    Returns:
        The axes.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(1, len(fields), figsize=(5.5 * len(fields), 3.8),
                               squeeze=False)
        axes = axes[0]
    labels = {"net_force": "net force, N", "net_moment": "net moment, N·m",
              "space_net_force": "active space's net force, N",
              "space_net_moment": "active space's net moment, N·m",
              "error": "active space's error ε_f + ε_m"}
    for ax, field in zip(axes, fields, strict=True):
        for label, result in results.items():
            rows = result.probes
            ax.plot([row["probe"] for row in rows], [row[field] for row in rows],
                    marker="o", markersize=3, label=f"{label} ({result.status})")
        if switch_probe is not None:
            ax.axvline(switch_probe + 0.5, color="0.4", linestyle=":", linewidth=1)
        ax.set_xlabel("probe")
        ax.set_ylabel(labels.get(field, field))
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8)
    return axes


# --- One probe, step by step. ----------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ProbeBreakdown:
    """Every intermediate quantity of one probe's displacement law.

    k is the number of virtual fingers with a member in contact.

    Attributes:
        space: the active opposition space's name.
        finger_names: (k,) the VFs in contact, in the space's order.
        finger_members: (k,) the member regions in contact of each VF.
        positions: (k, 3) x_VF (eq. 5), m.
        normals: (k, 3) n_VF (eq. 6).
        net_force: f = Σ n_VF.
        net_moment: m = Σ (x_VF − x̄) × n_VF.
        force_error: ε_f = fᵀf (eq. 1).
        moment_error: ε_m = mᵀm (eq. 2).
        force_jacobian: J_f (3, 3k).
        moment_jacobian: J_m (3, 3k).
        force_gradient: (k, 3) J_fᵀ f, the force term.
        moment_gradient: (k, 3) J_mᵀ m, before projection.
        nullspace: N_f = I − J_f^# J_f (3k, 3k).
        projected_moment_gradient: (k, 3) N_f J_mᵀ m.
        gradient: (k, 3) the combined gradient (eq. 3 as DESIGN §2.3 reads it).
        force_change_of_moment_step: J_f N_f J_mᵀ m, ≈ 0: the moment step does
            not change f to first order.
        displacements: (k, 3) δx of each VF, tangent and capped, m.
        region_displacements: region -> δx, every member executes its VF's
            displacement [paper §4.1].
    """

    space: str
    finger_names: tuple[str, ...]
    finger_members: tuple[tuple[str, ...], ...]
    positions: np.ndarray
    normals: np.ndarray
    net_force: np.ndarray
    net_moment: np.ndarray
    force_error: float
    moment_error: float
    force_jacobian: np.ndarray
    moment_jacobian: np.ndarray
    force_gradient: np.ndarray
    moment_gradient: np.ndarray
    nullspace: np.ndarray
    projected_moment_gradient: np.ndarray
    gradient: np.ndarray
    force_change_of_moment_step: np.ndarray
    displacements: np.ndarray
    region_displacements: dict


def explain_probe(snapshot: ProbeSnapshot, space: OppositionSpace,
                  config: ControllerConfig) -> ProbeBreakdown:
    """Takes one probe's displacement apart, with grasp_math's functions.

    Recomputes what the controller computed at the probe from the probe's
    sensed contacts: the virtual fingers, f, m, the errors, both gradients,
    the nullspace projection and the displacements (which equal the
    snapshot's, for the space's regions).

    Args:
        snapshot: the probe (e.g. `last_probe(grasp, context)`).
        space: the opposition space active at the probe.
        config: the controller's parameters (step size, cap, R).
    """
    sensed = {name: (snapshot.positions[i], snapshot.normals[i])
              for i, name in enumerate(snapshot.regions)}
    names, members, positions, normals = [], [], [], []
    for finger in space.virtual_fingers:
        touching = tuple(region for region in finger.regions if region in sensed)
        if not touching:
            continue
        x_vf, n_vf = grasp_math.virtual_finger(
            np.array([sensed[r][0] for r in touching]),
            np.array([sensed[r][1] for r in touching]))
        names.append(finger.name)
        members.append(touching)
        positions.append(x_vf)
        normals.append(n_vf)
    k = len(names)
    positions = np.array(positions).reshape(k, 3)
    normals = np.array(normals).reshape(k, 3)
    R = config.assumed_radius
    f = grasp_math.net_force(normals)
    m = grasp_math.net_moment(positions, normals)
    J_f = grasp_math.force_jacobian(normals, R)
    J_m = grasp_math.moment_jacobian(positions, normals)
    N_f = grasp_math.force_nullspace_projector(normals, R)
    force_gradient = (J_f.T @ f).reshape(k, 3)
    moment_gradient = (J_m.T @ m).reshape(k, 3)
    projected = (N_f @ moment_gradient.reshape(-1)).reshape(k, 3)
    displacements = grasp_math.contact_displacements(
        positions, normals, step_size=config.step_size, max_step=config.max_step,
        assumed_radius=R)
    return ProbeBreakdown(
        space=space.name, finger_names=tuple(names), finger_members=tuple(members),
        positions=positions, normals=normals, net_force=f, net_moment=m,
        force_error=float(f @ f), moment_error=float(m @ m),
        force_jacobian=J_f, moment_jacobian=J_m, force_gradient=force_gradient,
        moment_gradient=moment_gradient, nullspace=N_f,
        projected_moment_gradient=projected,
        gradient=grasp_math.combined_gradient(positions, normals, R),
        force_change_of_moment_step=J_f @ projected.reshape(-1),
        displacements=displacements,
        region_displacements={region: displacements[i] for i, group in enumerate(members)
                              for region in group})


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
        _add_arrow(meshcat, f"{path}_displacement", style.displacement_rgba,
                   style.shaft_radius)
        _set_arrow(meshcat, f"{path}_displacement", snapshot.positions[i],
                   displacement_scale * snapshot.displacements[i])
    f, m, centroid = net_wrench(snapshot.positions[chosen], snapshot.normals[chosen])
    _add_arrow(meshcat, f"{prefix}/net_force", style.force_rgba, 1.6 * style.shaft_radius)
    _set_arrow(meshcat, f"{prefix}/net_force", centroid, style.force_scale * f)
    _add_arrow(meshcat, f"{prefix}/net_moment", style.moment_rgba,
               1.6 * style.shaft_radius, double_head=True)
    _set_arrow(meshcat, f"{prefix}/net_moment", centroid, style.moment_scale * m,
               double_head=True)


__all__ = [
    "ContactStyle", "ContactVisualizer", "ProbeBreakdown", "SurfaceError",
    "VisualizedTrialRunner", "add_contact_visualizer", "build_visualized_diagram",
    "cylinder_pose", "draw_probe", "explain_probe", "fingers_across_axis_deg",
    "html_commands", "html_scene_paths", "last_probe", "look_at_grasp", "net_wrench",
    "opposition_angle_deg", "palm_pads_angle_deg", "plot_probe_curves", "plot_sensed_vs_true",
    "probe_contacts", "run_trial_with_meshcat", "sensed_contacts",
    "set_cylinder_opacity", "show_start", "surface_errors", "write_static_html",
]
