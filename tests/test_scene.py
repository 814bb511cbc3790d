"""Scene and tactile sensor: closing the hand on the cylinder is sensed where the surface is;
robot geometry that is no tactile region is counted, not sensed."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from scripted_hand import RADIUS, TOUCH, close_hand

from drake_wbgrasp.scenario.schema import Scenario, load_scenario
from drake_wbgrasp.station.scene import TACTILE_REGIONS, add_scene


@pytest.fixture(scope="module")
def closed_hand():
    """The hand closed on the cylinder by a fixed command (`scripted_hand.TOUCH`)."""
    return close_hand(TOUCH)


@pytest.mark.slow
def test_sensor_reports_several_named_regions(closed_hand):
    """At least four named regions touch, palm pads and fingers among them."""
    dut = closed_hand["sensor"]
    sensed = dut.read(dut.GetMyContextFromRoot(closed_hand["context"]))
    assert len(sensed) >= 4
    assert set(sensed) <= set(TACTILE_REGIONS)
    assert any(name.startswith("palm") for name in sensed)
    assert any(name.endswith(("distal", "middle", "proximal")) for name in sensed)


@pytest.mark.slow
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


@pytest.mark.slow
def test_forces_are_positive_only_where_in_contact(closed_hand):
    """force > 0 exactly where in_contact is 1."""
    dut = closed_hand["sensor"]
    context = dut.GetMyContextFromRoot(closed_hand["context"])
    in_contact = dut.GetOutputPort("in_contact").Eval(context)
    force = dut.GetOutputPort("force").Eval(context)
    assert np.array_equal(in_contact > 0, force > 0)


@pytest.mark.slow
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

    from drake_wbgrasp.station.object_geometry import box_in_cylinder_depth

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
    from drake_wbgrasp.station.object_geometry import box_in_cylinder_depth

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


@pytest.mark.slow
def test_exact_depth_agrees_with_the_scene_graph_on_a_closed_hands_contacts(closed_hand):
    """On every box-cylinder contact of the closed hand the exact depth and the scene graph's
    point-pair depth agree to 0.1 mm (they part only where FCL's estimate jumps), and the
    logger's per-pair depth is the exact one."""
    from drake_wbgrasp.station.object_geometry import box_in_cylinder_depth
    from drake_wbgrasp.station.penetration import ObjectPenetration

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


def _backing_station(gap: float, monkeypatch):
    """A grasp station (physics) with a 5 cm sphere `gap` m behind the palm's backing
    (negative: inside it) at the robot's default configuration, the station inside a
    diagram with the probe logger on its ports. Every collision surface of the shipped hand
    is a tactile region, so the station is built from a robot description that leaves the
    backing out of its regions: a model with one untracked collision box. Returns
    (station, logger, diagram, context)."""
    import dataclasses

    from pydrake.systems.primitives import ConstantVectorSource

    from drake_wbgrasp.station import hydroelastic, robots
    from drake_wbgrasp.station.hydroelastic import make_hydroelastic_station
    from drake_wbgrasp.station.penetration import ObjectPenetration
    from drake_wbgrasp.trial.logger import ProbeLogger

    probe = make_hydroelastic_station(Scenario())  # only to find where the backing is
    plant, inspector = probe.scene.plant, probe.scene.scene_graph.model_inspector()
    (backing,) = [g for g in probe.scene.robot_geometries
                  if inspector.GetName(g).endswith("::palm_backing")]
    X_WG = plant.GetBodyFromFrameId(inspector.GetFrameId(backing)).EvalPoseInWorld(
        plant.CreateDefaultContext()).multiply(inspector.GetPoseInFrame(backing))
    outward = X_WG.rotation().col(2) * -1.0  # the backing's back face: its -z
    back = X_WG.multiply([0.0, 0.0, -0.5 * inspector.GetShape(backing).height()])
    radius = 0.05
    centre = back + (radius + gap) * outward
    scenario = load_scenario(text="object: !Sphere {radius: %g, position: [%r, %r, %r]}"
                             % (radius, *map(float, centre)))

    def without_backing(scenario):
        kwargs = robots.scene_kwargs(scenario)
        spec = kwargs["spec"]
        kwargs["spec"] = dataclasses.replace(spec, tactile_regions=tuple(
            r for r in spec.tactile_regions if r != "palm_backing"))
        return kwargs

    monkeypatch.setattr(hydroelastic, "scene_kwargs", without_backing)
    station = make_hydroelastic_station(scenario)
    assert "palm_backing" not in station.scene.region_geometry
    builder = DiagramBuilder()
    builder.AddSystem(station.diagram)
    logger = builder.AddSystem(ProbeLogger(
        spaces=scenario.opposition_spaces, period=scenario.controller.period,
        penetration=ObjectPenetration(station.scene.object_geometry, scenario.object)))
    for port in ("query_object", "untracked_contacts"):
        builder.Connect(station.diagram.GetOutputPort(port), logger.GetInputPort(port))
    na = station.scene.plant.num_actuated_dofs(station.scene.robot)
    hold = builder.AddSystem(ConstantVectorSource(np.zeros(2 * na)))  # the default pose
    builder.Connect(hold.get_output_port(), station.diagram.GetInputPort("desired_state"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    logger_context = logger.GetMyMutableContextFromRoot(context)
    logger.GetInputPort("probes_done").FixValue(logger_context, [0.0])
    logger.GetInputPort("last_probe").FixValue(logger_context, None)
    return station, logger, diagram, context


@pytest.mark.slow
@pytest.mark.parametrize("gap, untracked", [(-0.002, 1), (0.002, 0)])
def test_robot_geometry_that_is_no_tactile_region_is_counted_not_sensed(gap, untracked,
                                                                      monkeypatch):
    """The palm's backing, not a tactile region here, 2 mm into a sphere: after a plant
    step the station counts one untracked contact and no tactile region feels a force; the
    logger's watch keeps the count and writes it into the next probe's row. 2 mm clear of
    it: none, 0."""
    from pydrake.common.value import AbstractValue
    from pydrake.systems.analysis import Simulator

    from drake_wbgrasp.controller.probe import ProbeSnapshot

    station, logger, diagram, context = _backing_station(gap, monkeypatch)
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.02)
    station_context = station.diagram.GetMyContextFromRoot(context)
    assert station.diagram.GetOutputPort("untracked_contacts").Eval(station_context)[0] \
        == untracked
    assert not station.diagram.GetOutputPort("tactile_force").Eval(station_context).any()
    logger_context = logger.GetMyMutableContextFromRoot(context)
    assert logger_context.get_abstract_state(0).get_value().running_untracked == untracked
    snapshot = ProbeSnapshot(probe=1, time=0.02, space_index=0, regions=(),
                             positions=np.zeros((0, 3)), normals=np.zeros((0, 3)),
                             forces=np.zeros(0), displacements=np.zeros((0, 3)))
    logger.GetInputPort("last_probe").FixValue(logger_context, AbstractValue.Make(snapshot))
    logger.GetInputPort("probes_done").FixValue(logger_context, [1.0])
    simulator.AdvanceTo(0.04)
    (row,) = logger.log(logger_context)
    assert row["untracked_contacts"] == untracked
