"""The error landscape's poses and what the hand closes to at each.

A pose is the palm's orientation about the object at the start of a probe
(`PalmPose`: yaw, roll, tilt, degrees); `palm_pose` places the palm's seat
point above the object's top as a trial's start does (`trial.starts`), the
arm reaches it by inverse kinematics, and `Landscape.evaluate` brings the
palm down and closes the hand as a kinematic probe does (approach, pivot,
closing: `controller.kinematic_motions`), then records what the probe would
sense: both opposition spaces' errors, the net force and moment over the
paper's Fig. 2 contacts and over every touching region, and which regions
touch. The true geometry is used here only to place the palm (the trial's
set-up) and by the world's touch: what is recorded is the sensed contacts.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from drake_wbgrasp.controller.sensing import evaluate
from drake_wbgrasp.grasp import grasp_math
from drake_wbgrasp.station.kinematics import solve_frame_pose
from drake_wbgrasp.station.object_geometry import object_geometry, object_pose
from drake_wbgrasp.station.scene import PALM_BODY
from drake_wbgrasp.trial.starts import (
    ik_seed,
    palm_seat_point,
    start_directions,
    start_seat_radius,
)

# [ours] How far above the object's top the palm's seat point starts, m (a
# trial's clearance), and how far the palm may come down from there, m (to
# the object's far side: a rocked palm meets it farther down).
CLEARANCE = 0.015
REACH = 0.06
# [ours] A pose whose start puts robot geometry inside the object is raised
# along the palm's normal by RAISE, at most RAISES times, m.
RAISE = 0.005
RAISES = 10


@dataclasses.dataclass(frozen=True)
class PalmPose:
    """A palm orientation about the object, degrees.

    Attributes:
        yaw: the fingers' direction against the object's axis, about the
            palm's approach direction: 0 across the axis (a trial's nominal
            start), 90 along it.
        roll: the palm rocked about a line through its seat point parallel
            to the object's axis (its approach no longer through the axis).
        tilt: the palm turned about its own finger direction (the thumb's
            side up for positive).
    """

    yaw: float
    roll: float
    tilt: float


def _rotation(axis: np.ndarray, degrees: float) -> RotationMatrix:
    return RotationMatrix(AngleAxis(math.radians(degrees), axis / np.linalg.norm(axis))
                          .rotation())


def palm_pose(scenario, pose: PalmPose, p_PS: np.ndarray,
              R_PG: RotationMatrix) -> RigidTransform:
    """X_WP: the palm's grasp frame G facing down with its x across the
    object's axis (`starts.start_palm_pose`'s nominal), turned by the yaw
    about its approach, by the tilt about its finger direction and rocked
    by the roll about the object's axis, its seat point S CLEARANCE above
    the object's top."""
    X_WO = object_pose(scenario.object)
    top, across, along = start_directions(X_WO)
    R_nominal = RotationMatrix(np.column_stack([across, np.cross(-top, across), -top]))
    R_yawed = _rotation(top, pose.yaw).multiply(R_nominal)
    R_tilted = _rotation(R_yawed.col(0), pose.tilt).multiply(R_yawed)
    R_WG = _rotation(along, pose.roll).multiply(R_tilted)
    height = object_geometry(scenario.object).top_height(
        X_WO.rotation().inverse().multiply(top))
    p_WS = X_WO.translation() + (height + CLEARANCE) * top
    R_WP = R_WG.multiply(R_PG.inverse())
    return RigidTransform(R_WP, p_WS - R_WP.multiply(p_PS))


#: The columns of landscape.csv, in order.
COLUMNS = ("yaw_deg", "roll_deg", "tilt_deg", "reachable", "palmar_error", "palmar_complete",
           "thumb_fingers_error", "thumb_fingers_complete", "net_force", "net_moment",
           "net_force_all", "net_moment_all", "fig2_contacts", "n_contacts", "contacts")


class Landscape:
    """Evaluates palm poses with one kinematic grasp diagram's parts.

    Args:
        runner: a `trial.runner.TrialRunner` of a kinematic scenario.
    """

    def __init__(self, runner):
        self.scenario = runner.scenario
        self.grasp = runner.diagram("palmar")
        grasp = self.grasp
        self.motions = grasp.controller.motions
        self.config = self.motions.config
        self.moment_length = grasp.controller.probe.moment_length
        self.spaces = {space.name: space for space in self.scenario.opposition_spaces}
        X_PG = RigidTransform(grasp.hand.palm_grasp_pose)
        self._R_PG = X_PG.rotation()
        self._p_PS = palm_seat_point(grasp.hand.palm_pad_faces,
                                     start_seat_radius(self.scenario), X_PG)
        kin = grasp.kinematics
        self._seed = ik_seed(grasp)
        self._context = kin.plant.CreateDefaultContext()
        self._frame = kin.plant.GetFrameByName(PALM_BODY)

    def evaluate(self, pose: PalmPose) -> dict:
        """The row of landscape.csv for one pose (`COLUMNS`); NaN where the
        arm cannot reach the pose or the pose starts inside the object."""
        m = self.motions
        row = dict.fromkeys(COLUMNS, math.nan)
        row.update(yaw_deg=pose.yaw, roll_deg=pose.roll, tilt_deg=pose.tilt, reachable=0,
                   contacts="")
        qa = self._start(pose)
        if qa is None:
            return row
        qa, touch = m.approach(qa, REACH)
        qa, touch = m.close(qa, touch)
        if touch.blocked:
            return row
        return {**row, "reachable": 1, **self._sensed(touch)}

    def _start(self, pose: PalmPose) -> np.ndarray | None:
        """The arm's configuration for the pose, raised along the palm's
        normal by RAISE until no robot geometry is inside the object (a
        trial's start is raised so too); None if out of reach."""
        grasp = self.grasp
        X_WP = palm_pose(self.scenario, pose, self._p_PS, self._R_PG)
        normal = X_WP.rotation().multiply(grasp.hand.palm_normal)
        seed = self._seed
        for _ in range(RAISES + 1):
            qa, residual = solve_frame_pose(grasp.kinematics, self._context, self._frame, X_WP,
                                            seed, grasp.hand.arm_mask)
            if residual > 1e-4:
                return None
            if not self.motions.oracle.feel(qa).blocked:
                return qa
            X_WP = RigidTransform(X_WP.rotation(), X_WP.translation() - RAISE * normal)
            seed = qa
        return None

    def _sensed(self, touch) -> dict:
        names = self.grasp.hand.region_names
        touching = [int(i) for i in np.flatnonzero(touch.touching)]
        sensed = {names[i]: (touch.positions[i], touch.normals[i]) for i in touching}
        row = {}
        for space_name in ("palmar", "thumb_fingers"):
            space = self.spaces.get(space_name)
            if space is None:
                continue
            evaluation = evaluate(space, sensed, config=self.config,
                                  moment_length=self.moment_length, scale=1.0)
            row[f"{space_name}_error"] = evaluation.error
            row[f"{space_name}_complete"] = int(evaluation.complete)
        metric = [i for i in touching if names[i] in self.scenario.metric_regions]
        for suffix, chosen in (("", metric), ("_all", touching)):
            f, m = _wrench(touch.positions[chosen], touch.normals[chosen])
            row[f"net_force{suffix}"], row[f"net_moment{suffix}"] = f, m
        row["fig2_contacts"] = len(metric)
        row["n_contacts"] = len(touching)
        row["contacts"] = ";".join(names[i] for i in touching)
        return row


def _wrench(positions: np.ndarray, normals: np.ndarray) -> tuple[float, float]:
    if len(normals) == 0:
        return 0.0, 0.0
    return (float(np.linalg.norm(grasp_math.net_force(normals))),
            float(np.linalg.norm(grasp_math.net_moment(positions, normals))))


def grid(yaws, rolls, tilts) -> list[PalmPose]:
    """Every (yaw, roll, tilt), yaw slowest."""
    return [PalmPose(float(y), float(r), float(t)) for y in yaws for r in rolls for t in tilts]
