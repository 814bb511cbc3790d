"""The default world: Drake's physics with hydroelastic contact.

The hand-arm and the object in one discrete MultibodyPlant (SAP, PD-
controlled actuators, coupler constraints; `scene.add_scene`), the robot's
commands into the plant's desired-state input, and the tactile sensor
(`tactile.TactileSensor`) reading the plant's hydroelastic contact results.
The controller acts only through the plant: nothing sets a joint inside a
trial.
"""

from __future__ import annotations

from pydrake.systems.framework import DiagramBuilder

from drake_wbgrasp.station.interface import Station
from drake_wbgrasp.station.robots import scene_kwargs
from drake_wbgrasp.station.scene import add_scene
from drake_wbgrasp.station.tactile import TactileSensor, static_contact_readings

#: The world's name in reports.
NAME = "hydroelastic"


def make_hydroelastic_station(scenario) -> Station:
    """The physics station of `scenario` (its plant_config, model and object).

    Raises:
        ValueError: the model file is missing, does not parse, or lacks a
            tactile region.
    """
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario, **scene_kwargs(scenario))
    plant = scene.plant
    sensor = builder.AddNamedSystem("tactile_sensor", TactileSensor(
        scene.spec.tactile_regions, scene.region_geometry, scene.robot_geometries))
    builder.Connect(plant.get_contact_results_output_port(),
                    sensor.GetInputPort("contact_results"))
    builder.ExportInput(plant.get_desired_state_input_port(scene.robot), "desired_state")
    builder.ExportOutput(plant.get_state_output_port(scene.robot), "robot_state")
    for port in ("in_contact", "force", "position", "normal"):
        builder.ExportOutput(sensor.GetOutputPort(port), f"tactile_{port}")
    builder.ExportOutput(sensor.GetOutputPort("untracked_contacts"), "untracked_contacts")
    builder.ExportOutput(scene.scene_graph.get_query_output_port(), "query_object")
    diagram = builder.Build()
    diagram.set_name("station")
    _read_static_contacts(diagram, scene, sensor)
    return Station(diagram=diagram, scene=scene, world=NAME, sensor=sensor)


def _read_static_contacts(diagram, scene, sensor) -> None:
    """Gives the sensor the contacts the solver cannot report: a region on a
    body fixed to the world (a torso's chest) against the welded object
    (`tactile.static_contact_readings`), read once at the object's pose."""
    plant = scene.plant
    if not any(plant.IsAnchored(plant.GetBodyByName(body))
               for body in scene.region_body.values()):
        return
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    sensor.set_static_contacts(static_contact_readings(
        plant, plant_context, query, scene.region_geometry, scene.object_geometry))
