"""The seam where a world plugs in: a station and the ports it exports.

A station is a Diagram of its own that holds the robot, the object, contact
and touch, and exports its ports by name (`STATION_INPUTS`,
`STATION_OUTPUTS`), as Drake's hardware_sim and the manipulation course's
`MakeHardwareStation` do. The grasp diagram (`trial.diagram`) adds it as one
subsystem named "station" and connects the controller, the sequencer and the
logger to those ports alone, whatever world built them. The trial runner
sets the robot's starting configuration through `Station.set_robot_positions`
and reads it back through `robot_positions`; nothing above this seam reaches
into a world's systems.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import Diagram

from drake_wbgrasp.station.scene import Scene

#: The station's input port: the robot's commanded actuated joint positions
#: and rates, rad and rad/s (into PD-controlled actuators on physics).
STATION_INPUTS: tuple[str, ...] = ("desired_state",)

#: The station's output ports:
#:   robot_state: the robot's generalized positions and velocities (plant
#:       order), rad and rad/s;
#:   tactile_in_contact, tactile_force, tactile_position, tactile_normal:
#:       per tactile region (`scene.TACTILE_REGIONS` order) whether it is in
#:       contact (1/0), the contact force magnitude (N), the contact position
#:       (3 each, world, m) and unit normal into the object (3 each);
#:   untracked_contacts: the number of robot contacts on geometry that is
#:       not a tactile region;
#:   query_object: the scene graph's QueryObject (the logger's depth watch,
#:       Meshcat).
STATION_OUTPUTS: tuple[str, ...] = (
    "robot_state", "tactile_in_contact", "tactile_force", "tactile_position",
    "tactile_normal", "untracked_contacts", "query_object")


@dataclasses.dataclass
class Station:
    """A built world.

    Attributes:
        diagram: the station's Diagram, exporting STATION_INPUTS and
            STATION_OUTPUTS by name.
        scene: the plant and scene graph inside it (the robot's model: the
            controller's kinematics and the trial's set-up read it).
        world: the world's name ("hydroelastic", ...), for reports.
        sensor: the station's tactile sensor system (for notebooks and tests
            that read it directly).
    """

    diagram: Diagram
    scene: Scene
    world: str
    sensor: object = None

    def set_robot_positions(self, root_context, q: np.ndarray) -> None:
        """Sets the robot's generalized positions (plant order) in a context
        of the diagram the station was added to (a trial's start: never
        inside a trial on physics)."""
        plant = self.scene.plant
        plant.SetPositions(plant.GetMyMutableContextFromRoot(root_context), self.scene.robot, q)

    def robot_state(self, root_context) -> np.ndarray:
        """The robot's generalized positions and velocities, as the station's
        robot_state port gives them."""
        return self.diagram.GetOutputPort("robot_state").Eval(
            self.diagram.GetMyContextFromRoot(root_context))

    def robot_positions(self, root_context) -> np.ndarray:
        """The robot's generalized positions (plant order)."""
        return self.robot_state(root_context)[:self.scene.plant.num_positions(self.scene.robot)]

    def query_object(self, root_context):
        """The station's QueryObject in a root context."""
        return self.diagram.GetOutputPort("query_object").Eval(
            self.diagram.GetMyContextFromRoot(root_context))


#: A world's station factory: the scenario in, a built Station out.
StationFactory = Callable[[object], Station]
