"""Exact geometry of a box against a cylinder's side: how near a box comes
to the axis, and from it the box's signed distance to the cylinder, its
nearest point on the surface and the inward normal there.

A convex polyhedron projects along the axis onto a convex polygon, the hull
of its projected vertices. Every segment between two of them lies in that
hull and its boundary is made of such segments, so the least distance from
the axis to the polygon, when the axis passes outside it, is the least over
those segments. A box whose every point lies between the end-cap planes has
its nearest point to the cylinder where it comes nearest the axis, and that
point's distance to the cylinder is its distance from the axis less the
radius: exact, with no iteration and no tolerance.

[ours] The kinematic world reads this for every robot box against a
cylinder (`touch.TouchReader`) instead of Drake's box-cylinder signed
distance (FCL's GJK), which was found 0.13-0.14 mm off near contact and, once,
13.5 mm off 2.9 mm from it (16.4 mm reported): a guard that trusted it let
the palm's finger-base pad 1.9 mm into the cylinder (docs/kinematic.md,
"Inside the object").
"""

from __future__ import annotations

import math

import numpy as np

#: Pairs (i < j) of a set of n points, kept per n (read only).
_PAIRS: dict[int, np.ndarray] = {}


def point_pairs(n: int) -> np.ndarray:
    """(P, 2) every pair (i < j) among n points; one pair (0, 0) for one
    point. Kept per n (read only): the watches ask every tick."""
    pairs = _PAIRS.get(n)
    if pairs is None:
        pairs = np.array(np.triu_indices(n, 1)).T if n > 1 else np.zeros((1, 2), dtype=int)
        pairs.flags.writeable = False
        _PAIRS[n] = pairs
    return pairs


def nearest_to_axis(points: np.ndarray, axis: np.ndarray) -> tuple[float, np.ndarray]:
    """Of the convex hull of `points` ((n, 3), relative to a point on the
    axis), the least distance to the axis (a unit vector) and a point of the
    hull at that distance, when the axis passes outside the hull's
    projection (inside it, the distance is not the hull's: the callers rule
    that case out). Ties (a face parallel to the axis) go to the first pair
    of points in order."""
    along = points @ axis
    radial = points - np.outer(along, axis)  # perpendicular to the axis
    pairs = point_pairs(len(points))
    a, b = radial[pairs[:, 0]], radial[pairs[:, 1]]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(-np.einsum("ij,ij->i", a, ab) / np.maximum(length2, 1e-300), 0.0, 1.0)
    nearest = a + t[:, None] * ab
    distance2 = np.einsum("ij,ij->i", nearest, nearest)
    k = int(np.argmin(distance2))
    i, j = pairs[k]
    return float(np.sqrt(distance2[k])), points[i] + t[k] * (points[j] - points[i])


#: Below this squared length (m²) a box axis's projection across the
#: cylinder's axis is taken as none: that axis is parallel to the cylinder's.
_POINT = 1e-24
#: Two projected box axes whose sine of the angle between them is below this
#: are taken as parallel: their edges of the projected polygon merge.
_PARALLEL = 1e-12


def box_side_distance(R_CB, p_CB, half, radius: float):
    """The exact signed distance (m) of a box to the *infinite* cylinder of
    this radius about C's z axis, given the box's pose in C (R_CB as 3
    rows, p_CB; plain floats, not arrays: this is read for every box near
    the object at every check) and its half extents; with the box's nearest
    point projected on the side and the side's inward normal there (both in
    C). None where the axis passes through the box or within half a
    radius of it.

    Seen along the axis, the box is a zonotope: its centre plus the sum of
    s_k g_k, s_k in [-1, 1], g_k its k-th half axis projected across the
    axis. Its boundary is made of edges parallel to the g_k, on either side
    of the centre. The edge along g_k on the side of normal n lies at the
    sum over the other axes of sign(n . g_j) g_j (axes parallel to g_k
    lengthen it; an axis parallel to the cylinder's is no generator, and its
    s_k = 0 puts the contact in the middle of the box's extent along the
    axis). The axis's nearest point on the boundary is on an edge whose
    support line the axis lies beyond (or on), and of g_k's two edges only
    the one on the axis's side can be that edge: three edges are read. The
    axis lies outside the zonotope when it is beyond one of them.
    """
    (a0, a1, a2, px), (b0, b1, b2, py), (c0, c1, c2, pz) = (
        (*R_CB[0][:3], p_CB[0]), (*R_CB[1][:3], p_CB[1]), (*R_CB[2][:3], p_CB[2]))
    h0, h1, h2 = half
    gx, gy = (a0 * h0, a1 * h1, a2 * h2), (b0 * h0, b1 * h1, b2 * h2)
    gz = (c0 * h0, c1 * h1, c2 * h2)
    live = [k for k in (0, 1, 2) if gx[k] * gx[k] + gy[k] * gy[k] > _POINT]
    norms = [math.hypot(gx[k], gy[k]) for k in (0, 1, 2)]
    qx, qy = -px, -py  # the axis, from the box's centre
    outside, best, best_s = False, math.inf, None
    for k in live:
        ax, ay, norm_k = gx[k], gy[k], norms[k]
        reach = ax * qy - ay * qx  # n . q for n = (-ay, ax), g_k turned a quarter
        side = 1.0 if reach >= 0.0 else -1.0
        s = [0.0, 0.0, 0.0]  # the edge's centre: the other axes' signs
        along, support, Gx, Gy = [(k, 1.0)], 0.0, ax, ay
        for j in live:
            if j == k:
                continue
            c = ax * gy[j] - ay * gx[j]  # n . g_j
            if abs(c) <= _PARALLEL * norm_k * norms[j]:
                sign = 1.0 if ax * gx[j] + ay * gy[j] >= 0.0 else -1.0
                along.append((j, sign))
                Gx, Gy = Gx + sign * gx[j], Gy + sign * gy[j]
            else:
                s[j] = side if c > 0.0 else -side
                support += abs(c)
        if side * reach > support:
            outside = True
        ex = s[0] * gx[0] + s[1] * gx[1] + s[2] * gx[2]
        ey = s[0] * gy[0] + s[1] * gy[1] + s[2] * gy[2]
        t = ((qx - ex) * Gx + (qy - ey) * Gy) / (Gx * Gx + Gy * Gy)
        t = -1.0 if t < -1.0 else (1.0 if t > 1.0 else t)
        dx, dy = ex + t * Gx - qx, ey + t * Gy - qy
        d2 = dx * dx + dy * dy
        if d2 < best:
            for j, sign in along:
                s[j] = t * sign
            best, best_s = d2, s
    if not outside or best_s is None:
        return None
    distance, s = math.sqrt(best), best_s
    if distance < 0.5 * radius:
        return None
    x = px + s[0] * gx[0] + s[1] * gx[1] + s[2] * gx[2]
    y = py + s[0] * gy[0] + s[1] * gy[1] + s[2] * gy[2]
    z = pz + s[0] * gz[0] + s[1] * gz[1] + s[2] * gz[2]
    ux, uy = x / distance, y / distance
    return distance - radius, (radius * ux, radius * uy, z), (-ux, -uy, 0.0)


def box_cylinder_distance(R_CB, p_CB, half, radius: float, length: float):
    """A box's signed distance (m) to the finite cylinder (C's z its axis,
    centred), and the contact on the side (point and inward normal, in C)
    where the side is nearest, from `box_side_distance`:

    - the box between the end-cap planes: exact, with the contact;
    - the box reaching past a cap plane: a lower bound, the larger of its
      distances to the infinite cylinder and to the slab between the cap
      planes (the finite cylinder lies in both; the bound is exact where the
      side or a cap face is nearest, and under the truth near the rim), with
      no contact, when that bound is positive.

    None otherwise: the axis through the box or within half a radius of it,
    or the box around the rim with neither bound positive (the caller reads
    it another way).
    """
    h0, h1, h2 = half
    c0, c1, c2 = R_CB[2][:3]
    reach_z = abs(c0) * h0 + abs(c1) * h1 + abs(c2) * h2
    half_length = 0.5 * length
    beyond = abs(p_CB[2]) - reach_z - half_length  # to the slab between the caps
    side = box_side_distance(R_CB, p_CB, half, radius)
    if side is None:
        return (beyond, None, None) if beyond > 0.0 else None
    distance, point, normal = side
    if abs(p_CB[2]) + reach_z <= half_length:
        return distance, point, normal
    bound = max(distance, beyond)
    return (bound, None, None) if bound > 0.0 else None
