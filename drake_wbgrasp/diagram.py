"""The whole-body grasp diagram: plant, scene graph, tactile sensor, grasp
controller, opposition-space sequencer and probe logger, every system named.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_wbgrasp import objects
from drake_wbgrasp.controller import GraspController
from drake_wbgrasp.errors import InputError, one_line
from drake_wbgrasp.experiment_names import EXPERIMENTS
from drake_wbgrasp.hand_model import HandDescription
from drake_wbgrasp.kinematics import ActuatedKinematics, coupling_from_sdf
from drake_wbgrasp.logger import ProbeLogger
from drake_wbgrasp.object_geometry import box_vertices
from drake_wbgrasp.opposition import (
    order_proximal_to_distal,
    region_depths_from_plant,
    validate_opposition_space,
)
from drake_wbgrasp.penetration import ObjectPenetration
from drake_wbgrasp.scenario import Scenario
from drake_wbgrasp.scene import (
    ARM_JOINTS,
    CLOSING_DIRECTION,
    DIGITS,
    HAND_PRESHAPE,
    PALM_BODY,
    PALM_PADS,
    TACTILE_REGIONS,
    Scene,
    add_scene,
)
from drake_wbgrasp.sequencer import OppositionSpaceSequencer
from drake_wbgrasp.tactile import TactileSensor


@dataclasses.dataclass
class GraspDiagram:
    """The built diagram and handles to its parts."""

    diagram: Diagram
    scene: Scene
    kinematics: ActuatedKinematics
    hand: HandDescription
    sensor: TactileSensor
    controller: GraspController
    sequencer: OppositionSpaceSequencer
    logger: ProbeLogger
    preshape: np.ndarray


def describe_hand(scene: Scene, kinematics: ActuatedKinematics) -> HandDescription:
    """The controller's knowledge of the robot, read from the model."""
    from pydrake.multibody.tree import JointIndex

    plant = scene.plant
    inspector = scene.scene_graph.model_inspector()
    names = kinematics.joint_names
    region_body_index = tuple(int(plant.GetBodyByName(scene.region_body[r]).index())
                              for r in TACTILE_REGIONS)
    palm = plant.GetBodyByName(PALM_BODY)
    pad_points, pad_faces = [], []
    for pad in PALM_PADS:
        geometry = scene.region_geometry[pad]
        if scene.region_body[pad] != PALM_BODY:
            raise ValueError(f"tactile region {pad!r}: must be on body {PALM_BODY!r}")
        X_BG = inspector.GetPoseInFrame(geometry)
        hx, hy, hz = np.asarray(inspector.GetShape(geometry).size()) / 2
        pad_points.append(X_BG.multiply(np.array([0.0, 0.0, hz])))
        pad_faces.append(X_BG.multiply(np.array(
            [[sx * hx, sy * hy, hz] for sx in (-1, 1) for sy in (-1, 1)]).T).T)
    corners = []
    for region in TACTILE_REGIONS:
        geometry = scene.region_geometry[region]
        shape = inspector.GetShape(geometry)
        half = np.asarray(shape.size()) / 2 if hasattr(shape, "size") else np.zeros(3)
        corners.append(inspector.GetPoseInFrame(geometry).multiply(box_vertices(half).T).T)
    mask = np.zeros((len(names), len(TACTILE_REGIONS)), dtype=bool)
    for j, joint in enumerate(kinematics.actuated_joints):
        affected = {int(b) for b in plant.GetBodiesKinematicallyAffectedBy(
            [JointIndex(int(joint.index()))])}
        for r, body_index in enumerate(region_body_index):
            mask[j, r] = body_index in affected
    return HandDescription(
        region_names=TACTILE_REGIONS,
        region_body_index=region_body_index,
        palm_body_index=int(palm.index()),
        palm_pads=(TACTILE_REGIONS.index(PALM_PADS[0]), TACTILE_REGIONS.index(PALM_PADS[1])),
        palm_pad_points=np.array(pad_points),
        palm_pad_faces=np.array(pad_faces),
        palm_grasp_pose=_palm_grasp_pose(plant),
        arm_mask=np.array([n in ARM_JOINTS for n in names]),
        closing_direction=np.array([CLOSING_DIRECTION.get(n, 0.0) for n in names]),
        joint_region_mask=mask,
        region_corners=tuple(corners),
        digits=tuple((tuple(names.index(j) for j in joints), TACTILE_REGIONS.index(tip))
                     for joints, tip in DIGITS.values()),
    )


def _palm_grasp_pose(plant) -> np.ndarray:
    """X_PG of the model's `palm_grasp` frame (the palm frame if absent)."""
    if not plant.HasFrameNamed("palm_grasp"):
        return np.eye(4)
    return plant.GetFrameByName("palm_grasp").GetFixedPoseInBodyFrame().GetAsMatrix4()


def validate_regions(scenario: Scenario) -> None:
    """Checks the opposition spaces and metric regions against the robot's
    tactile regions (scene.TACTILE_REGIONS).

    Raises:
        InputError: a ValueError naming the first bad field, its value and
            what is allowed.
    """
    known = set(TACTILE_REGIONS)
    a_region = "a tactile region, one of " + ", ".join(TACTILE_REGIONS)
    for i, space in enumerate(scenario.opposition_spaces):
        field = f"opposition_spaces[{i}]"
        count = len(space.virtual_fingers)
        if count < 2:
            raise InputError(f"{field}.virtual_fingers",
                             f"{count} virtual finger{'' if count == 1 else 's'} "
                             f"in {space.name!r}",
                             "at least 2 (an opposition space needs two sides)")
        for j, finger in enumerate(space.virtual_fingers):
            for region in finger.regions:
                if region not in known:
                    raise InputError(f"{field}.virtual_fingers[{j}].regions", region,
                                     a_region)
        try:
            validate_opposition_space(space, known)
        except ValueError as error:
            raise InputError(field, None, one_line(error)) from None
    for region in scenario.metric_regions:
        if region not in known:
            raise InputError("metric_regions", region, a_region)


def experiment_schedule(scenario: Scenario, experiment: str,
                        region_depth: dict[str, float] | None = None,
                        ) -> tuple[list[int], list[int] | None]:
    """(stages, stage_ends) of an experiment's schedule.

    The paper's three use a fixed schedule [paper 5.3]; "convergence" runs
    every scenario space ordered proximal to distal from the kinematic tree
    (`region_depth`, paper 4.3), handing over when the active one converges.
    """
    index = {space.name: i for i, space in enumerate(scenario.opposition_spaces)}
    needs = {"palmar": ("palmar",), "thumb-fingers": ("thumb_fingers",),
             "proximal-distal": ("palmar", "thumb_fingers")}.get(experiment, ())
    for required in needs:
        if required not in index:
            raise ValueError(
                f"opposition_spaces: no space named {required!r}: experiment "
                f"{experiment!r} needs {' and '.join(repr(n) for n in needs)}")
    if experiment == "palmar":
        return [index["palmar"]], []
    if experiment == "thumb-fingers":
        return [index["thumb_fingers"]], []
    if experiment == "proximal-distal":
        return [index["palmar"], index["thumb_fingers"]], [scenario.experiment.switch_probe]
    if experiment == "convergence":
        # Beyond the paper's fixed switch: paper section 4.3's own rule.
        if region_depth is None:
            return list(range(len(scenario.opposition_spaces))), None
        stages = order_proximal_to_distal(scenario.opposition_spaces, region_depth)
        return [index[space.name] for stage in stages for space in stage], None
    raise ValueError(
        f"experiment: {experiment!r}: must be one of {', '.join(EXPERIMENTS)}, convergence")


def build_grasp_diagram(scenario: Scenario, experiment: str = "proximal-distal",
                        *, meshcat=None, log_commands: bool = False) -> GraspDiagram:
    """Builds the named diagram for one experiment's schedule.

    Args:
        scenario: the run's scenario.
        experiment: one of EXPERIMENTS (or "convergence").
        meshcat: if given, a MeshcatVisualizer is added for it.
        log_commands: if True, a VectorLogSink named "command_log" records
            the controller's desired state at every plant step (for replaying
            the same commands open loop).

    Raises:
        ValueError: a bad experiment name, model, opposition space or metric
            region.
    """
    validate_regions(scenario)
    experiment_schedule(scenario, experiment)  # rejects a bad name before building
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario)
    plant = scene.plant
    stages, stage_ends = experiment_schedule(
        scenario, experiment,
        region_depths_from_plant(plant, scene.region_body, scene.robot))
    with open(scene.model_path) as model:
        coupling = coupling_from_sdf(model.read())
    kinematics = ActuatedKinematics(plant, scene.robot, coupling)
    hand = describe_hand(scene, kinematics)
    config = controller_config(scenario)

    sensor = builder.AddNamedSystem("tactile_sensor", TactileSensor(
        TACTILE_REGIONS, scene.region_geometry, scene.robot_geometries))
    builder.Connect(plant.get_contact_results_output_port(),
                    sensor.GetInputPort("contact_results"))

    preshape = np.where(hand.closing_direction > 0, kinematics.lower,
                        np.where(hand.closing_direction < 0, kinematics.upper, 0.0))
    for name, value in HAND_PRESHAPE.items():
        preshape[kinematics.joint_names.index(name)] = value
    controller = builder.AddNamedSystem("grasp_controller", GraspController(
        kinematics=kinematics, hand=hand, spaces=scenario.opposition_spaces,
        config=config, probes=scenario.experiment.probes, initial_command=preshape))
    builder.Connect(plant.get_state_output_port(scene.robot),
                    controller.GetInputPort("robot_state"))
    for port in ("force", "position", "normal"):
        builder.Connect(sensor.GetOutputPort(port),
                        controller.GetInputPort(f"tactile_{port}"))
    builder.Connect(controller.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(scene.robot))

    sequencer = builder.AddNamedSystem("sequencer", OppositionSpaceSequencer(
        stages=stages, stage_ends=stage_ends, period=config.period))
    builder.Connect(controller.GetOutputPort("probes_done"),
                    sequencer.GetInputPort("probes_done"))
    builder.Connect(controller.GetOutputPort("space_error"),
                    sequencer.GetInputPort("space_error"))
    builder.Connect(sequencer.GetOutputPort("active_space"),
                    controller.GetInputPort("active_space"))

    logger = _add_logger(builder, scenario, scene, controller, sensor)
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        MeshcatVisualizer.AddToBuilder(builder, scene.scene_graph, meshcat)
    if log_commands:
        from pydrake.systems.primitives import LogVectorOutput

        command_log = LogVectorOutput(controller.GetOutputPort("desired_state"), builder,
                                      scenario.plant_config.time_step)
        command_log.set_name("command_log")

    _export_ports(builder, plant, scene, sensor, controller, sequencer)
    diagram = builder.Build()
    diagram.set_name(f"wbgrasp_{experiment}")
    return GraspDiagram(diagram=diagram, scene=scene, kinematics=kinematics, hand=hand,
                        sensor=sensor, controller=controller, sequencer=sequencer,
                        logger=logger, preshape=preshape)


def controller_config(scenario: Scenario):
    """The controller's parameters for the scenario's object: a non-convex
    object (a mesh whose volume is short of its hull's, `objects.is_convex`)
    runs with `assume_convex` off, whatever the scenario says; otherwise
    `scenario.controller` as it is. The controller still knows the object only
    by touch: this is the experimenter telling it which rule is safe."""
    config = scenario.controller
    if config.assume_convex and not objects.is_convex(scenario.object):
        return dataclasses.replace(config, assume_convex=False)
    return config


def _add_logger(builder, scenario: Scenario, scene: Scene, controller, sensor) -> ProbeLogger:
    """The probe logger, watching the robot's joint limits and the scene's
    penetration, fed by the controller's probes."""
    plant = scene.plant
    robot_limits = tuple(plant.GetPositionsFromArray(scene.robot, limits) for limits in
                         (plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()))
    logger = builder.AddNamedSystem("probe_logger", ProbeLogger(
        spaces=scenario.opposition_spaces, period=scenario.controller.period,
        metric_regions=scenario.metric_regions, position_limits=robot_limits,
        penetration=ObjectPenetration(scene.object_geometry, scenario.object)))
    builder.Connect(plant.get_state_output_port(scene.robot), logger.GetInputPort("robot_state"))
    builder.Connect(controller.GetOutputPort("last_probe"), logger.GetInputPort("last_probe"))
    builder.Connect(controller.GetOutputPort("probes_done"), logger.GetInputPort("probes_done"))
    builder.Connect(scene.scene_graph.get_query_output_port(),
                    logger.GetInputPort("query_object"))
    builder.Connect(sensor.GetOutputPort("untracked_contacts"),
                    logger.GetInputPort("untracked_contacts"))
    return logger


def _export_ports(builder, plant, scene: Scene, sensor, controller, sequencer) -> None:
    """The diagram's output ports, with stable names."""
    for port in ("in_contact", "force", "position", "normal"):
        builder.ExportOutput(sensor.GetOutputPort(port), f"tactile_{port}")
    builder.ExportOutput(controller.GetOutputPort("desired_state"), "desired_state")
    builder.ExportOutput(controller.GetOutputPort("mode"), "controller_mode")
    builder.ExportOutput(sequencer.GetOutputPort("active_space"), "active_space")
    builder.ExportOutput(plant.get_state_output_port(scene.robot), "robot_state")
