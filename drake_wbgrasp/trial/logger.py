"""The probe logger: one row per probe, as the paper plots them.

[paper section 5] "the results show net force and moment applied by all
contacts as a function of probe number", whatever the active opposition
space; the active space's own wrench and error are logged beside them.
"""

from __future__ import annotations

import dataclasses
import operator

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_wbgrasp.controller.probe import ProbeSnapshot
from drake_wbgrasp.grasp import grasp_math
from drake_wbgrasp.grasp.opposition import OppositionSpace, space_wrench
from drake_wbgrasp.station.penetration import ObjectPenetration

# [ours] How far past a joint limit the simulated joint may be before the
# trial counts as broken, rad (the logger watches the limits at every tick).
# The plant's solver adds a joint's limit constraint only near the limit, so
# a light joint that is struck passes it by about its speed times one step
# before it is pushed back (docs/tuning.md).
JOINT_LIMIT_TOLERANCE = 0.02


@dataclasses.dataclass(frozen=True)
class ProbeLog:
    """The rows logged so far (immutable; each probe makes a new log).

    Attributes:
        rows: one dict per probe (see `probe_row`).
        running_penetration: deepest robot-object penetration seen since the
            last row, m.
        running_untracked: most contacts on non-tactile robot geometry seen
            at once since the last row.
        min_limit_margin: the least distance of any robot joint inside its
            position limits seen so far in the trial (negative: past a
            limit), rad or m; inf when the logger does not watch limits.
    """

    rows: tuple = ()
    running_penetration: float = 0.0
    running_untracked: int = 0
    min_limit_margin: float = float("inf")

    def __deepcopy__(self, memo):
        return self


def _wrench(positions: np.ndarray, normals: np.ndarray) -> tuple[float, float]:
    if len(normals) == 0:
        return 0.0, 0.0
    f = grasp_math.net_force(normals)
    m = grasp_math.net_moment(positions, normals)
    return float(np.linalg.norm(f)), float(np.linalg.norm(m))


def probe_row(snapshot: ProbeSnapshot, space: OppositionSpace, max_penetration: float,
              untracked_contacts: int = 0, metric_regions=None) -> dict:
    """The logged quantities of one probe.

    Keys: probe, opposition_space, net_force (N) and net_moment (N*m) over the
    contacts in touch among `metric_regions` (all regions if None; the
    paper's "all contacts", see Scenario.metric_regions), net_force_all and
    net_moment_all over every region in touch, n_contacts, contacts (names
    of every region in touch, joined by ';'),
    space_net_force and space_net_moment over the active space's virtual
    fingers, error (the active space's f'f + m'm / L^2), complete (1 when
    every virtual finger of the space was in touch), missing (the space's
    regions not in touch), attempts (re-acquisitions before this sensing),
    decision, step_scale, step_length (m) and moment_share of the
    search's step, executed_length (m: how far the displacement that followed
    carried its point asked to move most along its command; 0 until the next
    probe fills it in, and for the last probe), best_probe and best_error
    (the search's best so far),
    sim_time (s),
    max_penetration (m) and untracked_contacts (contacts on non-tactile robot
    geometry) over the probe: exactly `result.PROBE_ROW_KEYS`, in order.
    """
    k = len(snapshot.regions)
    chosen = [i for i, name in enumerate(snapshot.regions)
              if metric_regions is None or name in metric_regions]
    net_force, net_moment = _wrench(snapshot.positions[chosen], snapshot.normals[chosen])
    net_force_all, net_moment_all = _wrench(snapshot.positions, snapshot.normals)
    sensed = {name: (snapshot.positions[i], snapshot.normals[i])
              for i, name in enumerate(snapshot.regions)}
    fs, ms = space_wrench(space, sensed)
    return {
        "probe": snapshot.probe,
        "opposition_space": space.name,
        "net_force": net_force,
        "net_moment": net_moment,
        "net_force_all": net_force_all,
        "net_moment_all": net_moment_all,
        "n_contacts": k,
        "contacts": ";".join(snapshot.regions),
        "space_net_force": float(np.linalg.norm(fs)),
        "space_net_moment": float(np.linalg.norm(ms)),
        "error": float(snapshot.space_error),
        "complete": int(snapshot.complete),
        "missing": ";".join(snapshot.missing),
        "attempts": int(snapshot.attempts),
        "decision": snapshot.decision,
        "step_scale": float(snapshot.step_scale),
        "step_length": float(snapshot.step_length),
        "executed_length": 0.0,
        "moment_share": float(snapshot.moment_share),
        "best_probe": int(snapshot.best_probe),
        "best_error": float(snapshot.best_error),
        "sim_time": float(snapshot.time),
        "max_penetration": float(max_penetration),
        "untracked_contacts": int(untracked_contacts),
    }


class ProbeLogger(LeafSystem):
    """Records one row per probe.

    Input ports:
        last_probe: the controller's last `ProbeSnapshot`.
        probes_done: probes sensed so far.
        query_object: the scene graph's QueryObject (for penetration depth).
        untracked_contacts: the tactile sensor's count of contacts on
            non-tactile robot geometry.
        robot_state: the robot's positions and velocities (only with
            `position_limits`: then every update also watches how far inside
            its limits each joint is).

    State:
        one abstract `ProbeLog`.

    Args:
        penetration: measures a robot box's depth into the object exactly
            (`penetration.ObjectPenetration`).
    """

    def __init__(self, *, spaces: list[OppositionSpace], period: float,
                 metric_regions=None, position_limits=None,
                 penetration: ObjectPenetration):
        super().__init__()
        self._spaces = list(spaces)
        self._metric_regions = None if metric_regions is None else frozenset(metric_regions)
        self._last_probe = self.DeclareAbstractInputPort(
            "last_probe", AbstractValue.Make(None))
        self._probes_done = self.DeclareVectorInputPort("probes_done", 1)
        from pydrake.geometry import QueryObject

        self._query = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject()))
        self._untracked = self.DeclareVectorInputPort("untracked_contacts", 1)
        # (lower, upper) as plain floats, or None when limits are not watched.
        self._limits = None
        if position_limits is not None:
            lower, upper = (np.asarray(v, dtype=float) for v in position_limits)
            self._limits = (lower.tolist(), upper.tolist())
            self._robot_state = self.DeclareVectorInputPort("robot_state", 2 * len(lower))
        self._log_index = self.DeclareAbstractState(AbstractValue.Make(ProbeLog()))
        self._penetration = penetration
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def log(self, context) -> list[dict]:
        """The rows logged so far."""
        return list(context.get_abstract_state(self._log_index).get_value().rows)

    def min_limit_margin(self, context) -> float:
        """The least joint-limit margin seen so far (see `ProbeLog`)."""
        return context.get_abstract_state(self._log_index).get_value().min_limit_margin

    def _update(self, context, state) -> None:
        # Penetration and untracked contacts are watched at every update
        # (0.05 ms each), so each row holds the worst of its whole probe.
        log = context.get_abstract_state(self._log_index).get_value()
        # A pair deeper than the deepest so far is measured exactly
        # (`penetration.ObjectPenetration`).
        query = self._query.Eval(context)
        depth = self._penetration.deepest(query, query.ComputePointPairPenetration(),
                                          log.running_penetration)
        # (Counts, carried as exact floats: int() reads them; numpy's round
        # costs more than the rest of the line.)
        untracked = max(log.running_untracked, int(self._untracked.Eval(context)[0]))
        margin = log.min_limit_margin
        if self._limits is not None:
            # Joint limits are watched at every update too: SAP's limit
            # constraints are compliant, and a jolted light joint can pass
            # its limit for a step or two (sampling between chunks missed it).
            # (Plain floats: numpy's reductions on 20 numbers cost more.)
            lower, upper = self._limits
            q = self._robot_state.Eval(context)[:len(lower)].tolist()
            margin = min(margin, min(map(operator.sub, q, lower)),
                         min(map(operator.sub, upper, q)))
        done = int(self._probes_done.Eval(context)[0])
        if done > len(log.rows):
            snapshot = self._last_probe.Eval(context)
            row = probe_row(snapshot, self._spaces[snapshot.space_index], depth, untracked,
                            self._metric_regions)
            rows = log.rows
            if rows:
                # The displacement after the previous probe is over: its row
                # gets how far it went.
                rows = (*rows[:-1], {**rows[-1], "executed_length": snapshot.executed_before})
            log = ProbeLog(rows=(*rows, row), min_limit_margin=margin)
        elif depth > log.running_penetration or untracked > log.running_untracked \
                or margin < log.min_limit_margin:
            log = ProbeLog(rows=log.rows, running_penetration=depth,
                           running_untracked=untracked, min_limit_margin=margin)
        else:
            return  # nothing new: the state keeps its value
        state.get_mutable_abstract_state(self._log_index).set_value(log)
