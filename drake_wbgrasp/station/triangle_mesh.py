"""A closed triangle mesh read from an OBJ file: the true surface of a mesh
object, in pure numpy (and scipy's Qhull for its convex hull).

What the project measures on a mesh object uses its own triangles, not
Drake's point queries (which take a mesh as its convex hull):
  - the nearest surface point and the inward normal of a sensed contact
    (`closest_points`: the nearest point of the nearest triangle, exact);
  - the signed distance of a point (`signed_distances`: negative inside; the
    sign from the angle-weighted pseudonormal of the nearest face, edge or
    vertex, Baerentzen & Aanaes 2005, exact for a closed, consistently wound
    mesh);
  - how deep a box reaches in (`box_depth`);
  - whether the mesh is convex (`is_convex`: its volume against its convex
    hull's).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

#: [ours] A mesh is convex when its volume is at least this fraction of its
#: convex hull's (0.1 % short: what rounding and a tessellated flat face
#: leave; a groove or a waist takes more).
CONVEX_VOLUME_RATIO = 0.999
#: [ours] `box_depth` measures the box's points within this of the mesh's
#: surface, m: more than every penetration bound (a trial's 3 mm, the hold
#: test's 5 mm).
CULL_MARGIN = 0.006


def read_obj(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), triangles (T, 3) of vertex indices) of an OBJ file;
    polygons are split into fans, other lines ignored.

    Raises:
        OSError: the file cannot be read.
        ValueError: a line does not parse, or there is no face.
    """
    vertices, triangles = [], []
    with open(path, encoding="utf-8", errors="replace") as stream:
        for number, line in enumerate(stream, start=1):
            words = line.split()
            if not words or words[0] not in ("v", "f"):
                continue
            try:
                if words[0] == "v":
                    vertices.append([float(w) for w in words[1:4]])
                    if len(vertices[-1]) != 3:
                        raise ValueError("a vertex needs 3 coordinates")
                    continue
                corners = [int(w.split("/")[0]) for w in words[1:]]
                if len(corners) < 3:
                    raise ValueError("a face needs 3 vertices")
                corners = [c - 1 if c > 0 else len(vertices) + c for c in corners]
                if min(corners) < 0 or max(corners) >= len(vertices):
                    raise ValueError("a face names a vertex not defined before it")
                triangles += [[corners[0], corners[k], corners[k + 1]]
                              for k in range(1, len(corners) - 1)]
            except ValueError as error:
                raise ValueError(f"line {number}: {error}") from None
    if not triangles:
        raise ValueError("no faces (an OBJ surface mesh has 'v' and 'f' lines)")
    return np.array(vertices, dtype=float), np.array(triangles, dtype=int)


def _corner_angles(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(T, 3) each triangle's interior angle at a, b and c, rad."""
    def angle(p, q, r):  # at p, between q - p and r - p
        u, v = q - p, r - p
        cosine = np.einsum("ij,ij->i", u, v) / np.maximum(
            np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-300)
        return np.arccos(np.clip(cosine, -1.0, 1.0))

    return np.column_stack([angle(a, b, c), angle(b, c, a), angle(c, a, b)])


class TriangleMesh:
    """A closed, consistently wound triangle mesh, its frame the OBJ's
    scaled (metres).

    Args:
        vertices: (V, 3), m.
        triangles: (T, 3) vertex indices, counter-clockwise seen from outside.

    Raises:
        ValueError: the mesh is not closed (an edge not shared by exactly two
            faces), not consistently wound, or wound inward.
    """

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray):
        self.vertices = np.asarray(vertices, dtype=float)
        self.triangles = np.asarray(triangles, dtype=int)
        a, b, c = (self.vertices[self.triangles[:, k]] for k in range(3))
        self._a, self._b, self._c = a, b, c
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        if np.any(area2 <= 1e-18):
            raise ValueError(f"{int(np.sum(area2 <= 1e-18))} faces have no area")
        self.face_normals = cross / area2[:, None]
        self._edge_normals = self._check_edges()
        self.volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
        if self.volume <= 0.0:
            raise ValueError("its faces wind inward (its volume is negative): an OBJ's "
                             "faces go counter-clockwise seen from outside")
        self.centroid = (np.einsum("i,ij->j", np.einsum("ij,ij->i", a, np.cross(b, c)),
                                   a + b + c) / 24.0) / self.volume
        vertex_normals = np.zeros_like(self.vertices)
        weighted = _corner_angles(a, b, c)[:, :, None] * self.face_normals[:, None, :]
        for k in range(3):
            np.add.at(vertex_normals, self.triangles[:, k], weighted[:, k])
        self._vertex_normals = vertex_normals
        centre = (a + b + c) / 3.0
        self._centres = centre
        self._radii = np.max([np.linalg.norm(p - centre, axis=1) for p in (a, b, c)], axis=0)
        self._low, self._high = self.vertices.min(axis=0), self.vertices.max(axis=0)

    def _check_edges(self) -> np.ndarray:
        """(T, 3, 3) the pseudonormal of each triangle's edges (ab, bc, ca):
        the sum of its two faces' normals."""
        directed = np.concatenate([self.triangles[:, [k, (k + 1) % 3]] for k in range(3)])
        faces = np.tile(np.arange(len(self.triangles)), 3)
        keys = np.sort(directed, axis=1)
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.ravel()
        if np.any(counts != 2):
            raise ValueError(f"not a closed surface: {int(np.sum(counts != 2))} edges are "
                             "not shared by exactly two faces")
        if len(np.unique(directed, axis=0)) != len(directed):
            raise ValueError("its faces are not consistently wound (an edge runs the same "
                             "way in both its faces)")
        order = np.argsort(inverse, kind="stable")
        first, second = order[0::2], order[1::2]
        other = np.empty(len(directed), dtype=int)
        other[first], other[second] = faces[second], faces[first]
        normals = self.face_normals[faces] + self.face_normals[other]
        return normals.reshape(3, len(self.triangles), 3).transpose(1, 0, 2)

    @functools.cached_property
    def hull_volume(self) -> float:
        """The volume of its convex hull (Qhull), m^3."""
        from scipy.spatial import ConvexHull

        return float(ConvexHull(self.vertices).volume)

    @property
    def is_convex(self) -> bool:
        """Whether its volume is at least CONVEX_VOLUME_RATIO of its hull's."""
        return self.volume >= CONVEX_VOLUME_RATIO * self.hull_volume

    def support(self, direction: np.ndarray) -> float:
        """max over the mesh of x . direction, m."""
        return float(np.max(self.vertices @ np.asarray(direction, dtype=float)))

    @functools.cached_property
    def _trees(self):
        """k-d trees of the vertices and of the triangles' centres (scipy)."""
        from scipy.spatial import cKDTree

        return cKDTree(self.vertices), cKDTree(self._centres)

    def _candidates(self, points: np.ndarray, max_distance: float):
        """(point index, triangle index) pairs that may hold each point's
        nearest surface point, and which points were looked at: a point's
        nearest surface point is no farther than its nearest vertex, so its
        triangle's centre is within that plus the triangle's radius. Points
        farther than max_distance from every vertex are left out."""
        vertex_tree, centre_tree = self._trees
        nearest_vertex, _ = vertex_tree.query(points)
        looked = np.flatnonzero(nearest_vertex <= max_distance)
        reach = nearest_vertex[looked] + self._radii.max()
        lists = centre_tree.query_ball_point(points[looked], reach) if len(looked) else []
        counts = np.array([len(faces) for faces in lists], dtype=int)
        point = np.repeat(looked, counts)
        face = np.concatenate(lists).astype(int) if counts.sum() else np.zeros(0, dtype=int)
        keep = np.linalg.norm(self._centres[face] - points[point], axis=1) <= (
            np.repeat(nearest_vertex[looked], counts) + self._radii[face])
        return point[keep], face[keep], looked

    def _nearest_pairs(self, p: np.ndarray, faces: np.ndarray):
        """For each (point, triangle) pair: the triangle's nearest point, its
        squared distance, and that feature's pseudonormal (not normalised)."""
        a, b, c = self._a[faces], self._b[faces], self._c[faces]
        n = self.face_normals[faces]
        q = p - np.einsum("ij,ij->i", p - a, n)[:, None] * n  # onto the face's plane
        v0, v1, v2 = b - a, c - a, q - a
        d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
        d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
        denominator = d00 * d11 - d01 ** 2
        v = (d11 * d20 - d01 * d21) / denominator
        w = (d00 * d21 - d01 * d20) / denominator
        inside = (v >= 0) & (w >= 0) & (v + w <= 1)
        best = q.copy()
        best_d2 = np.where(inside, np.einsum("ij,ij->i", p - q, p - q), np.inf)
        normal = n.copy()
        corners = self.triangles[faces]
        for k, (s, e) in enumerate(((a, b), (b, c), (c, a))):
            edge = e - s
            t = np.clip(np.einsum("ij,ij->i", p - s, edge) / np.einsum("ij,ij->i", edge, edge),
                        0.0, 1.0)
            x = s + t[:, None] * edge
            d2 = np.einsum("ij,ij->i", p - x, p - x)
            closer = (d2 < best_d2) & ~inside
            best[closer], best_d2[closer] = x[closer], d2[closer]
            feature = np.where((t <= 0.0)[:, None], self._vertex_normals[corners[:, k]],
                               np.where((t >= 1.0)[:, None],
                                        self._vertex_normals[corners[:, (k + 1) % 3]],
                                        self._edge_normals[faces, k]))
            normal[closer] = feature[closer]
        return best, best_d2, normal

    def closest_points(self, points: np.ndarray, max_distance: float = np.inf):
        """Each point's nearest surface point, its signed distance (negative
        inside) and the surface's unit inward normal there (the nearest
        feature's pseudonormal): ((n, 3), (n,), (n, 3)); NaN for a point
        farther than max_distance from every vertex.

        Args:
            points: (n, 3) in the mesh frame, m.
            max_distance: the points to measure, m (see above).
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
        nearest = np.full(points.shape, np.nan)
        distance = np.full(len(points), np.nan)
        inward = np.full(points.shape, np.nan)
        point, face, _ = self._candidates(points, max_distance)
        if len(point) == 0:
            return nearest, distance, inward
        best, d2, normal = self._nearest_pairs(points[point], face)
        order = np.lexsort((d2, point))
        first = order[np.r_[True, point[order][1:] != point[order][:-1]]]
        rows = point[first]
        nearest[rows] = best[first]
        offset = points[rows] - best[first]
        sign = np.where(np.einsum("ij,ij->i", offset, normal[first]) < 0.0, -1.0, 1.0)
        distance[rows] = sign * np.sqrt(d2[first])
        unit = normal[first] / np.maximum(np.linalg.norm(normal[first], axis=1), 1e-300)[:, None]
        inward[rows] = -unit
        return nearest, distance, inward

    def faces_near(self, point: np.ndarray, distance: float) -> np.ndarray:
        """The triangles within `distance` of a point (exact), indices."""
        point = np.asarray(point, dtype=float)
        _, centre_tree = self._trees
        faces = np.array(centre_tree.query_ball_point(point, distance + self._radii.max()),
                         dtype=int)
        if len(faces) == 0:
            return faces
        _, d2, _ = self._nearest_pairs(np.tile(point, (len(faces), 1)), faces)
        return faces[d2 <= distance ** 2]

    def signed_distances(self, points: np.ndarray, max_distance: float = np.inf
                         ) -> np.ndarray:
        """(n,) each point's signed distance to the surface, negative inside,
        m (NaN past max_distance, see closest_points)."""
        return self.closest_points(points, max_distance)[1]

    def box_depth(self, X_MB, half_extents, box_points: np.ndarray) -> float:
        """How deep (m) a box (pose X_MB in the mesh frame, these half
        extents) reaches into the mesh; 0 if it does not.

        [ours] The larger of two exact measures: the deepest of
        `box_points` (the box's vertices and points along its edges, box
        frame: signed distance to the true triangles), and the deepest mesh
        vertex inside the box (its distance to the box's nearest face). A box
        face pressed on the surface is caught by the second (a flat triangle
        reaches deepest into a face at a vertex), a box corner or edge
        poking in by the first. Both are exact while the box reaches in less
        than the object is thick there (the deepest point then lies on the
        box's surface); a box the object passes through is reported less
        deep than it is (past 3 mm: tests/test_objects.py), which the watch,
        seeing a penetration grow tick by tick, flags on its way. Box points
        outside the mesh's bounding box
        (outside the mesh) or farther than CULL_MARGIN from its surface are
        left out.
        """
        half = np.asarray(half_extents, dtype=float)
        R, p = X_MB.rotation().matrix(), X_MB.translation()
        points = box_points @ R.T + p
        # Outside the mesh's bounding box is outside the mesh.
        points = points[np.all((points >= self._low) & (points <= self._high), axis=1)]
        # A point within CULL_MARGIN of the surface is within that plus a
        # triangle's radius of a vertex.
        distances = self.signed_distances(points, CULL_MARGIN + float(self._radii.max()))
        inside_points = distances[np.isfinite(distances)]
        deepest_point = max(0.0, -float(inside_points.min())) if len(inside_points) else 0.0
        in_box = (self.vertices - p) @ R  # the mesh's vertices in the box frame
        inside = np.all(np.abs(in_box) < half, axis=1)
        deepest_vertex = float(np.min(half - np.abs(in_box[inside]), axis=1).max()) \
            if inside.any() else 0.0
        return max(deepest_point, deepest_vertex)


@functools.lru_cache(maxsize=8)
def load_mesh(path: str, scale: float = 1.0) -> TriangleMesh:
    """The mesh of an OBJ file, scaled (cached per path and scale).

    Raises:
        OSError: the file cannot be read.
        ValueError: it does not parse, or is not a closed, outward-wound mesh.
    """
    vertices, triangles = read_obj(path)
    return TriangleMesh(vertices * float(scale), triangles)
