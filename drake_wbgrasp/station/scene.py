"""The simulated scene: the hand-arm and the object in one MultibodyPlant.

`add_scene` adds plant and scene graph to a DiagramBuilder: the hand-arm from
its SDF (via `package://drake_wbgrasp/...`), the scenario's object (a
cylinder, box, sphere, capsule or mesh: `objects`) rigid hydroelastic and
welded in place, hand-hand collisions filtered, the robot's gravity off (as
if gravity-compensated: the paper's simulation was kinematic).
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.geometry import (
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    CollisionFilterDeclaration,
    GeometrySet,
    ProximityProperties,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import CalcSpatialInertia, ModelInstanceIndex, SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from drake_wbgrasp.scenario import objects
from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.model_files import models_dir
from drake_wbgrasp.station.object_geometry import object_geometry, object_pose

#: The hand-arm model's tactile regions: collision geometry names (see
#: models/sdf/README.md); every collision surface of the hand is one, the
#: palm's and the palm cup's recessed backings last.
TACTILE_REGIONS: tuple[str, ...] = (
    "palm_thumb_base",
    "palm_finger_base",
    "palm_ulnar",
    "thumb_proximal",
    "thumb_distal",
    "index_proximal",
    "index_middle",
    "index_distal",
    "middle_proximal",
    "middle_middle",
    "middle_distal",
    "ring_proximal",
    "ring_middle",
    "ring_distal",
    "little_proximal",
    "little_middle",
    "little_distal",
    "palm_backing",
    "palm_cup_backing",
)

ROBOT_MODEL_NAME = "hand_arm"
PALM_BODY = "palm"
ARM_JOINTS: tuple[str, ...] = (
    "shoulder_yaw", "shoulder_pitch", "shoulder_roll", "elbow",
    "forearm_roll", "wrist_pitch", "wrist_yaw",
)


def make_parser(plant: MultibodyPlant) -> Parser:
    """A strict Parser that knows `package://drake_wbgrasp/`."""
    parser = Parser(plant)
    parser.SetStrictParsing()
    parser.package_map().Add("drake_wbgrasp", str(models_dir()))
    return parser


@dataclass
class Scene:
    """Handles to what `add_scene` added."""

    plant: MultibodyPlant
    scene_graph: object
    robot: ModelInstanceIndex
    object_body_name: str
    object_geometry: object  # the object's collision GeometryId
    region_geometry: dict[str, object]  # tactile region name -> GeometryId
    region_body: dict[str, str]  # tactile region name -> body name
    robot_geometries: list  # every collision geometry of the robot
    model_path: str  # the robot model's file, resolved by the parser's package map
    spec: object = None  # the robot's `robots.RobotSpec` (its names, as data)


#: The object's colour, rgba.
OBJECT_RGBA = [0.9, 0.4, 0.2, 1.0]


def _add_object(plant: MultibodyPlant, config, floating_mass: float | None = None
                ) -> tuple[str, object]:
    """Adds the object (a body named after its shape) welded to the world
    or, with `floating_mass`, free with that mass (kg) at the same default
    pose, its gravity off (the hold test applies its weight). Returns its
    body's name and its collision GeometryId."""
    name = objects.shape_name(config)
    instance = plant.AddModelInstance("object")
    shape = object_geometry(config).drake_shape()
    # Welded: the paper's object does not move, so its inertia plays no
    # role. Floating: a solid of uniform density, of the given mass.
    mass = 1.0 if floating_mass is None else floating_mass
    solid = CalcSpatialInertia(shape, 1.0)
    body = plant.AddRigidBody(name, instance, SpatialInertia(
        mass, solid.get_com(), solid.get_unit_inertia()))
    X_WO = object_pose(config)
    if floating_mass is None:
        plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WO)
    else:
        plant.SetDefaultFloatingBaseBodyPose(body, X_WO)
        plant.set_gravity_enabled(instance, False)
    props = ProximityProperties()
    AddRigidHydroelasticProperties(config.mesh_resolution_hint, props)
    AddContactMaterial(friction=CoulombFriction(config.mu, config.mu), properties=props)
    geometry = plant.RegisterCollisionGeometry(body, RigidTransform(), shape, name, props)
    plant.RegisterVisualGeometry(body, RigidTransform(), shape, f"{name}_visual", OBJECT_RGBA)
    return body.name(), geometry


def add_scene(builder: DiagramBuilder, scenario: Scenario, *,
              floating_object: bool = False, spec=None, url: str | None = None) -> Scene:
    """Adds the plant and scene graph (finalized) to `builder`.

    Args:
        builder: where to add them.
        scenario: the run's scenario.
        floating_object: if True the object is a free body of mass
            `scenario.hold_test.mass_kg` with its gravity off, at the same
            default pose, instead of welded to the world (the hold test).
        spec, url: the robot's `robots.RobotSpec` and model file (default:
            the hand-arm's names and `scenario.model_url`).

    Raises:
        ValueError: the model file is missing, does not parse, or lacks a
            tactile region.
    """
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    return populate_scene(plant, scene_graph, scenario, floating_object=floating_object,
                          spec=spec, url=url)


def populate_scene(plant: MultibodyPlant, scene_graph, scenario: Scenario, *,
                   floating_object: bool = False, spec=None, url: str | None = None) -> Scene:
    """Adds the robot and the object to a plant registered with
    `scene_graph`, finalizes it and filters robot-robot collisions (what
    `add_scene` does once it has made them; the kinematic world calls it on
    a plant it keeps out of the diagram).

    Raises:
        ValueError: as `add_scene`.
    """
    parser = make_parser(plant)
    url = scenario.model_url if url is None else url
    regions = TACTILE_REGIONS if spec is None else spec.tactile_regions
    try:
        model_path = parser.package_map().ResolveUrl(url) if "://" in url else url
        (robot,) = parser.AddModels(file_name=model_path)
    except (RuntimeError, ValueError) as error:
        first = str(error).strip().splitlines()[0]
        raise ValueError(f"model_url: {url!r}: {first}") from None
    object_body, object_id = _add_object(
        plant, scenario.object, scenario.hold_test.mass_kg if floating_object else None)
    plant.set_gravity_enabled(robot, False)
    plant.Finalize()

    inspector = scene_graph.model_inspector()
    region_geometry: dict[str, object] = {}
    region_body: dict[str, str] = {}
    robot_geometries = GeometrySet()
    robot_geometry_list = []
    for body_index in plant.GetBodyIndices(robot):
        body = plant.get_body(body_index)
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            robot_geometries.Add(geometry_id)
            robot_geometry_list.append(geometry_id)
            name = inspector.GetName(geometry_id).split("::")[-1]
            if name in regions:
                region_geometry[name] = geometry_id
                region_body[name] = body.name()
    missing = [r for r in regions if r not in region_geometry]
    if missing:
        raise ValueError(f"model_url: {url!r}: lacks tactile regions {missing}")
    # The hand may not collide with itself (real hands' pads touch, but the
    # paper's contacts are robot-object only).
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(robot_geometries))
    # The plant filters contact between bodies welded together; the welded
    # object and a tactile region on a body fixed to the world (a torso's
    # chest) are welded together through the world, yet a chest feels an
    # object held against it (`tactile.static_contact_readings`).
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().AllowBetween(
        GeometrySet(object_id), GeometrySet(list(region_geometry.values()))))
    return Scene(plant=plant, scene_graph=scene_graph, robot=robot,
                 object_body_name=object_body, object_geometry=object_id,
                 region_geometry=region_geometry,
                 region_body=region_body, robot_geometries=robot_geometry_list,
                 model_path=model_path, spec=spec)

#: [ours] The closing law's direction of each hand joint: +1 closes toward
#: the upper limit, -1 toward the lower; joints not listed do not close
#: (arm, finger yaw, thumb yoke).
CLOSING_DIRECTION: dict[str, float] = {
    "palm_cup_joint": 1.0,
    "index_proximal_joint": 1.0,
    "index_middle_joint": 1.0,
    "middle_proximal_joint": 1.0,
    "middle_middle_joint": 1.0,
    "ring_proximal_joint": 1.0,
    "little_proximal_joint": 1.0,
    "thumb_proximal_joint": 1.0,
    "thumb_distal_joint": 1.0,
}

#: [ours] The hand's shape at the start of a trial (rad); unlisted hand
#: joints start open. The thumb's yoke starts turned 0.6 rad toward the
#: wrist, in opposition to the fingers.
HAND_PRESHAPE: dict[str, float] = {"thumb_yoke": -0.6}

#: [ours] Each finger's closing joints, base first, and its tip region: the
#: closing law's wrap (`closing.wrap_rates`) curls a finger on until its tip
#: touches. The palm cup is not part of a finger (it carries two).
DIGITS: dict[str, tuple[tuple[str, ...], str]] = {
    "thumb": (("thumb_proximal_joint", "thumb_distal_joint"), "thumb_distal"),
    "index": (("index_proximal_joint", "index_middle_joint"), "index_distal"),
    "middle": (("middle_proximal_joint", "middle_middle_joint"), "middle_distal"),
    "ring": (("ring_proximal_joint",), "ring_distal"),
    "little": (("little_proximal_joint",), "little_distal"),
}

#: The two palm pads of the palmar opposition space [paper Fig. 2b].
PALM_PADS: tuple[str, str] = ("palm_thumb_base", "palm_finger_base")
