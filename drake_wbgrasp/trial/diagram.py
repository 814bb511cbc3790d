"""The whole-body grasp diagram: a station (the world), the grasp controller,
the opposition-space sequencer and the probe logger, every system named.

The station comes from a factory (`station.worlds.station_factory` of the
scenario's world by default) and is connected by its exported port names
alone (`station.interface.STATION_INPUTS`, `STATION_OUTPUTS`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_wbgrasp.controller.grasp_controller import GraspController
from drake_wbgrasp.controller.hand_model import HandDescription
from drake_wbgrasp.controller.kinematic_controller import KinematicGraspController
from drake_wbgrasp.controller.robot_description import describe_hand, describe_sides
from drake_wbgrasp.controller.sequencer import OppositionSpaceSequencer
from drake_wbgrasp.grasp.opposition import (
    order_proximal_to_distal,
    region_depths_from_plant,
    validate_opposition_space,
)
from drake_wbgrasp.grasp.stages import SpaceStage
from drake_wbgrasp.scenario.errors import InputError, one_line
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schedules import check_stage_count, stage_ends
from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.interface import Station, StationFactory
from drake_wbgrasp.station.kinematics import ActuatedKinematics, coupling_from_sdf
from drake_wbgrasp.station.object_files import is_convex
from drake_wbgrasp.station.penetration import ObjectPenetration
from drake_wbgrasp.station.robots import robot_spec, scene_spec
from drake_wbgrasp.station.scene import Scene
from drake_wbgrasp.station.worlds import station_factory as world_station_factory
from drake_wbgrasp.trial.logger import ProbeLogger


@dataclasses.dataclass
class GraspDiagram:
    """The built diagram and handles to its parts."""

    diagram: Diagram
    station: Station
    kinematics: ActuatedKinematics
    hand: HandDescription
    controller: GraspController | KinematicGraspController
    sequencer: OppositionSpaceSequencer
    logger: ProbeLogger
    preshape: np.ndarray
    #: What the sequencer's indices name: the scenario's opposition spaces
    #: (the paper's experiments) or a schedule's stages (`SpaceStage` where
    #: a stage has several spaces).
    spaces: list = dataclasses.field(default_factory=list)
    #: One view of `hand` per hand of the robot (`describe_sides`).
    sides: tuple = ()

    @property
    def scene(self) -> Scene:
        """The station's scene (its plant and scene graph)."""
        return self.station.scene

    @property
    def sensor(self):
        """The station's tactile sensor."""
        return self.station.sensor


def validate_regions(scenario: Scenario) -> None:
    """Checks the opposition spaces and metric regions against the robot's
    tactile regions (the scenario's robot's: `station.robots`).

    Raises:
        InputError: a ValueError naming the first bad field, its value and
            what is allowed.
    """
    regions = robot_spec(scenario.robot).tactile_regions
    known = set(regions)
    a_region = "a tactile region, one of " + ", ".join(regions)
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
    own = [k for k, s in enumerate(scenario.schedules) if s.name == experiment]
    if own:
        return _own_schedule(scenario, own[0], region_depth)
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
    names = [*EXPERIMENTS, "convergence", *(s.name for s in scenario.schedules)]
    raise ValueError(f"experiment: {experiment!r}: must be one of {', '.join(names)}")


def _own_schedule(scenario: Scenario, k: int, region_depth) -> tuple[list[int], list[int]]:
    """(stages, stage_ends) of the scenario's schedule k: its spaces grouped
    into stages and ordered proximal to distal from the kinematic tree
    (`schedule_stages`); each stage index is its place in that order."""
    schedule = scenario.schedules[k]
    if region_depth is None:
        return [0], []
    stages = schedule_stages(scenario, schedule.name, region_depth)
    check_stage_count(k, schedule, len(stages))
    return list(range(len(stages))), stage_ends(schedule, len(stages),
                                                scenario.experiment.probes)


def schedule_stages(scenario: Scenario, experiment: str, region_depth) -> list:
    """The stages of the scenario's schedule `experiment`, proximal first
    [paper 4.3]: each an OppositionSpace, or a `SpaceStage` of the spaces at
    about the same depth."""
    (schedule,) = [s for s in scenario.schedules if s.name == experiment]
    by_name = {space.name: space for space in scenario.opposition_spaces}
    groups = order_proximal_to_distal([by_name[n] for n in schedule.spaces], region_depth)
    return [group[0] if len(group) == 1 else SpaceStage(spaces=tuple(group))
            for group in groups]


def build_grasp_diagram(scenario: Scenario, experiment: str = "proximal-distal",
                        *, station_factory: StationFactory | None = None, meshcat=None,
                        log_commands: bool = False) -> GraspDiagram:
    """Builds the named diagram for one experiment's schedule.

    Args:
        scenario: the run's scenario.
        experiment: one of EXPERIMENTS (or "convergence").
        station_factory: builds the world (default: the factory of the
            scenario's world, `station.worlds.station_factory`).
        meshcat: if given, a MeshcatVisualizer is added for it.
        log_commands: if True, a VectorLogSink named "command_log" records
            the controller's desired state at every plant step (for replaying
            the same commands open loop).

    Raises:
        ValueError: a bad experiment name, world, model, opposition space or
            metric region.
    """
    validate_regions(scenario)
    experiment_schedule(scenario, experiment)  # rejects a bad name before building
    builder = DiagramBuilder()
    factory = station_factory or world_station_factory(scenario.world)
    station = factory(scenario)
    builder.AddSystem(station.diagram)
    scene = station.scene
    plant = scene.plant
    region_depth = region_depths_from_plant(plant, scene.region_body, scene.robot)
    stages, stage_ends = experiment_schedule(scenario, experiment, region_depth)
    spaces = scenario.opposition_spaces
    if any(s.name == experiment for s in scenario.schedules):
        spaces = schedule_stages(scenario, experiment, region_depth)
    with open(scene.model_path) as model:
        coupling = coupling_from_sdf(model.read())
    kinematics = ActuatedKinematics(plant, scene.robot, coupling)
    hand = describe_hand(scene, kinematics)
    sides = describe_sides(scene, kinematics, hand)
    config = controller_config(scenario)

    preshape = np.where(hand.closing_direction > 0, kinematics.lower,
                        np.where(hand.closing_direction < 0, kinematics.upper, 0.0))
    for name, value in scene_spec(scene).preshape.items():
        preshape[kinematics.joint_names.index(name)] = value
    controller = builder.AddNamedSystem("grasp_controller", _controller(
        station, scenario, config, kinematics, hand, preshape, spaces, sides))
    world = station.diagram
    builder.Connect(world.GetOutputPort("robot_state"), controller.GetInputPort("robot_state"))
    for port in ("force", "position", "normal"):
        builder.Connect(world.GetOutputPort(f"tactile_{port}"),
                        controller.GetInputPort(f"tactile_{port}"))
    builder.Connect(controller.GetOutputPort("desired_state"), world.GetInputPort("desired_state"))

    sequencer = builder.AddNamedSystem("sequencer", OppositionSpaceSequencer(
        stages=stages, stage_ends=stage_ends, period=config.period))
    builder.Connect(controller.GetOutputPort("probes_done"),
                    sequencer.GetInputPort("probes_done"))
    builder.Connect(controller.GetOutputPort("space_error"),
                    sequencer.GetInputPort("space_error"))
    builder.Connect(sequencer.GetOutputPort("active_space"),
                    controller.GetInputPort("active_space"))

    logger = _add_logger(builder, scenario, station, controller, spaces)
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        MeshcatVisualizer.AddToBuilder(builder, world.GetOutputPort("query_object"), meshcat)
    if log_commands:
        from pydrake.systems.primitives import LogVectorOutput

        command_log = LogVectorOutput(controller.GetOutputPort("desired_state"), builder,
                                      scenario.plant_config.time_step)
        command_log.set_name("command_log")

    _export_ports(builder, world, controller, sequencer)
    diagram = builder.Build()
    diagram.set_name(f"wbgrasp_{experiment}")
    return GraspDiagram(diagram=diagram, station=station, kinematics=kinematics, hand=hand,
                        controller=controller, sequencer=sequencer, logger=logger,
                        preshape=preshape, spaces=list(spaces), sides=sides)


def _controller(station: Station, scenario: Scenario, config, kinematics, hand, preshape,
                spaces, sides):
    """The world's grasp controller: the hydroelastic world's ticks at
    100 Hz through the plant; a world with a contact oracle (the kinematic
    world) runs one probe per update (`kinematic_controller`). Both have the
    same ports."""
    oracle = getattr(station, "oracle", None)
    if oracle is None:
        return GraspController(kinematics=kinematics, hand=hand,
                               spaces=spaces, config=config,
                               probes=scenario.experiment.probes, initial_command=preshape,
                               sides=sides if len(sides) > 1 else None)
    return KinematicGraspController(
        kinematics=kinematics, hand=hand, spaces=spaces, config=config,
        world=scenario.world, oracle=oracle, probes=scenario.experiment.probes,
        initial_command=preshape, sides=sides if len(sides) > 1 else None)


def controller_config(scenario: Scenario):
    """The controller's parameters for the scenario's object: a non-convex
    object (a mesh whose volume is short of its hull's, `object_files.is_convex`)
    runs with `assume_convex` off, whatever the scenario says; otherwise
    `scenario.controller` as it is. The controller still knows the object only
    by touch: this is the experimenter telling it which rule is safe."""
    config = scenario.controller
    if config.assume_convex and not is_convex(scenario.object):
        return dataclasses.replace(config, assume_convex=False)
    return config


def _add_logger(builder, scenario: Scenario, station: Station, controller,
                spaces) -> ProbeLogger:
    """The probe logger, watching the robot's joint limits and the world's
    penetration, fed by the controller's probes."""
    scene, world = station.scene, station.diagram
    plant = scene.plant
    robot_limits = tuple(plant.GetPositionsFromArray(scene.robot, limits) for limits in
                         (plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()))
    logger = builder.AddNamedSystem("probe_logger", ProbeLogger(
        spaces=spaces, period=scenario.controller.period,
        metric_regions=scenario.metric_regions, position_limits=robot_limits,
        penetration=ObjectPenetration(scene.object_geometry, scenario.object)))
    builder.Connect(world.GetOutputPort("robot_state"), logger.GetInputPort("robot_state"))
    builder.Connect(controller.GetOutputPort("last_probe"), logger.GetInputPort("last_probe"))
    builder.Connect(controller.GetOutputPort("probes_done"), logger.GetInputPort("probes_done"))
    builder.Connect(world.GetOutputPort("query_object"), logger.GetInputPort("query_object"))
    builder.Connect(world.GetOutputPort("untracked_contacts"),
                    logger.GetInputPort("untracked_contacts"))
    return logger


def _export_ports(builder, world: Diagram, controller, sequencer) -> None:
    """The diagram's output ports, with stable names."""
    for port in ("in_contact", "force", "position", "normal"):
        builder.ExportOutput(world.GetOutputPort(f"tactile_{port}"), f"tactile_{port}")
    builder.ExportOutput(controller.GetOutputPort("desired_state"), "desired_state")
    builder.ExportOutput(controller.GetOutputPort("mode"), "controller_mode")
    builder.ExportOutput(sequencer.GetOutputPort("active_space"), "active_space")
    builder.ExportOutput(world.GetOutputPort("robot_state"), "robot_state")


def check_schedules(scenario: Scenario) -> None:
    """Checks the scenario's regions (`validate_regions`) and that each of its
    schedules names one switch probe fewer than the stages the robot's
    kinematic tree makes of its spaces (the robot's model is parsed once).

    Raises:
        InputError: naming the first bad field.
    """
    from pydrake.geometry import SceneGraph
    from pydrake.multibody.plant import ApplyMultibodyPlantConfig, MultibodyPlant

    from drake_wbgrasp.station.robots import scene_kwargs
    from drake_wbgrasp.station.scene import populate_scene

    validate_regions(scenario)
    if not scenario.schedules:
        return
    scene_graph = SceneGraph()
    plant = MultibodyPlant(scenario.plant_config.time_step)
    ApplyMultibodyPlantConfig(scenario.plant_config, plant)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    scene = populate_scene(plant, scene_graph, scenario, **scene_kwargs(scenario))
    depth = region_depths_from_plant(plant, scene.region_body, scene.robot)
    for k, schedule in enumerate(scenario.schedules):
        check_stage_count(k, schedule, len(schedule_stages(scenario, schedule.name, depth)))
