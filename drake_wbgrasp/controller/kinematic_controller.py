"""The grasp controller of the kinematic world: one whole probe per update.

The hydroelastic world's `GraspController` ticks at 100 Hz and a probe takes
70-odd ticks of simulated physics. In the kinematic world nothing is
integrated over time: each periodic update of `KinematicGraspController`
runs one probe to its end (`kinematic_probe.KinematicProbe`: the previous
probe's lift and displacement, then re-acquisition and sensing), each motion
a guarded motion of the world (`station.contact_oracle`), and writes the
configuration the probe sensed as the mechanism's command: the joints are
set, by design, as the paper's simulation did. It has the same ports as
`GraspController`, so that the sequencer, the logger and probes.csv are
shared unchanged; it knows the object only through the touch the world
reports (regions touching, contact points, normals).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_wbgrasp.controller.hand_model import HandDescription, HandKinematics
from drake_wbgrasp.controller.kinematic_motions import KinematicMotions
from drake_wbgrasp.controller.kinematic_probe import KinematicProbe, KinematicState
from drake_wbgrasp.controller.probe import Mode
from drake_wbgrasp.controller.robot_description import own_regions
from drake_wbgrasp.controller.twoarm_probe import TwoArmProbe
from drake_wbgrasp.grasp.opposition import OppositionSpace
from drake_wbgrasp.station.kinematics import ActuatedKinematics


class KinematicGraspController(LeafSystem):
    """Probes the object again and again in the kinematic world.

    Input ports (as `GraspController`'s):
        robot_state: the mechanism's positions and (zero) velocities (plant
            order), rad and rad/s: where each probe starts.
        tactile_force, tactile_position, tactile_normal: the station's touch
            at the mechanism's configuration (connected for the shared
            wiring; the probe senses through the world's guarded motions).
        active_space: index of the active opposition space (the sequencer).

    Output ports (as `GraspController`'s):
        desired_state: the configuration the last probe sensed and zero
            rates, rad, rad/s (the mechanism takes it).
        probes_done, mode (DONE at the end, else APPROACH_PALM), last_probe,
        space_error.

    State:
        one abstract `KinematicState`; discrete: the desired state and the
        probe count.

    With `sides` (a robot with two hands: one `HandDescription` view per
    hand), each probe is a `twoarm_probe.TwoArmProbe`.
    """

    def __init__(self, *, kinematics: ActuatedKinematics, hand: HandDescription,
                 spaces: list[OppositionSpace], config, world, oracle, probes: int,
                 initial_command: np.ndarray, sides: tuple | None = None):
        super().__init__()
        self.hk = HandKinematics(kinematics, hand, damping=config.damping,
                                 period=config.period)
        self.motions = KinematicMotions(self.hk, oracle, config=config, world=world)
        moment_length = config.moment_length if config.moment_length is not None \
            else config.assumed_radius
        if sides:
            side_motions = tuple(KinematicMotions(
                HandKinematics(kinematics, side, damping=config.damping, period=config.period),
                oracle, config=config, world=world, own=own_regions(side))
                for side in sides)
            self.probe = TwoArmProbe(self.motions, side_motions, spaces=spaces, config=config,
                                     probes=probes, moment_length=moment_length)
        else:
            self.probe = KinematicProbe(self.motions, spaces=spaces, config=config,
                                        probes=probes, moment_length=moment_length)
        self._kin = kinematics
        nq, nv = kinematics.plant.num_positions(), kinematics.plant.num_velocities()
        self._nq = nq
        n_regions = len(hand.region_names)
        self._robot_state = self.DeclareVectorInputPort("robot_state", nq + nv)
        self.DeclareVectorInputPort("tactile_force", n_regions)
        self.DeclareVectorInputPort("tactile_position", 3 * n_regions)
        self.DeclareVectorInputPort("tactile_normal", 3 * n_regions)
        self._active_space = self.DeclareVectorInputPort("active_space", 1)
        qa = self._clip(initial_command)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(KinematicState(qa=qa)))
        na = kinematics.num_actuated
        self._desired_index = self.DeclareDiscreteState(np.concatenate([qa, np.zeros(na)]))
        self._probes_index = self.DeclareDiscreteState(1)
        self.DeclarePeriodicUnrestrictedUpdateEvent(config.period, 0.0, self._update)
        self.DeclareStateOutputPort("desired_state", self._desired_index)
        self.DeclareStateOutputPort("probes_done", self._probes_index)
        ticket = {self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort(
            "mode", 1, lambda c, o: o.SetFromVector(
                [int(Mode.DONE if self.state(c).done else Mode.APPROACH_PALM)]),
            prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort(
            "last_probe", lambda: AbstractValue.Make(None),
            lambda c, o: o.set_value(self.state(c).last_probe), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "space_error", 1, lambda c, o: o.SetFromVector([self.state(c).space_error]),
            prerequisites_of_calc=ticket)

    def _clip(self, qa: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(qa, dtype=float), self._kin.lower, self._kin.upper)

    def state(self, context) -> KinematicState:
        """The controller's `KinematicState` in `context` (read only)."""
        return context.get_abstract_state(self._state_index).get_value()

    def set_initial_command(self, context, qa: np.ndarray) -> None:
        """Sets the starting configuration (the trial's start)."""
        qa = self._clip(qa)
        context.get_mutable_abstract_state(self._state_index).set_value(KinematicState(qa=qa))
        context.get_mutable_discrete_state(self._desired_index).SetFromVector(
            np.concatenate([qa, np.zeros_like(qa)]))

    def _update(self, context, state):
        s = self.state(context)
        if s.done:
            return EventStatus.ReachedTermination(self, "all probes taken")
        q = self._robot_state.Eval(context)[:self._nq]
        space_index = int(round(self._active_space.Eval(context)[0]))
        new = self.probe.run(s, self._kin.actuated_positions(q), space_index,
                             context.get_time())
        state.get_mutable_abstract_state(self._state_index).set_value(new)
        state.get_mutable_discrete_state(self._desired_index).SetFromVector(
            np.concatenate([new.qa, np.zeros_like(new.qa)]))
        state.get_mutable_discrete_state(self._probes_index).SetFromVector([new.probes_done])
        # Entering done is a normal step: the next update terminates, so that
        # the logger, updating with it, still records the last probe.
        return EventStatus.Succeeded()

