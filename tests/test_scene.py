"""Scene and tactile sensor: closing the hand on the cylinder is sensed where the surface is."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_wbgrasp.diagram import describe_hand
from drake_wbgrasp.kinematics import ActuatedKinematics, coupling_from_sdf, solve_frame_pose
from drake_wbgrasp.scenario import Scenario, load_scenario
from drake_wbgrasp.scene import ARM_JOINTS, TACTILE_REGIONS, add_scene, models_dir
from drake_wbgrasp.tactile import TactileSensor

RADIUS = 0.04


FLEXION = 1.2  # rad, commanded to every finger's proximal flexion joint
# The cylinder's top sits this far past the pads' mean surface point when it
# rests in the palm's groove (the pads' chord is about 4 cm), plus 1 mm.
SEAT_DEPTH = 0.0065
THUMB_FLEXION = 0.5  # rad, the thumb's: it reaches the cylinder's top early


def close_hand(flexion=FLEXION):
    """The hand commanded closed around the (default) cylinder, simulated 0.8 s."""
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
    desired = qa.copy()
    for name in ("index_proximal_joint", "middle_proximal_joint", "ring_proximal_joint",
                 "little_proximal_joint"):
        desired[names.index(name)] = flexion
    desired[names.index("thumb_proximal_joint")] = THUMB_FLEXION
    source.get_mutable_source_value(source.GetMyMutableContextFromRoot(context)).set_value(
        np.concatenate([desired, np.zeros_like(desired)]))
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.8)
    return dict(scene=scene, plant=plant, kin=kin, sensor=sensor, context=context,
                diagram=diagram)


@pytest.fixture(scope="module")
def closed_hand():
    return close_hand()


def test_sensor_reports_several_named_regions(closed_hand):
    """At least four named regions touch, palm pads and fingers among them."""
    dut = closed_hand["sensor"]
    sensed = dut.read(dut.GetMyContextFromRoot(closed_hand["context"]))
    assert len(sensed) >= 4
    assert set(sensed) <= set(TACTILE_REGIONS)
    assert any(name.startswith("palm") for name in sensed)
    assert any(name.endswith(("distal", "middle", "proximal")) for name in sensed)


def test_sensed_positions_and_normals_match_the_true_surface(closed_hand):
    """Each sensed point is within 2 mm of the cylinder, its normal within 5 deg of inward."""
    dut = closed_hand["sensor"]
    sensed = dut.read(dut.GetMyContextFromRoot(closed_hand["context"]))
    for name, (p_W, n_W) in sensed.items():
        radial = np.array([0.0, p_W[1], p_W[2]])  # the axis is the world x axis
        distance = np.linalg.norm(radial)
        assert abs(distance - RADIUS) < 0.002, (name, distance)
        n_true = -radial / distance
        angle = np.degrees(np.arccos(np.clip(n_W @ n_true, -1, 1)))
        assert angle < 5.0, (name, angle)
        assert abs(np.linalg.norm(n_W) - 1) < 1e-9


def test_forces_are_positive_only_where_in_contact(closed_hand):
    """force > 0 exactly where in_contact is 1."""
    dut = closed_hand["sensor"]
    context = dut.GetMyContextFromRoot(closed_hand["context"])
    in_contact = dut.GetOutputPort("in_contact").Eval(context)
    force = dut.GetOutputPort("force").Eval(context)
    assert np.array_equal(in_contact > 0, force > 0)


def test_physics_sanity_after_closing(closed_hand):
    """No NaN, penetration under 3 mm, joints within their limits, contacts only robot-cylinder."""
    plant, scene, context = closed_hand["plant"], closed_hand["scene"], closed_hand["context"]
    plant_context = plant.GetMyContextFromRoot(context)
    x = plant.GetPositionsAndVelocities(plant_context)
    assert np.all(np.isfinite(x))
    q = plant.GetPositions(plant_context)
    assert np.all(q >= plant.GetPositionLowerLimits() - 0.02)
    assert np.all(q <= plant.GetPositionUpperLimits() + 0.02)
    query = scene.scene_graph.get_query_output_port().Eval(
        scene.scene_graph.GetMyContextFromRoot(context))
    pairs = query.ComputePointPairPenetration()
    assert pairs, "the closed hand should touch the cylinder"
    inspector = query.inspector()
    for pair in pairs:
        names = {inspector.GetName(pair.id_A), inspector.GetName(pair.id_B)}
        assert "object::cylinder" in names
        assert pair.depth < 0.003
    untracked = closed_hand["sensor"].GetOutputPort("untracked_contacts").Eval(
        closed_hand["sensor"].GetMyContextFromRoot(context))
    assert untracked[0] == 0


def test_missing_model_is_a_clear_error():
    """A model path that does not exist fails with a one-line ValueError naming it."""
    scenario = load_scenario(text="model_url: /nonexistent/robot.sdf")
    with pytest.raises(ValueError) as info:
        add_scene(DiagramBuilder(), scenario)
    assert "/nonexistent/robot.sdf" in str(info.value) and "\n" not in str(info.value)


def test_box_in_cylinder_depth_is_exact_on_the_side():
    """A box whose near face sits d inside a cylinder's side reaches d in, whatever it is
    turned about its face normal; a box turned 45 degrees presenting an edge reaches in by
    the radius less that edge's distance from the axis (worked out by hand); a box outside
    reaches 0."""
    from pydrake.math import RollPitchYaw

    from drake_wbgrasp.object_geometry import box_in_cylinder_depth

    radius, half = 0.04, np.array([0.01, 0.02, 0.005])
    X_WC = RigidTransform(RollPitchYaw(0.3, -0.2, 0.1), [0.1, -0.2, 0.3])
    axis, across = X_WC.rotation().col(2), X_WC.rotation().col(0)
    # The box's local z along the radial direction `across`, x along the axis.
    R_WB = RotationMatrix(np.column_stack([axis, np.cross(across, axis), across]))
    for d in (0.0005, 0.002, 0.01):
        for spin in (0.0, 0.7):
            R = RotationMatrix(np.column_stack([axis, np.cross(across, axis), across])
                               ).multiply(RotationMatrix.MakeZRotation(spin))
            centre = X_WC.translation() + (radius - d + half[2]) * across + 0.03 * axis
            depth = box_in_cylinder_depth(RigidTransform(R, centre), half, X_WC, radius)
            assert depth == pytest.approx(d, abs=1e-12)
    # Turned 45 degrees about the axis: the cross-section's nearest corner is
    # (hy + hz)/sqrt2 in from the centre radially and (hy - hz)/sqrt2 to the side.
    R45 = R_WB.multiply(RotationMatrix.MakeXRotation(np.pi / 4))
    c = 0.041
    edge = np.hypot(c - (half[1] + half[2]) / np.sqrt(2), (half[1] - half[2]) / np.sqrt(2))
    depth = box_in_cylinder_depth(RigidTransform(R45, X_WC.translation() + c * across),
                                  half, X_WC, radius)
    assert depth == pytest.approx(radius - edge, abs=1e-12)
    outside = X_WC.translation() + (radius + 0.001 + half[2]) * across
    assert box_in_cylinder_depth(RigidTransform(R_WB, outside), half, X_WC, radius) == 0.0


def test_box_in_cylinder_depth_stops_at_the_end_caps():
    """A box 5 mm inside the side reaches 5 mm in between the caps; past a cap it reaches 0
    (the infinite cylinder would say 5 mm); straddling a cap with 1 mm of its length inside,
    1 mm (the depth below the cap); a box along the axis through the middle reaches a whole
    radius, capped by neither end."""
    from drake_wbgrasp.object_geometry import box_in_cylinder_depth

    radius, length, half = 0.04, 0.30, np.array([0.01, 0.02, 0.005])
    X_WC = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [0.1, -0.2, 0.3])
    axis, across = X_WC.rotation().col(2), X_WC.rotation().col(0)
    R_WB = RotationMatrix(np.column_stack([axis, np.cross(across, axis), across]))
    radial = (radius - 0.005 + half[2]) * across

    def depth(axial_centre, finite=True):
        X_WB = RigidTransform(R_WB, X_WC.translation() + radial + axial_centre * axis)
        return box_in_cylinder_depth(X_WB, half, X_WC, radius,
                                     length if finite else np.inf)

    assert depth(0.05) == pytest.approx(0.005, abs=1e-12)
    assert depth(length / 2 + half[0] + 0.001) == 0.0
    assert depth(length / 2 + half[0] + 0.001, finite=False) == pytest.approx(0.005, abs=1e-12)
    assert depth(-(length / 2 + half[0] - 0.001)) == pytest.approx(0.001, abs=1e-12)
    through = RigidTransform(R_WB, X_WC.translation())
    assert box_in_cylinder_depth(through, half, X_WC, radius, length) == pytest.approx(radius)


def test_exact_depth_agrees_with_the_scene_graph_on_a_closed_hands_contacts(closed_hand):
    """On every box-cylinder contact of the closed hand the exact depth and the scene graph's
    point-pair depth agree to 0.1 mm (they part only where FCL's estimate jumps), and the
    logger's per-pair depth is the exact one."""
    from drake_wbgrasp.object_geometry import box_in_cylinder_depth
    from drake_wbgrasp.penetration import ObjectPenetration

    scene, context = closed_hand["scene"], closed_hand["context"]
    query = scene.scene_graph.get_query_output_port().Eval(
        scene.scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    penetration = ObjectPenetration(scene.object_geometry, Scenario().object)
    pairs = query.ComputePointPairPenetration()
    assert len(pairs) >= 3
    for pair in pairs:
        box = pair.id_A if "cylinder" not in inspector.GetName(pair.id_A) else pair.id_B
        cylinder = pair.id_B if box == pair.id_A else pair.id_A
        shape = inspector.GetShape(box)
        half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        exact = box_in_cylinder_depth(query.GetPoseInWorld(box), half,
                                      query.GetPoseInWorld(cylinder), RADIUS)
        assert exact == pytest.approx(pair.depth, abs=1e-4), inspector.GetName(box)
        # What the logger's watch takes for the pair (`ObjectPenetration.deepest`).
        assert penetration.deepest(query, [pair]) == exact
