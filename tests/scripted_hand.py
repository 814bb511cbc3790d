"""A hand closed on the default cylinder by a fixed command, not by the method.

The palm is posed over the cylinder by inverse kinematics, its pads' groove seated on the
cylinder's top; the hand's joints are commanded to fixed angles and the plant simulated
(hydroelastic contact, as in the trials) until the fingers rest on the cylinder. Tests of
the sensor, the depth watch and the hold tester use it so that none of them depends on
what grasp the method finds.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_wbgrasp.controller.robot_description import describe_hand
from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.kinematics import ActuatedKinematics, coupling_from_sdf, solve_frame_pose
from drake_wbgrasp.station.scene import ARM_JOINTS, TACTILE_REGIONS, add_scene, models_dir
from drake_wbgrasp.station.tactile import TactileSensor

RADIUS = 0.04  # the default cylinder's, m
# The cylinder's top sits this far past the pads' mean surface point when it rests in the
# palm's groove (the pads' chord is about 4 cm), plus 1 mm.
SEAT_DEPTH = 0.0065

#: Every finger's proximal flexion 1.2 rad, the thumb's 0.5 (it reaches the cylinder's
#: top early): the proximal phalanges touch.
TOUCH = {"index_proximal_joint": 1.2, "middle_proximal_joint": 1.2,
         "ring_proximal_joint": 1.2, "little_proximal_joint": 1.2,
         "thumb_proximal_joint": 0.5}
#: TOUCH with the index's and middle finger's middle joints and the thumb's distal joint
#: closed too: the fingers wrap round the cylinder's underside.
WRAP = {**TOUCH, "index_middle_joint": 1.2, "middle_middle_joint": 1.2,
        "thumb_distal_joint": 1.0}


def close_hand(commands: dict[str, float], duration: float = 0.8) -> dict:
    """The hand commanded to `commands` (joint name -> rad; the others as posed) around
    the default cylinder (its axis along world x), simulated `duration` s.

    Returns:
        scene, plant, kin (ActuatedKinematics), sensor (a TactileSensor on the plant's
        contact results), diagram, context (at the end), command (the actuated joints'
        commanded positions, rad) and q (the robot's positions at the end, rad).
    """
    scenario = Scenario()
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario)
    plant = scene.plant
    kin = ActuatedKinematics(plant, scene.robot, coupling_from_sdf(
        (models_dir() / "sdf" / "hand_arm.sdf").read_text()))
    sensor = builder.AddNamedSystem("tactile_sensor", TactileSensor(
        TACTILE_REGIONS, scene.region_geometry, scene.robot_geometries))
    builder.Connect(plant.get_contact_results_output_port(), sensor.get_input_port())
    source = builder.AddSystem(ConstantVectorSource(np.zeros(2 * kin.num_actuated)))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(scene.robot))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    hand = describe_hand(scene, kin)
    # Palm down on the cylinder (axis along world x), fingers across it.
    x_P, z_P = np.array([0, 1.0, 0]), np.array([0, 0, -1.0])
    R_WP = RotationMatrix(np.column_stack([x_P, np.cross(z_P, x_P), z_P]))
    p_PG = hand.palm_pad_points.mean(axis=0)
    X_WP = RigidTransform(R_WP, np.array([0, 0, RADIUS - SEAT_DEPTH]) - R_WP.multiply(p_PG))
    names = kin.joint_names
    seed = np.zeros(kin.num_actuated)
    seed[names.index("shoulder_pitch")], seed[names.index("elbow")] = -1.0, 2.0
    seed[names.index("wrist_pitch")] = 0.5
    seed[names.index("thumb_yoke")] = -0.6
    qa, residual = solve_frame_pose(kin, plant_context, plant.GetFrameByName("palm"), X_WP,
                                    seed, np.array([n in ARM_JOINTS for n in names]))
    assert residual < 1e-5
    plant.SetPositions(plant_context, scene.robot, kin.full_positions(qa))
    command = qa.copy()
    for name, value in commands.items():
        command[names.index(name)] = value
    source.get_mutable_source_value(source.GetMyMutableContextFromRoot(context)).set_value(
        np.concatenate([command, np.zeros_like(command)]))
    Simulator(diagram, context).AdvanceTo(duration)
    return dict(scene=scene, plant=plant, kin=kin, sensor=sensor, context=context,
                diagram=diagram, command=command,
                q=plant.GetPositions(plant_context, scene.robot).copy())
