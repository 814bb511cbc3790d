"""Touch in the kinematic world, read from a scene graph: what the tactile
regions of one scene feel in a `QueryObject`.

[paper section 5] "position and surface normal information is available at
each contact point". A region touches when its signed distance to the
object is in [QUERY_MARGIN, contact_distance] (nearer is inside). The
distance is Drake's signed-distance query's, except for a robot box against
a cylinder: there it is the exact geometry's (`box_cylinder`; the query was
found 0.14 mm off near contact, and once 13.5 mm off), and the contact the
box's nearest point projected on the side, with the side's inward normal.
Elsewhere the contact is the query's witness on the object, projected on
the exact surface, and the surface's inward normal there (`object_geometry`: the query's
closest-point direction is up to 0.4 degrees off on a box-cylinder pair,
measured). Distances stay in the world: a `Touch` gives touch,
inside-or-not, points and normals.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_wbgrasp.station.box_cylinder import box_cylinder_distance
from drake_wbgrasp.station.object_geometry import (
    CylinderGeometry,
    box_in_cylinder_depth,
    object_geometry,
    object_pose,
)

#: [ours] A geometry read nearer the object than this is inside it, m:
#: round-off with a margin (with 0 as the edge, the trials' exact depth watch
#: once found a sensed contact 0.8 um deep). Every configuration a motion
#: ends in is then clear by the exact geometry too.
QUERY_MARGIN = 1e-5


class Touch:
    """What the tactile regions feel at one configuration (read only).

    Attributes:
        touching: (R,) regions within the contact distance, not inside.
        inside: (R,) regions inside the object (a candidate only: no motion
            ends in one).
        positions: (R, 3) a touching region's contact: the nearest point on
            the object's surface, world, m (zeros where not touching;
            worked out when first asked for).
        normals: (R, 3) the object's inward surface normal there, unit
            (zeros where not touching).
        untracked: how many non-tactile robot geometries touch or are inside.
        blocked: some robot geometry (tactile or not) is inside the object.
    """

    def __init__(self, touching, inside, untracked: int, blocked: bool, contacts):
        self.touching, self.inside = touching, inside
        self.untracked, self.blocked = untracked, blocked
        self._contacts = contacts
        self._positions = self._normals = None

    def _work_out(self) -> None:
        if self._positions is None:
            self._positions, self._normals = self._contacts()

    @property
    def positions(self) -> np.ndarray:
        self._work_out()
        return self._positions

    @property
    def normals(self) -> np.ndarray:
        self._work_out()
        return self._normals


@dataclasses.dataclass
class Reading:
    """One query: the signed distance of every robot geometry (or a lower
    bound of it, for geometry not read: `TouchReader.reading`) and the
    pairs (a list in the geometries' order), for the contacts."""

    distances: np.ndarray
    pairs: list


class TouchReader:
    """Reads one scene's robot geometry against its object.

    Args:
        scene: the scene (robot geometry, tactile regions, the object).
        region_names: the tactile regions, in order.
        contact_distance: a region touches within this of the object, m.
        object_config: the scenario's object (its exact geometry).

    Attributes:
        geometries: the robot's geometry ids: the tactile regions in order,
            then the robot's other collision geometry.
        regions: how many of them are tactile regions.
    """

    def __init__(self, scene, region_names, contact_distance: float, object_config):
        regions = [scene.region_geometry[name] for name in region_names]
        self.geometries = regions + [g for g in scene.robot_geometries if g not in regions]
        self.regions = len(regions)
        self._object = scene.object_geometry
        self._limit = contact_distance
        self._geometry = object_geometry(object_config)
        self._X_WO = object_pose(object_config)
        self._R_WO = self._X_WO.rotation().matrix()
        # A robot box against a cylinder is read from the exact geometry.
        self._cylinder = object_config if isinstance(self._geometry, CylinderGeometry) else None
        self._X_OW = self._X_WO.inverse()
        self._halves: list | None = None  # per geometry, a box's half extents (`_box_halves`)

    def reading(self, query, base: Reading | None = None, moving=None,
                travel=0.0) -> Reading:
        """Every geometry's signed distance in `query`, pair by pair; with
        `base` (a reading where only the `moving` geometries, a list of
        their indices, were elsewhere), the moving ones', the others' as in
        `base` less `travel` (per geometry: how far each can have moved
        since)."""
        if base is None:
            distances, pairs = np.empty(len(self.geometries)), [None] * len(self.geometries)
            indices = range(len(self.geometries))
        else:
            distances, pairs = base.distances - travel, base.pairs.copy()
            indices = moving
        geometries, target = self.geometries, self._object
        signed_distance = query.ComputeSignedDistancePairClosestPoints
        halves = self._box_halves(query)
        for i in indices:
            if halves[i] is not None:
                distances[i], pairs[i] = self._box_reading(query, i, halves[i])
                continue
            pair = signed_distance(geometries[i], target)
            distances[i] = pair.distance
            pairs[i] = pair
        return Reading(distances=distances, pairs=pairs)

    def _box_reading(self, query, i: int, half: tuple):
        """A robot box's signed distance to the cylinder and its pair (the
        contact, object frame, or the query's pair): the exact geometry's
        (`box_cylinder_distance`) between the cap planes; past one, the
        lesser of the query's and the exact lower bound; around the rim,
        where no bound is positive, the query's, unless the exact depth
        (`box_in_cylinder_depth`, which never under-states it) puts the box
        inside."""
        cylinder = self._cylinder
        X_WB = query.GetPoseInWorld(self.geometries[i])
        pose = self._X_OW.multiply(X_WB).GetAsMatrix34().tolist()
        exact = box_cylinder_distance(pose, (pose[0][3], pose[1][3], pose[2][3]), half,
                                      cylinder.radius, cylinder.length)
        if exact is not None and exact[1] is not None:
            return exact[0], exact[1:]
        pair = query.ComputeSignedDistancePairClosestPoints(self.geometries[i], self._object)
        if exact is not None:
            return min(pair.distance, exact[0]), pair
        depth = box_in_cylinder_depth(X_WB, np.array(half), self._X_WO, cylinder.radius,
                                      cylinder.length)
        return (-depth if depth > 0.0 else max(pair.distance, QUERY_MARGIN)), pair

    def _box_halves(self, query) -> list:
        """Per geometry, the half extents (a tuple) of a box read against the
        cylinder exactly; None for geometry that is not a box, and for every
        geometry when the object is no cylinder. Read once from the scene
        graph's inspector."""
        if self._halves is None:
            from pydrake.geometry import Box

            shapes = [query.inspector().GetShape(g) for g in self.geometries]
            self._halves = [tuple(0.5 * float(x) for x in shape.size())
                            if self._cylinder is not None and isinstance(shape, Box) else None
                            for shape in shapes]
        return self._halves

    def touch(self, reading: Reading) -> Touch:
        """What the regions feel in a reading."""
        d = reading.distances
        R, limit = self.regions, self._limit
        touching = (d[:R] >= QUERY_MARGIN) & (d[:R] <= limit)

        def contacts():
            positions, normals = np.zeros((R, 3)), np.zeros((R, 3))
            for i in np.flatnonzero(touching):
                positions[i], normals[i] = self._contact(reading.pairs[i])
            return positions, normals

        return Touch(touching=touching, inside=d[:R] < QUERY_MARGIN,
                     untracked=int(np.count_nonzero(d[R:] <= limit)),
                     blocked=bool(np.any(d < QUERY_MARGIN)), contacts=contacts)

    def _contact(self, pair) -> tuple[np.ndarray, np.ndarray]:
        """The contact of a touching pair: the witness on the object on the
        exact surface, and the surface's inward normal there nearest the
        query's closest-point direction (world); a pair read exactly is its
        contact already (object frame)."""
        if isinstance(pair, tuple):
            return self._X_WO.multiply(np.array(pair[0])), self._R_WO @ pair[1]
        if pair.id_B == self._object:
            p_O, toward_robot = pair.p_BCb, np.asarray(pair.nhat_BA_W)
        else:
            p_O, toward_robot = pair.p_ACa, -np.asarray(pair.nhat_BA_W)
        inward_W = -toward_robot
        if not np.all(np.isfinite(inward_W)):
            inward_W = np.zeros(3)
        p_O = np.asarray(p_O, dtype=float)[None, :]
        point, normal = self._geometry.surface_and_normals(
            p_O, (self._R_WO.T @ inward_W)[None, :])
        return self._X_WO.multiply(point[0]), self._R_WO @ normal[0]
