"""The whole diagram: named systems, the connections of the control loop (docs/method.md,
"A probe, phase by phase"), a short trial."""

import itertools

import numpy as np
import pytest

from drake_wbgrasp.scenario.schema import load_scenario
from drake_wbgrasp.trial.diagram import build_grasp_diagram
from drake_wbgrasp.trial.result import PHYSICS_KEYS, PROBE_ROW_KEYS
from drake_wbgrasp.trial.runner import TrialRunner

SCENARIO = """
experiment: {trials: 1, probes: 3, switch_probe: 2}
"""

NAMES = ("station", "grasp_controller", "sequencer", "probe_logger")
STATION_NAMES = ("plant", "scene_graph", "tactile_sensor")


@pytest.fixture(scope="module")
def dut():
    return build_grasp_diagram(load_scenario(text=SCENARIO), "proximal-distal")


def _connections(diagram):
    """{(input system name, input port name): (output system name, output port name)}."""
    result = {}
    for (in_system, in_index), (out_system, out_index) in diagram.connection_map().items():
        result[(in_system.get_name(), in_system.get_input_port(in_index).get_name())] = (
            out_system.get_name(), out_system.get_output_port(out_index).get_name())
    return result


def test_named_subsystems(dut):
    """Station, controller, sequencer and logger are there by name; the station holds the
    plant, the scene graph and the tactile sensor."""
    for name in NAMES:
        assert dut.diagram.HasSubsystemNamed(name), name
    station = dut.diagram.GetSubsystemByName("station")
    assert station is dut.station.diagram
    for name in STATION_NAMES:
        assert station.HasSubsystemNamed(name), name


def test_connections_of_the_control_loop(dut):
    """Station -> controller -> station by the station's port names; controller <->
    sequencer; controller and station -> logger. Inside the station: plant -> sensor."""
    c = _connections(dut.diagram)
    for port in ("force", "position", "normal"):
        assert c[("grasp_controller", f"tactile_{port}")] == ("station", f"tactile_{port}")
    assert c[("grasp_controller", "robot_state")] == ("station", "robot_state")
    assert c[("station", "desired_state")] == ("grasp_controller", "desired_state")
    assert c[("grasp_controller", "active_space")] == ("sequencer", "active_space")
    assert c[("sequencer", "probes_done")] == ("grasp_controller", "probes_done")
    assert c[("probe_logger", "last_probe")] == ("grasp_controller", "last_probe")
    assert c[("probe_logger", "query_object")] == ("station", "query_object")
    assert c[("probe_logger", "untracked_contacts")] == ("station", "untracked_contacts")
    inside = _connections(dut.station.diagram)
    assert inside[("tactile_sensor", "contact_results")] == ("plant", "contact_results")


def test_controller_acts_only_through_the_desired_state(dut):
    """The station's one input is the robot's desired state, and inside it the only
    plant input fed by another system is the scene graph's query; the controller reads
    the station's robot state and tactile ports only (never the query object)."""
    c = _connections(dut.diagram)
    station = dut.station.diagram
    assert [station.get_input_port(i).get_name()
            for i in range(station.num_input_ports())] == ["desired_state"]
    inside = _connections(station)
    plant_inputs = {port: source for (system, port), source in inside.items()
                    if system == "plant"}
    assert set(plant_inputs) == {"geometry_query"}
    for (system, port), (source, source_port) in c.items():
        if system == "grasp_controller":
            assert source in ("station", "sequencer"), (port, source)
            if source == "station":
                assert source_port in ("robot_state", "tactile_force", "tactile_position",
                                       "tactile_normal"), port


def test_exported_ports(dut):
    """The diagram exports the tactile readings, the command and the active space by name."""
    names = {dut.diagram.get_output_port(i).get_name()
             for i in range(dut.diagram.num_output_ports())}
    assert {"tactile_force", "tactile_position", "tactile_normal", "desired_state",
            "active_space", "robot_state", "controller_mode"} <= names


@pytest.mark.slow
@pytest.mark.slow
def test_a_short_trial_logs_every_probe_with_the_schedule():
    """Three probes run; probes 1-2 palmar, 3 thumb-fingers; times increase; physics sane;
    each row has exactly the column list and the physics watch its keys (the fakes' rows
    are tied to these: test_fakes.py)."""
    runner = TrialRunner(load_scenario(text=SCENARIO))
    result = runner.run("proximal-distal", 0)
    assert result.status == "ok", result.message
    assert all(tuple(row) == PROBE_ROW_KEYS for row in result.probes)
    assert tuple(result.physics) == PHYSICS_KEYS
    assert [row["probe"] for row in result.probes] == [1, 2, 3]
    assert [row["opposition_space"] for row in result.probes] == [
        "palmar", "palmar", "thumb_fingers"]
    times = [row["sim_time"] for row in result.probes]
    assert all(b > a for a, b in itertools.pairwise(times))
    for row in result.probes:
        assert np.isfinite(row["net_force"]) and np.isfinite(row["net_moment"])
        assert row["n_contacts"] >= 1
        assert row["untracked_contacts"] == 0
    assert result.physics["max_penetration_m"] < 0.003
    assert result.physics["min_joint_limit_margin_rad"] > -0.02


def _run_recording(monkeypatch, scenario_text: str, experiment: str, recorder):
    """Runs trial 0 of `experiment` with a monitor at every simulator step:
    recorder(controller, controller_context) gives the callable the monitor
    calls. Returns (runner, result)."""
    from pydrake.systems.framework import EventStatus

    import drake_wbgrasp.trial.runner as trial_module

    class Recording(trial_module.Simulator):
        def __init__(self, diagram, context):
            super().__init__(diagram, context)
            controller = diagram.GetSubsystemByName("grasp_controller")
            record = recorder(controller, controller.GetMyContextFromRoot(context))
            self.set_monitor(lambda root: record() or EventStatus.Succeeded())

    monkeypatch.setattr(trial_module, "Simulator", Recording)
    runner = TrialRunner(load_scenario(text=scenario_text))
    return runner, runner.run(experiment, 0)


@pytest.mark.slow
@pytest.mark.slow
def test_hand_opens_on_during_a_palmar_displacement_only(monkeypatch):
    """After a palmar probe the displacement starts before the hand is open and the hand
    opens on during it, ending open; after a thumb-fingers probe (whose displacement moves
    the hand) the lift ends only once the hand is open. Read from the controller's state at
    every plant step of a real trial; the lifts of a re-acquisition (a palm pad missing at
    sensing: let go, no displacement) are palmar lifts too."""
    from drake_wbgrasp.controller.probe import Mode

    states = []
    runner, result = _run_recording(
        monkeypatch, "experiment: {trials: 1, probes: 4, switch_probe: 2}", "proximal-distal",
        lambda controller, cc: lambda: states.append(controller.state(cc)))
    assert result.status == "ok", result.message
    closing = runner.diagram("proximal-distal").hand.closing_direction != 0

    def hand_open(s):
        return np.allclose(s.qa_command[closing], s.lift_goal[closing], atol=1e-6)

    # (probe sensed, re-acquisition) -> [space of the sensing, opened at the lift's end, at
    # the displacement's]
    lifts = {}
    for before, after in itertools.pairwise(states):
        if before.mode == Mode.LIFT and after.mode == Mode.DISPLACE:
            lifts[after.probes_done, after.attempts] = [after.space_index, hand_open(after), None]
        if before.mode == Mode.DISPLACE and after.mode == Mode.APPROACH_PALM:
            lifts[before.probes_done, before.attempts][2] = hand_open(after)
    assert sorted(probe for probe, attempt in lifts if attempt == 0) == [1, 2, 3]
    palmar = [v for v in lifts.values() if v[0] == 0]
    thumb_fingers = [v for v in lifts.values() if v[0] == 1]
    assert len(palmar) >= 2 and len(thumb_fingers) == 1
    assert any(not at_lift_end for _, at_lift_end, _ in palmar)
    assert all(at_displace_end for _, _, at_displace_end in palmar)
    assert all(at_lift_end for _, at_lift_end, _ in thumb_fingers)


def test_bad_experiment_name_is_rejected():
    """An unknown experiment is a one-line ValueError naming it."""
    with pytest.raises(ValueError) as info:
        build_grasp_diagram(load_scenario(text=SCENARIO), "fingertips")
    assert "fingertips" in str(info.value)


def test_bad_opposition_space_region_is_rejected():
    """An opposition space naming a region the hand lacks fails at build time."""
    text = SCENARIO + """
opposition_spaces:
  - name: palmar
    virtual_fingers:
      - {name: a, regions: [palm_thumb_base]}
      - {name: b, regions: [elbow_pad]}
"""
    with pytest.raises(ValueError) as info:
        build_grasp_diagram(load_scenario(text=text), "palmar")
    assert "elbow_pad" in str(info.value)


def test_proximal_to_distal_order_from_the_kinematic_tree():
    """On the real hand-arm the palm is shallower than the fingertips: palmar runs first."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_wbgrasp.grasp.opposition import region_depths_from_plant
    from drake_wbgrasp.station.scene import add_scene
    from drake_wbgrasp.trial.diagram import experiment_schedule

    scenario = load_scenario(text=SCENARIO)
    scene = add_scene(DiagramBuilder(), scenario)
    depth = region_depths_from_plant(scene.plant, scene.region_body, scene.robot)
    assert depth["palm_thumb_base"] == depth["palm_finger_base"] == 7  # the arm's 7 joints
    assert depth["index_distal"] == 11  # + yaw, proximal, middle, distal
    # Reverse the scenario's order: the tree, not the list, decides.
    reordered = load_scenario(text=SCENARIO)
    reordered.opposition_spaces = list(reversed(reordered.opposition_spaces))
    stages, ends = experiment_schedule(reordered, "convergence", depth)
    names = [reordered.opposition_spaces[i].name for i in stages]
    assert names == ["palmar", "thumb_fingers"] and ends is None


def test_closing_levers_match_finite_differences(dut):
    """The controller's closing lever of each hand joint (the fastest a tactile corner it
    moves goes per rad/s, through the couplers) equals a finite-difference measurement:
    turn the joint by h and take the largest corner displacement over h."""
    from pydrake.multibody.tree import BodyIndex

    from drake_wbgrasp.controller.grasp_controller import closing_levers

    kin, hand = dut.kinematics, dut.hand
    plant = kin.plant
    context = plant.CreateDefaultContext()
    qa = dut.preshape.copy()
    levers = closing_levers(kin, context, hand, qa)

    def corners(q):
        plant.SetPositions(context, kin.robot, kin.full_positions(q))
        return [np.array([plant.get_body(BodyIndex(b)).body_frame().CalcPoseInWorld(context)
                          .multiply(c) for c in hand.region_corners[r]])
                for r, b in enumerate(hand.region_body_index)]

    h = 1e-6
    base = corners(qa)
    closing = np.flatnonzero(hand.closing_direction)
    assert len(closing) >= 9
    for j in range(kin.num_actuated):
        if j not in closing:
            assert levers[j] == 0.0
            continue
        step = qa.copy()
        step[j] += h
        moved = corners(step)
        fd = max(float(np.max(np.linalg.norm(m - b, axis=1))) for m, b in zip(moved, base))
        assert fd / h == pytest.approx(levers[j], rel=1e-4), kin.joint_names[j]
    # The coupled ring and little fingers swing their tips on the longest levers.
    names = kin.joint_names
    little, index = names.index("little_proximal_joint"), names.index("index_proximal_joint")
    assert levers[little] > levers[index]


def test_generated_joint_rates_respect_corner_speeds_and_velocity_limits(dut):
    """Closing never moves a tactile corner faster than finger_tip_speed, the fast return
    never faster than finger_return_tip_speed, and no generated rate exceeds the model's
    velocity limit (which the plant does not enforce)."""
    from drake_wbgrasp.controller.grasp_controller import closing_levers

    controller, kin, hand = dut.controller, dut.kinematics, dut.hand
    config = load_scenario(text=SCENARIO).controller
    # The controller takes its levers at the preshape held inside the limits' margins.
    margin = config.joint_limit_margin
    qa = np.clip(dut.preshape, kin.lower + margin, kin.upper - margin)
    levers = closing_levers(kin, kin.plant.CreateDefaultContext(), hand, qa)
    closing = hand.closing_direction != 0
    corner_close = controller.laws.closing_rate[closing] * levers[closing]
    corner_return = controller.laws.return_rate[closing] * levers[closing]
    assert np.all(corner_close <= config.finger_tip_speed * (1 + 1e-9))
    assert np.all(corner_return <= config.finger_return_tip_speed * (1 + 1e-9))
    laws = controller.laws
    for rate in (laws.closing_rate, laws.return_rate, laws.open_rate):
        assert np.all(rate <= kin.velocity_limit)
    # The limits come from the model: 3 rad/s for the arm, 12 for the hand.
    assert set(kin.velocity_limit[hand.arm_mask]) == {3.0}
    assert set(kin.velocity_limit[~hand.arm_mask]) == {12.0}


def _sensed_and_lifted(controller, kin, hand, preshape):
    """A sensed configuration (fingers partly closed, elbow bent) and its lift goal."""
    closing = hand.closing_direction != 0
    sensed = preshape.copy()
    sensed[kin.joint_names.index("elbow")] = 1.5
    lower, upper = controller.phases.lower, controller.phases.upper
    sensed = np.clip(sensed + 0.6 * hand.closing_direction, lower, upper)
    lift_goal = np.where(closing, np.clip(sensed - 0.5 * hand.closing_direction, lower, upper),
                         sensed)
    return sensed, lift_goal


def _world_corners(kin, hand, scratch, q):
    from pydrake.multibody.tree import BodyIndex

    plant = kin.plant
    plant.SetPositions(scratch, kin.robot, kin.full_positions(q))
    return np.array([[plant.get_body(BodyIndex(b)).body_frame().CalcPoseInWorld(scratch)
                      .multiply(c) for c in hand.region_corners[r]]
                     for r, b in enumerate(hand.region_body_index)])


def test_return_plan_follows_the_hands_own_motion(dut):
    """The re-grasp's extra slow zone per closing joint is how far the tactile corners it moves
    have been carried between sensing and the full return's configuration, over its lever
    (forward kinematics): zero when nothing moved; after a 0.2 rad wrist turn and a
    displacement of the index's middle joint, the corners' displacement (centimetres); the
    index's middle joint alone gives the index's joints a zone and no other finger one."""
    from drake_wbgrasp.controller.probe import ControllerState, Mode

    controller, kin, hand = dut.controller, dut.kinematics, dut.hand
    scratch = controller.hk.scratch
    closing = hand.closing_direction != 0
    sensed, lift_goal = _sensed_and_lifted(controller, kin, hand, dut.preshape)
    before = _world_corners(kin, hand, scratch, sensed)
    s = ControllerState(mode=Mode.DISPLACE, phase_start=0.0, qa_command=lift_goal,
                        lift_goal=lift_goal, lift_opening=sensed - lift_goal,
                        return_opening=sensed - lift_goal, corners_sensed=before)
    np.testing.assert_allclose(controller.laws.return_plan(s, lift_goal), 0.0, atol=1e-9)

    def displaced(**changes):
        qa = lift_goal.copy()
        for name, delta in changes.items():
            qa[kin.joint_names.index(name)] += delta
        return qa

    opening = np.where(closing, sensed - lift_goal, 0.0)
    qa = displaced(wrist_yaw=0.2, index_middle_joint=0.1)
    slow = controller.laws.return_plan(s, qa)
    distance = np.linalg.norm(_world_corners(kin, hand, scratch, qa + opening) - before,
                              axis=2).max(axis=1)
    for j in np.flatnonzero(closing):
        expected = distance[hand.joint_region_mask[j]].max() / controller.laws.levers[j]
        assert slow[j] == pytest.approx(expected, rel=1e-9)
    assert np.all(slow[~closing] == 0.0)
    assert distance.max() > 0.01
    # Only the index's middle joint displaced: the index's joints get a zone, no other.
    slow = controller.laws.return_plan(s, displaced(index_middle_joint=0.1))
    index = np.array([n.startswith("index_") for n in kin.joint_names]) & closing
    assert np.all(slow[index] > 0.01) and np.allclose(slow[closing & ~index], 0.0, atol=1e-9)


def test_fast_return_speed_is_held_by_the_sensed_tangent_planes(dut):
    """Without sensed contacts the return runs at its base rate, shared among the joints
    that move each corner (together they hold it to finger_return_tip_speed); with a sensed
    plane far in front of every corner, at the ramp's rate (12 rad/s far from the goal);
    with a plane level with the highest corner, at the base rate again; in between, every
    corner's share of its reach (clearance beyond the margin) covers the command's lead over
    the measured joint plus the tick's step (corner levers from forward kinematics), a lead
    takes the step down by as much, and no rate exceeds the model's velocity limit."""
    from drake_wbgrasp.controller.probe import ControllerState, Mode, ProbeSnapshot

    controller, kin, hand = dut.controller, dut.kinematics, dut.hand
    config, scratch = controller.phases.config, controller.hk.scratch
    closing = hand.closing_direction != 0
    _, lift_goal = _sensed_and_lifted(controller, kin, hand, dut.preshape)
    goal = np.where(closing, controller.phases.closed, lift_goal)  # far: the ramp is at its top
    corners = _world_corners(kin, hand, scratch, lift_goal).reshape(-1, 3)
    down = np.array([0.0, 0.0, -1.0])  # normal into the object: below the hand
    levers = controller.laws.corner_levers  # (J, R, 8)
    # Every closing joint returns here (its goal is the closed limit), so a corner's
    # share is 1 / (the number of closing joints that move it).
    shared = levers * np.maximum((levers[closing] > 0).sum(axis=0), 1)[None]
    longest = shared.max(axis=(1, 2))
    base = np.where(longest > 0, np.minimum(controller.laws.return_max_rate,
                                            config.finger_return_tip_speed
                                            / np.maximum(longest, 1e-9)),
                    controller.laws.return_rate)
    # The shared corners (index tip: base and middle joints) slow the base rate down.
    index = kin.joint_names.index("index_proximal_joint")
    assert base[index] < controller.laws.return_rate[index]

    def rates(plane_height, measured=lift_goal):
        probe = ProbeSnapshot(probe=1, time=0.0, space_index=0, regions=("palm_thumb_base",),
                              positions=np.array([[0.0, 0.0, plane_height]]),
                              normals=down[None, :], forces=np.ones(1),
                              displacements=np.zeros((1, 3)))
        s = ControllerState(mode=Mode.APPROACH_PALM, phase_start=0.0, qa_command=lift_goal,
                            return_goal=goal, last_probe=probe)
        controller.hk.measure(kin.full_positions(lift_goal))
        return controller.laws.return_rates(s, lift_goal, measured)

    s = ControllerState(mode=Mode.APPROACH_PALM, phase_start=0.0, qa_command=lift_goal,
                        return_goal=goal)
    np.testing.assert_allclose(controller.laws.return_rates(s, lift_goal, lift_goal), base)
    low = corners[:, 2].min()
    np.testing.assert_allclose(rates(low - 10.0)[closing],
                               controller.laws.return_max_rate[closing])
    np.testing.assert_allclose(rates(corners[:, 2].max())[closing], base[closing])
    height = low - 0.02
    mid = rates(height)
    clearance = (corners[:, 2] - height).reshape(len(hand.region_names), -1)
    reach = np.maximum(clearance - config.finger_return_clearance, 0.0)
    faster = np.flatnonzero(closing & (mid > base + 1e-9))
    assert len(faster) > 0
    for j in faster:
        moved = mid[j] * config.period * shared[j]
        assert np.all(moved <= reach + 1e-12)
    assert np.all(mid <= kin.velocity_limit + 1e-12)
    # The command 0.02 rad ahead of the measured joint (the PD's lag): the step shrinks by
    # that much wherever the planes, not the ramp's top or the base rate, set it.
    lead = 0.02
    measured = lift_goal - lead * hand.closing_direction
    lagging = rates(height, measured)
    for j in faster:
        if mid[j] < controller.laws.return_max_rate[j] - 1e-9:
            expected = max(base[j], mid[j] - lead / config.period)
            assert lagging[j] == pytest.approx(expected, rel=1e-9)
            moved = (lead + lagging[j] * config.period) * shared[j]
            assert lagging[j] == pytest.approx(base[j]) or np.all(moved <= reach + 1e-12)


def test_hand_opening_starts_and_ends_at_the_closing_rate(dut):
    """The lift's opening starts at the closing rate, rises to finger_open_speed and tapers
    back toward the goal (finger_open_ramp_time), never overshoots it and gets there; with
    the ramp off every step is at finger_open_speed."""
    import dataclasses

    from drake_wbgrasp.controller.probe import ControllerState, Mode
    from drake_wbgrasp.controller.speed_laws import SpeedLaws

    controller, kin, hand = dut.controller, dut.kinematics, dut.hand
    config, dt = controller.phases.config, controller.phases.config.period
    closing = hand.closing_direction != 0
    sensed, lift_goal = _sensed_and_lifted(controller, kin, hand, dut.preshape)
    s = ControllerState(mode=Mode.LIFT, phase_start=0.0, qa_command=sensed,
                        lift_goal=lift_goal, lift_opening=sensed - lift_goal)
    ramp = config.finger_open_ramp_time
    steps, done, ticks = [], False, 0
    while not done:
        qa, done = controller.laws.open_step(s, s.qa_command)
        step = np.abs(qa - s.qa_command)
        steps.append(step)
        remaining = np.abs(lift_goal - s.qa_command)
        opened = np.abs(s.qa_command - sensed)
        assert np.all(step <= remaining + 1e-12)  # never past the goal
        # The law: the closing rate plus the lesser of opened and still to open over the
        # ramp time, at most finger_open_speed.
        law = np.minimum(controller.laws.open_rate,
                         controller.laws.closing_rate + np.minimum(opened, remaining) / ramp) * dt
        assert np.all(step[closing] <= law[closing] + 1e-12)
        s = s.evolve(qa_command=qa)
        ticks += 1
        assert ticks < 100
    steps = np.array(steps)[:, closing]
    opening = np.abs(sensed - lift_goal)[closing]
    rate_close = controller.laws.closing_rate[closing]
    rate_open = controller.laws.open_rate[closing]
    wide = opening > rate_open * dt * 4  # joints that open far enough to reach full speed
    assert wide.any()
    np.testing.assert_allclose(steps[0][wide], rate_close[wide] * dt)
    assert np.all(steps.max(axis=0)[wide] == pytest.approx(rate_open[wide] * dt))
    last = [steps[np.flatnonzero(steps[:, k] > 0)[-1], k] for k in range(steps.shape[1])]
    assert np.all(np.array(last)[wide] < rate_open[wide] * dt)  # slower into the goal
    # The ramp off: full speed from the first tick.
    plain = dataclasses.replace(config, finger_open_ramp_time=0.0)
    margin = config.joint_limit_margin
    preshape = np.clip(dut.preshape, kin.lower + margin, kin.upper - margin)
    laws = SpeedLaws(controller.hk, plain, preshape)
    np.testing.assert_array_equal(laws.open_rate, controller.laws.open_rate)
    qa, _ = laws.open_step(s.evolve(qa_command=sensed), sensed)
    np.testing.assert_allclose(np.abs(qa - sensed)[closing][wide], rate_open[wide] * dt)


@pytest.mark.slow
@pytest.mark.slow
def test_state_output_ports_follow_the_controller_state(monkeypatch):
    """desired_state and probes_done are state output ports (no Python call per plant
    step): at every step of a real trial they hold the state's command, its rate over the
    tick (zero on a change of phase) and its probe count."""
    seen = []

    def recorder(controller, cc):
        desired = controller.GetOutputPort("desired_state")
        probes = controller.GetOutputPort("probes_done")
        return lambda: seen.append((controller.state(cc), desired.Eval(cc).copy(),
                                    probes.Eval(cc)[0]))

    runner, result = _run_recording(
        monkeypatch, "experiment: {trials: 1, probes: 2, switch_probe: 1}", "palmar", recorder)
    assert result.status == "ok", result.message
    period = runner.scenario.controller.period
    na = runner.diagram("palmar").kinematics.num_actuated
    assert {s.probes_done for s, _, _ in seen} >= {0, 1, 2}
    changes = moves = 0
    for (before, _, _), (after, desired, probes) in itertools.pairwise(seen):
        assert probes == after.probes_done
        np.testing.assert_array_equal(desired[:na], after.qa_command)
        if after is before:  # no tick in between (the monitor also runs at publishes)
            continue
        if after.mode != before.mode:
            changes += 1
            np.testing.assert_array_equal(desired[na:], 0.0)
        else:
            np.testing.assert_allclose(desired[na:],
                                       (after.qa_command - before.qa_command) / period)
            moves += bool(np.any(desired[na:] != 0.0))
    assert changes >= 5 and moves > 50  # two probes: six changes of phase


def test_shared_levers_are_worked_out_once_per_set(dut):
    """The joints returning together share each corner's lever (1 / how many move it) and
    the base rate follows from the longest share; each set's arrays are kept, read-only,
    and the same set gets the same arrays back; the kept sets stay bounded."""
    controller, hand = dut.controller, dut.hand
    config = controller.phases.config
    closing = np.flatnonzero(hand.closing_direction != 0)
    controller.laws._shared_cache.clear()
    levers = controller.laws.corner_levers
    rng = np.random.default_rng(0)
    sets = [np.zeros(len(hand.closing_direction), dtype=bool) for _ in range(4)]
    for returning in sets[1:]:
        returning[rng.choice(closing, size=6, replace=False)] = True
    for returning in sets:
        shared, base = controller.laws.shared_levers(returning)
        moving = returning[:, None, None] & (levers > 0)
        expected = levers * np.maximum(moving.sum(axis=0), 1)[None]
        np.testing.assert_array_equal(shared, expected)
        longest = expected.max(axis=(1, 2))
        np.testing.assert_array_equal(base, np.where(
            longest > 0, np.minimum(controller.laws.return_max_rate,
                                    config.finger_return_tip_speed / np.maximum(longest, 1e-9)),
            controller.laws.return_rate))
        assert not shared.flags.writeable and not base.flags.writeable
        again = controller.laws.shared_levers(returning.copy())
        assert again[0] is shared and again[1] is base
    assert len(controller.laws._shared_cache) == len({s.tobytes() for s in sets})
    for k in range(600):
        controller.laws.shared_levers(np.array([bool(k >> b & 1) for b in range(
            len(hand.closing_direction))]))
    assert len(controller.laws._shared_cache) <= 512
