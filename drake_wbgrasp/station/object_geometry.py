"""The true object's geometry, for setting up a trial and checking its
physics: never the controller's knowledge.

`object_geometry(config)` gives each shape of `objects` the same methods,
in the object frame O unless said:
  - `top_height(d)`: how far the object reaches from O's origin along a
    unit direction (its support; the start pose puts the palm above it);
  - `seat_radius(across)`: the radius the palm's seat point is found for
    (`trial.palm_seat_point`): a cylinder's, capsule's or sphere's radius;
    for a box or a mesh half its bounding width across the palm;
  - `length_scale`: half its smallest bounding-box extent (a round shape's
    radius), the length torques are divided by in the grasp quality;
  - `nearest_surface(p)`: each point's nearest surface point and the inward
    normal there;
  - `true_normals(p, n)`: the true inward normal at each sensed point p
    nearest the sensed normal n (outcome.true_contacts): on a smooth shape
    the nearest point's; on a box or a mesh the nearest normal of the cone
    of the faces within NORMAL_TOLERANCE of p (at an edge a contact admits
    every normal between its faces', and one face's alone is not its
    normal);
  - `normal_errors_deg(p, n)`: how far each sensed normal n (at sensed
    point p) is from the true surface's inward normal: on a smooth shape
    (cylinder side, sphere, capsule) from the nearest point's; on a box or a
    mesh from the nearest normal the surface has within NORMAL_TOLERANCE
    of p (the cone of the faces there: at an edge, where a tactile patch
    spans two faces, every normal between theirs is true);
  - `box_depth(X_WB, half_extents, X_WO)`: how deep a box (the robot's
    tactile and link geometry) reaches into the object, world poses: exact
    for every primitive, sampled exactly for a mesh (`triangle_mesh`);
  - `drake_shape()`: the pydrake Shape the scene registers.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Mesh, Sphere
from pydrake.math import RigidTransform, RollPitchYaw

from drake_wbgrasp.scenario import objects
from drake_wbgrasp.station import object_files
from drake_wbgrasp.station.box_cylinder import nearest_to_axis

#: The signs of a box's 8 vertices about its centre (x slowest, z fastest).
BOX_VERTEX_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)],
                            dtype=float)
#: The 12 edges of a box: vertex pairs that differ in one coordinate.
BOX_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8)
                      if np.count_nonzero(BOX_VERTEX_SIGNS[i] != BOX_VERTEX_SIGNS[j]) == 1])
#: [ours] A mesh's box depth samples each box edge at most this far apart, m.
EDGE_SAMPLE_SPACING = 0.001
#: [ours] On a box or a mesh a sensed normal is judged against the normals
#: the surface has within this of the sensed point, m (the tactile checks'
#: position tolerance).
NORMAL_TOLERANCE = 0.002


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise angles between unit vectors, degrees."""
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def _cone_projection(normal: np.ndarray, generators: np.ndarray) -> tuple[np.ndarray, float]:
    """The projection of `normal` on the convex cone spanned by the rows of
    `generators` (scipy's non-negative least squares) and its length."""
    from scipy.optimize import nnls

    generators = np.asarray(generators, dtype=float)
    weights, _ = nnls(generators.T, np.asarray(normal, dtype=float))
    nearest = weights @ generators
    return nearest, float(np.linalg.norm(nearest))


def angle_to_cone_deg(normal: np.ndarray, generators: np.ndarray) -> float:
    """The angle (degrees) from a unit vector to the convex cone spanned by
    the rows of `generators` (0 inside it): to its projection on the cone."""
    nearest, length = _cone_projection(normal, generators)
    if length < 1e-12:
        return 90.0 + float(np.degrees(np.arcsin(min(1.0, float(np.linalg.norm(normal))))))
    return float(np.degrees(np.arccos(np.clip(normal @ nearest / length, -1.0, 1.0))))


def nearest_in_cone(normal: np.ndarray, generators: np.ndarray) -> np.ndarray:
    """The unit vector of the convex cone spanned by the rows of
    `generators` nearest `normal` (its projection on the cone, normalised);
    the generator nearest it if the projection vanishes (normal pointing
    away from the whole cone)."""
    nearest, length = _cone_projection(normal, generators)
    if length < 1e-12:
        generators = np.asarray(generators, dtype=float)
        return generators[int(np.argmax(generators @ normal))]
    return nearest / length


def box_vertices(half_extents) -> np.ndarray:
    """(8, 3) the vertices of a box with these half extents, in its frame."""
    return BOX_VERTEX_SIGNS * np.asarray(half_extents, dtype=float)


def box_edge_points(half_extents, spacing: float = EDGE_SAMPLE_SPACING) -> np.ndarray:
    """The box's vertices and points along its 12 edges at most `spacing`
    apart, in its frame."""
    corners = box_vertices(half_extents)
    points = [corners]
    for i, j in BOX_EDGES:
        count = int(np.ceil(np.linalg.norm(corners[j] - corners[i]) / spacing))
        t = np.linspace(0.0, 1.0, count + 1)[1:-1, None]
        points.append(corners[i] + t * (corners[j] - corners[i]))
    return np.concatenate(points)


def object_pose(config) -> RigidTransform:
    """X_WO of the scenario's object."""
    return RigidTransform(RollPitchYaw(np.radians(config.rpy_deg)), config.position)


def box_in_cylinder_depth(X_WB, half_extents: np.ndarray, X_WC, radius: float,
                          length: float = math.inf) -> float:
    """How deep (m) a box reaches into a cylinder of the given length (along
    its frame's z, centred on its origin; infinite if not given): 0 if it
    does not reach in.

    The part of the box between the two end-cap planes is a convex
    polyhedron whose vertices are the box's vertices between them and the
    crossings of its 12 edges with them; its least distance from the axis
    (`box_cylinder.nearest_to_axis`; the axis passing through the box is not
    a case here: it would mean a depth of a whole radius) less the radius is
    how deep the box reaches below the curved side. A point's depth in
    the cylinder is the lesser of its depths below the side and below the
    nearer cap, so the result, the lesser of the deepest below the side and
    the deepest below a cap, is exact where one point is deepest in both
    (away from the caps: the side's depth) and never under-states.

    [ours] The logger's penetration watch uses this for the robot's boxes
    against the cylinder instead of the scene graph's point-pair depth,
    which for box-cylinder pairs (FCL's GJK/EPA) can jump: 3.06 mm reported
    where the box reaches 1.03 mm in, in a step where the box hardly moved.
    Without the caps it reported a fingertip reaching past a cap 3.17 mm
    "in" while its contact carried no force.
    """
    vertices = X_WB.multiply(box_vertices(half_extents).T).T - X_WC.translation()
    axis = X_WC.rotation().col(2)
    along = vertices @ axis
    half = 0.5 * length
    if math.isfinite(half):
        points = [vertices[np.abs(along) <= half]]
        for cap in (-half, half):
            i, j = BOX_EDGES[:, 0], BOX_EDGES[:, 1]
            crossing = (along[i] - cap) * (along[j] - cap) < 0.0
            if crossing.any():
                i, j = i[crossing], j[crossing]
                t = (cap - along[i]) / (along[j] - along[i])
                points.append(vertices[i] + t[:, None] * (vertices[j] - vertices[i]))
        vertices = np.concatenate(points)
        if len(vertices) == 0:
            return 0.0
        along = vertices @ axis
    distance, _ = nearest_to_axis(vertices, axis)
    below_side = radius - distance
    if not math.isfinite(half):
        return max(0.0, below_side)
    below_cap = half - (0.0 if along.min() <= 0.0 <= along.max() else np.abs(along).min())
    return max(0.0, min(below_side, float(below_cap)))


def box_in_box_depth(X_OB: RigidTransform, half_B, half_O) -> float:
    """How deep (m) box B (pose X_OB in the frame of box O, centred on its
    origin) reaches into box O: the largest depth below O's nearest face of
    a point of B, max over u in B of min_i (h_i - |x_i(u)|), a linear
    program (scipy's HiGHS) in u and the depth; exact."""
    from scipy.optimize import linprog

    R, p = X_OB.rotation().matrix(), X_OB.translation()
    half_B, half_O = np.asarray(half_B, dtype=float), np.asarray(half_O, dtype=float)
    # sign * (p_i + R_i u) + s <= h_i for each face of O; maximise s.
    A = np.vstack([np.column_stack([sign * R, np.ones(3)]) for sign in (1.0, -1.0)])
    b = np.concatenate([half_O - p, half_O + p])
    bounds = [(-h, h) for h in half_B] + [(None, None)]
    result = linprog(np.array([0.0, 0.0, 0.0, -1.0]), A_ub=A, b_ub=b, bounds=bounds,
                     method="highs")
    return max(0.0, float(-result.fun)) if result.status == 0 else 0.0


def _distance_to_box(point: np.ndarray, half: np.ndarray) -> float:
    return float(np.linalg.norm(point - np.clip(point, -half, half)))


def box_to_segment_distance(a_B: np.ndarray, b_B: np.ndarray, half) -> float:
    """The least distance (m) between the segment a-b and a box centred on
    its frame's origin (both in the box frame): the distance to the box is
    convex along the segment, so a golden-section search finds its minimum
    (to 1e-15 of the segment's length)."""
    half = np.asarray(half, dtype=float)
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    lo, hi = 0.0, 1.0
    x1, x2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    f1 = _distance_to_box(a_B + x1 * (b_B - a_B), half)
    f2 = _distance_to_box(a_B + x2 * (b_B - a_B), half)
    for _ in range(75):
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - ratio * (hi - lo)
            f1 = _distance_to_box(a_B + x1 * (b_B - a_B), half)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + ratio * (hi - lo)
            f2 = _distance_to_box(a_B + x2 * (b_B - a_B), half)
    ends = (_distance_to_box(a_B, half), _distance_to_box(b_B, half))
    return min(f1, f2, *ends)


class _Round:
    """Shared by the shapes with a radius (smooth but for a cylinder's rims)."""

    def seat_radius(self, across: np.ndarray) -> float:
        return self.config.radius

    def normal_errors_deg(self, p_O: np.ndarray, n_O: np.ndarray) -> np.ndarray:
        return _angles_deg(self.nearest_surface(p_O)[1], n_O)

    def true_normals(self, p_O: np.ndarray, n_O: np.ndarray) -> np.ndarray:
        return self.nearest_surface(p_O)[1]

    def surface_and_normals(self, p_O: np.ndarray, n_O: np.ndarray):
        """(nearest_surface's points, true_normals) of the same points, in
        one pass (the true normal is the nearest point's)."""
        return self.nearest_surface(p_O)


class _Faceted:
    """Shared by the shapes with faces (box, mesh): a sensed normal is judged
    against, and the true normal taken from, the cone of the inward normals
    of the faces within NORMAL_TOLERANCE of the sensed point
    (`normal_cone(p)`)."""

    def normal_errors_deg(self, p_O: np.ndarray, n_O: np.ndarray) -> np.ndarray:
        return np.array([angle_to_cone_deg(n, self.normal_cone(p))
                         for p, n in zip(np.atleast_2d(p_O), np.atleast_2d(n_O))])

    def true_normals(self, p_O: np.ndarray, n_O: np.ndarray) -> np.ndarray:
        return np.array([nearest_in_cone(n, self.normal_cone(p))
                         for p, n in zip(np.atleast_2d(p_O), np.atleast_2d(n_O))])

    def surface_and_normals(self, p_O: np.ndarray, n_O: np.ndarray):
        """(nearest_surface's points, true_normals) of the same points."""
        return self.nearest_surface(p_O)[0], self.true_normals(p_O, n_O)


class CylinderGeometry(_Round):
    """A cylinder along O's z."""

    def __init__(self, config: objects.Cylinder):
        self.config = config
        self.length_scale = 0.5 * min(2.0 * config.radius, config.length)
        self.centroid = np.zeros(3)

    def top_height(self, direction: np.ndarray) -> float:
        """Across the axis (the start's top is), the side is one radius out."""
        c = self.config
        if abs(direction[2]) < 1e-6:
            return c.radius
        return c.radius * math.hypot(direction[0], direction[1]) + 0.5 * c.length * abs(
            direction[2])

    def nearest_surface(self, p_C: np.ndarray):
        c = self.config
        points, normals = [], []
        for p in p_C:
            radial = np.array([p[0], p[1], 0.0])
            rho = float(np.linalg.norm(radial))
            u = radial / rho if rho > 1e-12 else np.array([1.0, 0.0, 0.0])
            side = np.array([*(c.radius * u[:2]), np.clip(p[2], -c.length / 2, c.length / 2)])
            cap_z = math.copysign(c.length / 2, p[2])
            cap = np.array([*(min(rho, c.radius) * u[:2]), cap_z])
            if np.linalg.norm(p - side) <= np.linalg.norm(p - cap):
                points.append(side)
                normals.append(-np.array([u[0], u[1], 0.0]))
            else:
                points.append(cap)
                normals.append(np.array([0.0, 0.0, -math.copysign(1.0, p[2])]))
        return np.array(points), np.array(normals)

    def box_depth(self, X_WB, half_extents, X_WO) -> float:
        return box_in_cylinder_depth(X_WB, half_extents, X_WO, self.config.radius,
                                     self.config.length)

    def drake_shape(self):
        return Cylinder(self.config.radius, self.config.length)


class CapsuleGeometry(_Round):
    """A capsule along O's z: the points within radius of the segment
    z in [-length/2, length/2]."""

    def __init__(self, config: objects.Capsule):
        self.config = config
        self.length_scale = config.radius
        self.centroid = np.zeros(3)

    def top_height(self, direction: np.ndarray) -> float:
        return self.config.radius + 0.5 * self.config.length * abs(direction[2])

    def _axis_points(self, p: np.ndarray) -> np.ndarray:
        half = 0.5 * self.config.length
        return np.column_stack([np.zeros(len(p)), np.zeros(len(p)),
                                np.clip(p[:, 2], -half, half)])

    def nearest_surface(self, p_O: np.ndarray):
        axis = self._axis_points(p_O)
        outward = _unit_rows(p_O - axis)
        return axis + self.config.radius * outward, -outward

    def box_depth(self, X_WB, half_extents, X_WO) -> float:
        X_BO = X_WB.inverse().multiply(X_WO)
        half = 0.5 * self.config.length
        a, b = (X_BO.multiply(np.array([0.0, 0.0, z])) for z in (-half, half))
        return max(0.0, self.config.radius - box_to_segment_distance(a, b, half_extents))

    def drake_shape(self):
        return Capsule(self.config.radius, self.config.length)


class SphereGeometry(_Round):
    """A sphere centred on O's origin."""

    def __init__(self, config: objects.Sphere):
        self.config = config
        self.length_scale = config.radius
        self.centroid = np.zeros(3)

    def top_height(self, direction: np.ndarray) -> float:
        return self.config.radius

    def nearest_surface(self, p_O: np.ndarray):
        outward = _unit_rows(p_O)
        return self.config.radius * outward, -outward

    def box_depth(self, X_WB, half_extents, X_WO) -> float:
        centre = X_WB.inverse().multiply(X_WO.translation())
        return max(0.0, self.config.radius - _distance_to_box(
            centre, np.asarray(half_extents, dtype=float)))

    def drake_shape(self):
        return Sphere(self.config.radius)


class BoxGeometry(_Faceted):
    """A box centred on O's origin, its sizes along O's axes."""

    def __init__(self, config: objects.Box):
        self.config = config
        self.half = 0.5 * np.asarray(config.size, dtype=float)
        self.length_scale = float(self.half.min())
        self.centroid = np.zeros(3)

    def top_height(self, direction: np.ndarray) -> float:
        return float(np.abs(direction) @ self.half)

    def seat_radius(self, across: np.ndarray) -> float:
        return self.top_height(across)

    def nearest_surface(self, p_O: np.ndarray):
        """Outside, the box's nearest point (the normal from it to the
        point, reversed); inside or on it, the nearest face's point."""
        points, normals = [], []
        for p in np.atleast_2d(p_O):
            outside = np.maximum(np.abs(p) - self.half, 0.0)
            if np.linalg.norm(outside) > 1e-9:
                nearest = np.clip(p, -self.half, self.half)
                normals.append(-(p - nearest) / np.linalg.norm(p - nearest))
                points.append(nearest)
                continue
            face = int(np.argmax(np.abs(p) - self.half))
            sign = 1.0 if p[face] >= 0.0 else -1.0
            nearest = p.copy()
            nearest[face] = sign * self.half[face]
            normal = np.zeros(3)
            normal[face] = -sign
            points.append(nearest)
            normals.append(normal)
        return np.array(points), np.array(normals)

    def normal_cone(self, p: np.ndarray) -> np.ndarray:
        """The inward normals of the faces within NORMAL_TOLERANCE of p (the
        nearest face's if none is), rows."""
        faces = []
        for axis in range(3):
            for sign in (1.0, -1.0):
                point = np.clip(p, -self.half, self.half)
                point[axis] = sign * self.half[axis]  # the face's nearest point
                if np.linalg.norm(p - point) <= NORMAL_TOLERANCE:
                    faces.append(-sign * np.eye(3)[axis])
        if not faces:
            faces = [self.nearest_surface(p[None, :])[1][0]]
        return np.array(faces)


    def box_depth(self, X_WB, half_extents, X_WO) -> float:
        return box_in_box_depth(X_WO.inverse().multiply(X_WB), half_extents, self.half)

    def drake_shape(self):
        return Box(*self.config.size)


class MeshGeometry(_Faceted):
    """A closed triangle mesh (`triangle_mesh.TriangleMesh`) in O."""

    def __init__(self, config: objects.Mesh):
        self.config = config
        self.mesh = object_files.load_object_mesh(config)
        low, high = self.mesh.vertices.min(axis=0), self.mesh.vertices.max(axis=0)
        self.length_scale = float(0.5 * np.min(high - low))
        self.centroid = self.mesh.centroid
        self._box_points: dict = {}

    def top_height(self, direction: np.ndarray) -> float:
        return self.mesh.support(direction)

    def seat_radius(self, across: np.ndarray) -> float:
        return 0.5 * (self.mesh.support(across) + self.mesh.support(-np.asarray(across)))

    def nearest_surface(self, p_O: np.ndarray):
        nearest, _, inward = self.mesh.closest_points(p_O)
        return nearest, inward

    def normal_cone(self, p: np.ndarray) -> np.ndarray:
        """The inward normals of the triangles within NORMAL_TOLERANCE of p
        (the nearest point's if none is), rows."""
        faces = self.mesh.faces_near(p, NORMAL_TOLERANCE)
        return (-self.mesh.face_normals[faces] if len(faces)
                else self.nearest_surface(p[None, :])[1])


    def box_depth(self, X_WB, half_extents, X_WO) -> float:
        key = tuple(np.asarray(half_extents, dtype=float))
        if key not in self._box_points:
            self._box_points[key] = box_edge_points(half_extents)
        return self.mesh.box_depth(X_WO.inverse().multiply(X_WB), half_extents,
                                   self._box_points[key])

    def drake_shape(self):
        return Mesh(object_files.resolve_url(self.config.url), self.config.scale)


def _unit_rows(v: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(v, axis=1)
    fallback = np.tile([1.0, 0.0, 0.0], (len(v), 1))
    return np.where((norms > 1e-12)[:, None], v / np.maximum(norms, 1e-300)[:, None], fallback)


_GEOMETRIES = {objects.Cylinder: CylinderGeometry, objects.Box: BoxGeometry,
               objects.Sphere: SphereGeometry, objects.Capsule: CapsuleGeometry,
               objects.Mesh: MeshGeometry}


def object_geometry(config):
    """The geometry of a scenario's object (`objects.ObjectConfig`)."""
    return _GEOMETRIES[type(config)](config)
