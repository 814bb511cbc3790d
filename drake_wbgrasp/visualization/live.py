"""A trial drawn live in Meshcat, and recorded as a self-contained HTML replay.

The visualizer is kept out of the physics: `build_visualized_diagram` nests
the unchanged grasp diagram of `drake_wbgrasp.trial.diagram` in an outer diagram
and connects the `ContactVisualizer` to the grasp diagram's exported tactile
ports; it only reads them, in publish events, and has no state or outputs.
"""

from __future__ import annotations

import base64
import dataclasses
import pathlib
import re

import numpy as np
from pydrake.geometry import Meshcat, Rgba
from pydrake.systems.framework import DiagramBuilder

from drake_wbgrasp.scenario import objects
from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.object_geometry import object_geometry
from drake_wbgrasp.trial.diagram import GraspDiagram, build_grasp_diagram
from drake_wbgrasp.trial.result import TrialResult
from drake_wbgrasp.trial.runner import TrialRunner
from drake_wbgrasp.visualization.drawing import ContactStyle, ContactVisualizer
from drake_wbgrasp.visualization.inspection import cross_section_basis

#: [ours] Frames per second of a recorded trial. Meshcat files each publish
#: under the frame of its sim time; 32 keeps a 40-probe replay near 12 MB.
RECORDING_FPS = 32.0
#: [ours] Publish period of the contact drawing, s: one publish per recorded
#: frame. Faster publishes would only overwrite each other in a recording and
#: cost wall time (each publish is ~50 Meshcat calls); the controller itself
#: runs at 10 ms.
CONTACT_PUBLISH_PERIOD = 1.0 / RECORDING_FPS
def object_visual_path(scenario: Scenario) -> str:
    """MeshcatVisualizer's path of the object's visual geometry (scene.py:
    model instance "object", a body and a visual named after its shape)."""
    name = objects.shape_name(scenario.object)
    return f"/drake/visualizer/object/{name}/object/{name}_visual"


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
        experiment: one of drake_wbgrasp.trial.diagram.EXPERIMENTS.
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

    def forget_diagrams(self) -> None:
        """Drops the visualized diagrams too."""
        super().forget_diagrams()
        self._visualized = {}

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
    the phalanges), the object, and, updated every CONTACT_PUBLISH_PERIOD
    of sim time, the sensed contact points and normals and the net force
    (red) and net moment (blue, double head) of the metric contacts.

    Args:
        scenario: the run's scenario (probes from scenario.experiment).
        experiment: one of drake_wbgrasp.trial.diagram.EXPERIMENTS.
        trial: the trial index (its random start depends on it alone).
        meshcat: where to draw; a new pydrake.geometry.StartMeshcat() if None.
        record_html: if given, the whole trial is recorded and written there
            as a self-contained HTML replay (opens with no server).

    Returns:
        The TrialResult, the same as TrialRunner.run's.
    """
    runner = VisualizedTrialRunner(scenario, meshcat)
    return runner.run(experiment, trial, record_html=record_html)


def set_object_opacity(meshcat: Meshcat, scenario: Scenario, alpha: float) -> None:
    """Redraws the object see-through (alpha in 0..1), so that the contacts
    and normals on and inside its surface show. The object is welded, so
    only its colour changes; a diagram's initialization redraws it opaque."""
    meshcat.SetObject(object_visual_path(scenario),
                      object_geometry(scenario.object).drake_shape(),
                      Rgba(0.9, 0.4, 0.2, alpha))


def grasp_camera(scenario: Scenario, distance: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """The replay's camera (position, target), world, m: at the top of the
    object, where the hand grasps it, seen from above it and obliquely along
    its axis, on the side the fingers wrap to (`distance` away): the view of
    docs/meshcat.png, so that a replay opens on the hand, not on the arm
    behind the object.

    [ours] The first replay's camera (low, along the axis, from the side
    opposite the fingers) showed the hand small and partly behind the
    cylinder, with the arm filling a third of the view (issue 26)."""
    centre, across, top = cross_section_basis(scenario)
    axis = np.cross(top, across)
    target = centre + 0.5 * object_geometry(scenario.object).length_scale * top
    direction = 0.7 * axis + 0.6 * across + 0.45 * top
    return target + distance * direction / np.linalg.norm(direction), target


def look_at_grasp(meshcat: Meshcat, scenario: Scenario, distance: float = 0.3) -> None:
    """Points Meshcat's camera at the grasp (`grasp_camera`)."""
    meshcat.SetCameraPose(*grasp_camera(scenario, distance))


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

