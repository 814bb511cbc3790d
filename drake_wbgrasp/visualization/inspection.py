"""Reading a grasp from a context, and judging it against the true object,
for the notebooks: the sensed contacts, the controller's last probe, a
trial's start, contacts against the true surface (the true geometry is used
only here, to judge the sensing; the controller never sees it), angles, and
per-probe curves."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform

from drake_wbgrasp.controller.probe import ProbeSnapshot
from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station import object_geometry as geometry
from drake_wbgrasp.station.scene import PALM_BODY, PALM_PADS
from drake_wbgrasp.trial.diagram import GraspDiagram
from drake_wbgrasp.trial.outcome import true_contacts
from drake_wbgrasp.trial.runner import TrialRunner
from drake_wbgrasp.trial.starts import sample_initial_condition
from drake_wbgrasp.visualization.drawing import MIN_NORMAL


def sensed_contacts(grasp: GraspDiagram, context, scenario: Scenario
                    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """region -> (position, normal) of every region the controller would
    count as in contact (force above the threshold, non-zero normal)."""
    sensor_context = grasp.sensor.GetMyContextFromRoot(context)
    force = grasp.sensor.GetOutputPort("force").Eval(sensor_context)
    threshold = scenario.controller.contact_force_threshold
    return {name: reading for name, reading in grasp.sensor.read(sensor_context).items()
            if force[grasp.sensor.region_names.index(name)] > threshold
            and np.linalg.norm(reading[1]) > MIN_NORMAL}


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
    qa, _ = runner.start_configuration(
        grasp, sample_initial_condition(runner.scenario, trial), context)
    grasp.station.set_robot_positions(context, grasp.kinematics.full_positions(qa))
    grasp.diagram.ForcedPublish(context)
    return grasp, context


def object_pose(scenario: Scenario) -> RigidTransform:
    """X_WO of the scenario's object (its axis is O's z)."""
    return geometry.object_pose(scenario.object)


@dataclasses.dataclass(frozen=True)
class SurfaceError:
    """How one sensed contact compares with the true object's surface.

    Attributes:
        region: the tactile region.
        distance_m: the contact position's distance from the surface,
            negative inside the object, m.
        normal_error_deg: angle between the sensed normal and the true
            inward surface normal at the nearest surface point, degrees.
        on_side: False when the contact is nearer a cylinder's end cap than
            its side (True on any other shape).
    """

    region: str
    distance_m: float
    normal_error_deg: float
    on_side: bool


def surface_errors(scenario: Scenario, sensed: dict[str, tuple[np.ndarray, np.ndarray]]
                   ) -> list[SurfaceError]:
    """Compares sensed contacts with the true object's surface: the signed
    distance to its nearest point, and the normal error as trials.csv
    reports it (`normal_errors_deg`: at a box's or a mesh's edge, the angle
    to the cone of its faces' normals).

    Uses the true geometry (scenario.object) to judge the sensing; the
    controller never sees it.
    """
    X_WO = object_pose(scenario)
    X_OW = X_WO.inverse()
    R_WO = X_WO.rotation().matrix()
    shape = geometry.object_geometry(scenario.object)
    cylinder = isinstance(shape, geometry.CylinderGeometry)
    errors = []
    for region, (p_W, n_W) in sensed.items():
        p_O = X_OW.multiply(np.asarray(p_W, dtype=float))
        nearest, inward = (x[0] for x in shape.nearest_surface(p_O[None, :]))
        n_O = R_WO.T @ (np.asarray(n_W, dtype=float) / max(np.linalg.norm(n_W), 1e-12))
        normal_error = float(shape.normal_errors_deg(p_O[None, :], n_O[None, :])[0])
        distance = float(-(p_O - nearest) @ inward)
        on_side = True
        if cylinder:
            r = float(np.hypot(p_O[0], p_O[1]))
            on_side = scenario.object.length / 2 - abs(p_O[2]) > abs(r - scenario.object.radius)
        errors.append(SurfaceError(region=region, distance_m=distance,
                                   normal_error_deg=normal_error,
                                   on_side=on_side))
    return errors


def cross_section_basis(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre, across, up): a view down the object's axis with "up" the
    world's up (without its part along the axis) and across = axis × up."""
    X_WC = object_pose(scenario)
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
    the object seen down its axis, the world's up at the top.

    Each contact is projected along the axis: a dot at its sensed position, a
    green arrow along its sensed normal and a grey arrow along the true
    inward normal there; the black line is the true surface's section through
    the object's centre (a round shape's circle, else traced from its nearest
    surface points).

    Args:
        scenario: gives the object.
        sensed: region -> (position, normal), world frame.
        axes: matplotlib axes to draw in (a new figure if None).
        arrow_length: drawn length of a unit normal, m.

    Returns:
        The axes.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(figsize=(6, 6))
    centre, across, up = cross_section_basis(scenario)
    basis = np.vstack([across, up])  # world -> the view's 2-D coordinates
    outline, radius = _section_outline(scenario, centre, across, up)
    axes.plot(*outline, color="black", linewidth=1.5, label="true surface")
    for k, (region, (p_W, n_W)) in enumerate(sorted(sensed.items())):
        p = basis @ (np.asarray(p_W) - centre)
        n = basis @ np.asarray(n_W)
        true_n = basis @ true_contacts(scenario, np.asarray(p_W)[None, :])[1][0]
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


def _section_outline(scenario: Scenario, centre, across, up, samples: int = 200):
    """((2, samples) the section's outline in the view, its largest radius, m)."""
    shape = geometry.object_geometry(scenario.object)
    angle = np.linspace(0, 2 * np.pi, samples)
    if hasattr(scenario.object, "radius"):
        radius = scenario.object.radius
        return np.vstack([radius * np.cos(angle), radius * np.sin(angle)]), radius
    far = 4.0 * max(shape.top_height(d) for d in np.eye(3))
    ring = centre + far * (np.outer(np.cos(angle), across) + np.outer(np.sin(angle), up))
    points = true_contacts(scenario, ring)[0] - centre
    outline = np.vstack([points @ across, points @ up])
    return outline, float(np.linalg.norm(outline, axis=0).max())


def fingers_across_axis_deg(grasp: GraspDiagram, context, scenario: Scenario) -> float:
    """Angle between the palm's finger direction (its x) and the plane across
    the object's axis, degrees: 0 when the fingers wrap around the
    object, 90 when they lie along it (true geometry, to judge a grasp)."""
    plant = grasp.scene.plant
    # The robot's positions as the station gives them (any world), in a
    # scratch context of its plant.
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, grasp.scene.robot, grasp.station.robot_positions(context))
    # Each pose is held in a variable: a column of a temporary's rotation
    # would outlive the memory it views.
    X_WP = plant.GetFrameByName(PALM_BODY).CalcPoseInWorld(plant_context)
    x_P = np.array(X_WP.rotation().col(0))
    X_WC = object_pose(scenario)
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

