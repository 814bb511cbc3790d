"""The kinematic world: the paper's own setting (section 5: "We simulated the
kinematics of both the Robonaut hand and arm as a single mechanism").

No plant is simulated. The station holds the mechanism's configuration as
its state (the `Mechanism` system), half a controller period after each
controller update takes the configuration the controller commands (the
joints are set, by design, within their limits and couplings, as the
paper's simulation did), and poses the robot's geometry in a SceneGraph
from it (`MultibodyPositionToGeometryPose` over a plant that is a model
only, never stepped). The tactile outputs read signed distances from that
scene graph (`contact_oracle`): a region touches within the contact
distance, with the nearest surface point and the inward normal there, and a
unit force (the method's own model of a contact). The controller that acts
in this world (`controller.kinematic_controller`) uses the station's
`ContactOracle` to find where its guarded motions touch.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject, SceneGraph
from pydrake.multibody.plant import ApplyMultibodyPlantConfig, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from drake_wbgrasp.station.contact_oracle import ContactOracle
from drake_wbgrasp.station.interface import Station
from drake_wbgrasp.station.kinematics import ActuatedKinematics, coupling_from_sdf
from drake_wbgrasp.station.robots import scene_kwargs
from drake_wbgrasp.station.scene import populate_scene
from drake_wbgrasp.station.touch import TouchReader

#: The world's name in reports.
NAME = "kinematic"


class Mechanism(LeafSystem):
    """The hand-arm as a mechanism: its configuration is its state.

    Input ports:
        desired_state: the commanded actuated positions and rates (rad,
            rad/s); only the positions are used.

    Output ports:
        positions: the robot's generalized positions (plant order, coupled
            joints through their couplings), rad.
        robot_state: the positions and zero velocities.

    State (discrete): the generalized positions. Half a period after each
    controller update (offset period / 2) it takes the commanded
    configuration: the controller's update and this one never coincide, so
    the station always shows the configuration the controller last set.
    """

    def __init__(self, kinematics: ActuatedKinematics, period: float):
        super().__init__()
        self._kin = kinematics
        nq = kinematics.plant.num_positions()
        na = kinematics.num_actuated
        self._desired = self.DeclareVectorInputPort("desired_state", 2 * na)
        self._state = self.DeclareDiscreteState(np.zeros(nq))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.5 * period, self._update)
        self.DeclareStateOutputPort("positions", self._state)
        self.DeclareVectorOutputPort(
            "robot_state", 2 * nq,
            lambda c, o: o.SetFromVector(np.concatenate(
                [c.get_discrete_state(self._state).get_value(), np.zeros(nq)])),
            prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state) -> None:
        qa = self._desired.Eval(context)[:self._kin.num_actuated]
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            self._kin.full_positions(qa))

    def set_positions(self, context, q: np.ndarray) -> None:
        """Sets the configuration (generalized positions) in its context."""
        context.get_mutable_discrete_state(self._state).SetFromVector(q)


class KinematicTouch(LeafSystem):
    """The tactile outputs of the kinematic world, from the scene graph.

    Input ports:
        query_object: the scene graph's QueryObject.

    Output ports (as `tactile.TactileSensor`'s): in_contact, force (1 N per
    touching region: the method's unit force), position, normal,
    untracked_contacts.

    `reader` (a `touch.TouchReader` of the station's scene) is set once the
    station's scene is built.
    """

    def __init__(self, region_names):
        super().__init__()
        self.reader = None
        self.region_names = list(region_names)
        n = len(self.region_names)
        self._query = self.DeclareAbstractInputPort("query_object",
                                                    AbstractValue.Make(QueryObject()))
        self.DeclareVectorOutputPort("in_contact", n, lambda c, o: o.SetFromVector(
            self._touch(c).touching.astype(float)))
        self.DeclareVectorOutputPort("force", n, lambda c, o: o.SetFromVector(
            self._touch(c).touching.astype(float)))
        self.DeclareVectorOutputPort("position", 3 * n, lambda c, o: o.SetFromVector(
            self._touch(c).positions.reshape(-1)))
        self.DeclareVectorOutputPort("normal", 3 * n, lambda c, o: o.SetFromVector(
            self._touch(c).normals.reshape(-1)))
        self.DeclareVectorOutputPort("untracked_contacts", 1, lambda c, o: o.SetAtIndex(
            0, float(self._touch(c).untracked)))

    def _touch(self, context):
        return self.reader.touch(self.reader.reading(self._query.Eval(context)))

    def read(self, context) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Helper for tests and notebooks: region -> (position, normal) in contact."""
        touch = self._touch(context)
        return {name: (touch.positions[i].copy(), touch.normals[i].copy())
                for i, name in enumerate(self.region_names) if touch.touching[i]}


@dataclasses.dataclass
class KinematicStation(Station):
    """The kinematic world's station (see the module); `oracle` answers the
    controller's guarded motions."""

    mechanism: Mechanism = None
    oracle: ContactOracle = None

    def set_robot_positions(self, root_context, q: np.ndarray) -> None:
        """Sets the mechanism's configuration in a context of the diagram
        the station was added to (a trial's start)."""
        self.mechanism.set_positions(self.mechanism.GetMyMutableContextFromRoot(root_context), q)

    def set_positions_in(self, station_context, q: np.ndarray) -> None:
        """The same in a context of the station's own diagram."""
        self.mechanism.set_positions(
            self.diagram.GetMutableSubsystemContext(self.mechanism, station_context), q)


def make_kinematic_station(scenario) -> KinematicStation:
    """The kinematic station of `scenario` (its model, object and world).

    Raises:
        ValueError: the model file is missing, does not parse, or lacks a
            tactile region.
    """
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    # A model only, never stepped: the scenario's plant config is applied so
    # that the model parses as on physics (its coupler constraints need SAP).
    plant = MultibodyPlant(scenario.plant_config.time_step)
    ApplyMultibodyPlantConfig(scenario.plant_config, plant)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    scene = populate_scene(plant, scene_graph, scenario, **scene_kwargs(scenario))
    with open(scene.model_path) as model:
        kinematics = ActuatedKinematics(plant, scene.robot, coupling_from_sdf(model.read()))
    mechanism = builder.AddNamedSystem("mechanism", Mechanism(
        kinematics, scenario.controller.period))
    to_pose = builder.AddNamedSystem("geometry_pose", MultibodyPositionToGeometryPose(plant))
    builder.Connect(mechanism.GetOutputPort("positions"), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(
        plant.get_source_id()))
    builder.ExportInput(mechanism.GetInputPort("desired_state"), "desired_state")
    builder.ExportOutput(mechanism.GetOutputPort("robot_state"), "robot_state")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    touch = builder.AddNamedSystem("tactile_sensor", KinematicTouch(scene.spec.tactile_regions))
    builder.Connect(scene_graph.get_query_output_port(), touch.GetInputPort("query_object"))
    for port in ("in_contact", "force", "position", "normal"):
        builder.ExportOutput(touch.GetOutputPort(port), f"tactile_{port}")
    builder.ExportOutput(touch.GetOutputPort("untracked_contacts"), "untracked_contacts")
    diagram = builder.Build()
    diagram.set_name("station")
    station = KinematicStation(diagram=diagram, scene=scene, world=NAME, mechanism=mechanism)
    station.oracle = ContactOracle(scenario)
    touch.reader = TouchReader(scene, scene.spec.tactile_regions, scenario.world.contact_distance,
                               scenario.object)
    station.sensor = touch
    return station
