"""The grasp controller: the probe/regrasp state machine of paper section 3.

`GraspController` holds the ports, the state and a short dispatch: each tick
it reads the robot's measured state and the tactile sensor's outputs, hands
them to the phase of its mode (`phases`), and writes the command it gets
back into the plant's PD-controlled actuators (desired joint positions and
rates). It knows the object only through the tactile sensor. The phases are
in `phases` and `sensing`, the closing law in `closing`, the speed laws in
`speed_laws`, the search across probes in `search`, the errors and gradients
in `grasp_math` and `opposition`.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_wbgrasp.controller.hand_model import (  # noqa: F401  (re-exported)
    HandDescription,
    HandKinematics,
    closing_levers,
    corner_levers,
)
from drake_wbgrasp.controller.phases import Phases, Tick
from drake_wbgrasp.controller.probe import ControllerState, Mode
from drake_wbgrasp.controller.speed_laws import SpeedLaws
from drake_wbgrasp.controller.twoarm_phases import TwoArmPhases
from drake_wbgrasp.grasp.opposition import OppositionSpace
from drake_wbgrasp.scenario.schema import ControllerConfig
from drake_wbgrasp.station.kinematics import ActuatedKinematics


class GraspController(LeafSystem):
    """Probes the object again and again, descending the net-wrench error.

    Input ports:
        robot_state: the robot's positions and velocities (plant order), rad
            and rad/s.
        tactile_force: per region contact force magnitude, N.
        tactile_position: per region contact position (3 each), world, m.
        tactile_normal: per region unit normal (3 each), world.
        active_space: index of the active opposition space (from the
            sequencer).

    Output ports:
        desired_state: commanded positions and velocities of the actuated
            joints (into the plant's PD-controlled actuators), rad, rad/s.
        probes_done: number of probes sensed so far.
        mode: the phase (a `probe.Mode` value).
        last_probe: the `ProbeSnapshot` of the last probe (or None).
        space_error: the active space's error at the last probe,
            N^2 (f'f + m'm / L^2).

    State:
        one abstract `ControllerState` (mode, commands, targets, counters,
        the search); discrete: the desired state and the probe count (the
        outputs read at every tick, as state output ports).

    With `sides` (a robot with two hands: one `HandDescription` view per
    hand, `robot_description.describe_sides`), the phases are
    `twoarm_phases.TwoArmPhases`: both hands re-acquire at once, each on its
    own view.
    """

    def __init__(self, *, kinematics: ActuatedKinematics, hand: HandDescription,
                 spaces: list[OppositionSpace], config: ControllerConfig,
                 probes: int, initial_command: np.ndarray, sides: tuple | None = None):
        super().__init__()
        self.hk = HandKinematics(kinematics, hand, damping=config.damping,
                                 period=config.period)
        moment_length = config.moment_length if config.moment_length is not None \
            else config.assumed_radius
        open_preshape = np.clip(initial_command, kinematics.lower + config.joint_limit_margin,
                                kinematics.upper - config.joint_limit_margin)
        self.laws = SpeedLaws(self.hk, config, open_preshape)
        self.hk.set_hand_levers(open_preshape)
        if sides:
            self.phases = TwoArmPhases(self.hk, self.laws, sides=sides, preshape=open_preshape,
                                       config=config, spaces=spaces, probes=probes,
                                       moment_length=moment_length)
        else:
            self.phases = Phases(self.hk, self.laws, config=config, spaces=spaces,
                                 probes=probes, moment_length=moment_length)
        preshape = np.clip(initial_command, self.phases.lower, self.phases.upper)
        self._config = config
        self._kin = kinematics
        nq, nv = kinematics.plant.num_positions(), kinematics.plant.num_velocities()
        self._nq = nq
        n_regions = len(hand.region_names)
        self._robot_state = self.DeclareVectorInputPort("robot_state", nq + nv)
        self._force = self.DeclareVectorInputPort("tactile_force", n_regions)
        self._position = self.DeclareVectorInputPort("tactile_position", 3 * n_regions)
        self._normal = self.DeclareVectorInputPort("tactile_normal", 3 * n_regions)
        self._active_space = self.DeclareVectorInputPort("active_space", 1)
        initial = ControllerState(
            mode=Mode.APPROACH_PALM, phase_start=0.0, qa_command=preshape,
            stopped=np.zeros(kinematics.num_actuated, dtype=bool))
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        na = kinematics.num_actuated
        self._desired_index = self.DeclareDiscreteState(
            np.concatenate([initial.qa_command, np.zeros(na)]))
        self._probes_index = self.DeclareDiscreteState(1)
        self.DeclarePeriodicUnrestrictedUpdateEvent(config.period, 0.0, self._update)
        # The commanded rate is fed forward as the desired velocity, so the
        # PD's damping does not make the joints lag (a lagging arm stores
        # force that is released into the object when a guard trips).
        self.DeclareStateOutputPort("desired_state", self._desired_index)
        self.DeclareStateOutputPort("probes_done", self._probes_index)
        ticket = {self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort(
            "mode", 1, lambda c, o: o.SetFromVector([int(self.state(c).mode)]),
            prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort(
            "last_probe", lambda: AbstractValue.Make(None),
            lambda c, o: o.set_value(self.state(c).last_probe), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "space_error", 1, lambda c, o: o.SetFromVector([self.state(c).space_error]),
            prerequisites_of_calc=ticket)

    def state(self, context) -> ControllerState:
        """The controller's `ControllerState` in `context` (read only)."""
        return context.get_abstract_state(self._state_index).get_value()

    def set_initial_command(self, context, qa: np.ndarray) -> None:
        """Sets the starting command (the trial's initial configuration)."""
        phases = self.phases
        state = self.state(context).evolve(qa_command=np.clip(qa, phases.lower, phases.upper))
        context.get_mutable_abstract_state(self._state_index).set_value(state)
        context.get_mutable_discrete_state(self._desired_index).SetFromVector(
            np.concatenate([state.qa_command, np.zeros_like(state.qa_command)]))

    def _contacts(self, context):
        return (self._position.Eval(context).reshape(-1, 3),
                self._normal.Eval(context).reshape(-1, 3))

    def _update(self, context, state):
        s = self.state(context)
        if s.mode == Mode.DONE:
            return EventStatus.ReachedTermination(self, "all probes taken")
        q = self._robot_state.Eval(context)[:self._nq]
        # The scratch context gets these positions only if the phase needs
        # kinematics (closing the fingers does not, until something touches).
        self.hk.measure(q)
        force = self._force.Eval(context)
        tick = Tick(time=context.get_time(), q=q, measured=self._kin.actuated_positions(q),
                    force=force, touching=force > self._config.contact_force_threshold,
                    space_index=int(round(self._active_space.Eval(context)[0])),
                    contacts=lambda: self._contacts(context),
                    positions_only=lambda: self._position.Eval(context).reshape(-1, 3))
        new = self.phases.handler(s.mode)(tick, s)
        if new.mode != s.mode:
            rate = np.zeros_like(new.qa_command)
        else:
            rate = (new.qa_command - s.qa_command) / self._config.period
            if new.sides:
                rate[self.phases.switched_joints(s, new)] = 0.0
        state.get_mutable_abstract_state(self._state_index).set_value(new)
        desired = state.get_mutable_discrete_state(self._desired_index).get_mutable_value()
        na = len(rate)
        desired[:na] = new.qa_command
        desired[na:] = rate
        if new.probes_done != s.probes_done:
            state.get_mutable_discrete_state(self._probes_index).SetFromVector(
                [new.probes_done])
        # Entering DONE is a normal step: the next tick terminates, so that the
        # logger, ticking with it, still records the last probe.
        return EventStatus.Succeeded()
