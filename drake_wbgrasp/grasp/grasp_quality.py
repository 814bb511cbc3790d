"""Grasp quality from contacts: force closure and the Ferrari-Canny epsilon.

Pure numpy and scipy (no Drake), so that it can be tested alone and used on
sensed or true contacts alike. It judges a grasp the way the grasp-analysis
literature does (Ferrari & Canny 1992; Miller & Allen's GraspIt; Dex-Net;
FRoGGeR), which the paper [Platt, Fagg & Grupen 2003] does not: the paper
only asks for zero net force and moment under unit normal forces.

Conventions [ours, stated because the literature varies]:
  * ``positions`` (k, 3) are contact points p_i and ``normals`` (k, 3) unit
    contact normals n_i, both in one frame (the world's, here); n_i points
    from the robot INTO the object (the force a contact can push with), as
    in `grasp_math`.
  * Coulomb friction with coefficient mu, its cone linearised by ``edges``
    edges (default 8): f_ik = n_i + mu (cos(theta_k) t1_i + sin(theta_k) t2_i),
    theta_k = 2 pi k / edges, with (t1_i, t2_i) an orthonormal basis of the
    tangent plane (`tangent_basis`). Every edge has a UNIT NORMAL COMPONENT
    (|f_ik| = sqrt(1 + mu^2)), as in Dex-Net (contacts.py friction_cone);
    FRoGGeR scales its edges to unit length instead, which scales every
    wrench, and so epsilon, by 1 / sqrt(1 + mu^2). With mu = 0 each contact
    has one edge, its normal.
  * The wrench of a force f at p is w = (f, (p - c) x f / L): torque about a
    stated point c divided by a stated length L (for example the object's
    centroid and its largest radius), so that force and torque share a unit
    (N) and a 6-D ball means something.
  * L1 (Ferrari-Canny Q_1, GraspIt's L1 grasp wrench space): the convex hull
    of the union of all primitive wrenches, i.e. the wrenches that contact
    forces whose normal components sum to 1 can make. (The set for a sum
    <= 1 adds the origin; the two are the same set when the grasp is in
    force closure, and the signed distance below is then the same.)
  * L-infinity (Q_inf): the Minkowski sum over contacts of conv({0} U {w_ik}),
    the wrenches that forces with each normal component in [0, 1] can make.
    It contains the L1 set (so eps_inf >= eps_1) and always contains the
    origin, on its boundary unless in force closure (so eps_inf = 0 then).
  * epsilon: the signed distance from the origin to the boundary of the
    set, positive inside: the radius of the largest ball about the origin
    inside the hull when in force closure; for L1 otherwise minus the
    distance from the origin to the hull (0 when the origin lies on the
    hull, or in a hull of fewer than 6 dimensions).

How they are computed:
  * Force closure: the origin strictly inside the convex hull of the
    primitive wrenches (scipy.spatial.ConvexHull, Qhull, in 6-D): every
    facet's offset below -tolerance. A set spanning fewer than 6 dimensions
    (Qhull's "initial simplex is flat", or fewer than 7 points) cannot hold
    the origin strictly inside: QhullError means not in force closure (no
    joggling, 'QJ', which would invent a thin hull).
  * eps_1 inside: the least distance from the origin to a facet's plane,
    min(-b) over the hull's facets n.x + b <= 0 (FRoGGeR computes it so,
    frogger/metrics.py ferrari_canny_L1; Dex-Net takes the least distance
    to each facet's simplex by a QP, dexnet/grasping/quality.py, which is
    the same for a point inside). Cross-checked (read, not copied) in
    tests/test_grasp_quality.py against both, on random grasps.
  * Distance to the hull from outside: the least-norm point of the hull,
    by non-negative least squares: min |W^T l|^2 + s^2 (1^T l - 1)^2 over
    l >= 0 has the solution l = sigma * l*, where l* are the convex weights
    of the least-norm point and sigma = 1^T l, so l / (1^T l) is exact for
    any weight s > 0 (scipy.optimize.nnls, an active-set method).
  * eps_inf: the Minkowski sum's vertices are sums of one vertex per
    contact, up to (edges + 1)^k of them (9^17, about 1.7e16, for 17
    contacts): forming it and its hull is out of the question. Instead its
    support function, h(u) = sum_i max(0, max_k u.w_ik), costs O(k * edges)
    per direction, and an inner polytope is grown from it (the expanding
    polytope of GJK/EPA; Zheng 2013 for grasp quality): start from the
    sum's support points along +-e_j (inside the sum); at each round
    compute h along the normals u_j of the nearest facets of the current
    hull; the true eps_inf lies between the least facet offset (the inner
    hull's eps) and the least h(u_j) seen (eps is the minimum of h over
    unit directions); add the support points of the nearest facets whose
    plane does not yet support the sum, and repeat until the two bounds
    meet within the tolerance. Each round adds points of the sum only, so
    it ends, with the exact value (to the tolerance). Its cost is Qhull's:
    the hull grows to 10^4-10^5 facets; measured on random grasps of
    mu = 1, 8 edges on a cylinder: 0.03-0.3 s for 5-8 contacts, 0.1-1.7 s
    for 12-17 (one core of this machine, shared).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls
from scipy.spatial import ConvexHull, QhullError

#: [ours] Edges of each linearised friction cone (GraspIt and Dex-Net use 8).
DEFAULT_EDGES = 8
#: [ours] Tolerance, relative to the largest primitive wrench's norm, under
#: which an offset or a distance counts as zero.
RELATIVE_TOLERANCE = 1e-9
#: [ours] The L-infinity expansion: most rounds; per round, the nearest
#: facets whose support is evaluated and the most support points added
#: (nearest first). 128 and 32 were the fastest of the settings tried on
#: random grasps of 5-17 contacts (4-128 points, 16-512 facets per round).
MAX_EXPANSION_ROUNDS = 1000
FACETS_PER_ROUND = 128
POINTS_PER_ROUND = 32
#: [ours] The points of the growing hull are moved toward the origin by at
#: most this fraction (see `_shrunk`): on the exactly coplanar points of a
#: frictionless grasp's sum, Qhull ended the whole process (exit status 5,
#: not an exception). It costs eps_inf at most this fraction
#: of itself, under RELATIVE_TOLERANCE.
_SHRINK = 1e-10
_GOLDEN = 0.6180339887498949


def tangent_basis(normals: np.ndarray, first_tangents: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangent vectors (t1, t2), each (k, 3), with t1 x t2 = n.

    Args:
        normals: (k, 3) unit normals.
        first_tangents: (k, 3) directions for t1 (projected onto each
            tangent plane); by default the world axis least aligned with the
            normal, projected.
    """
    n = _unit_rows(normals, "normals")
    if first_tangents is None:
        axis = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    else:
        axis = np.asarray(first_tangents, dtype=float).reshape(n.shape)
    t1 = axis - np.einsum("ij,ij->i", axis, n)[:, None] * n
    norms = np.linalg.norm(t1, axis=1)
    if np.any(norms < 1e-9):
        raise ValueError("first_tangents: a tangent is parallel to its normal")
    t1 /= norms[:, None]
    return t1, np.cross(n, t1)


def friction_cone_edges(normals: np.ndarray, *, mu: float, edges: int = DEFAULT_EDGES,
                        first_tangents: np.ndarray | None = None) -> np.ndarray:
    """(k, m, 3) the edge forces f_ik = n_i + mu (cos t_k t1_i + sin t_k t2_i),
    t_k = 2 pi k / m, each with a unit normal component; m = edges, or 1 (the
    normal) when mu = 0."""
    if not np.isfinite(mu) or mu < 0:
        raise ValueError(f"mu: {mu!r}: must be a number >= 0")
    if int(edges) != edges or edges < 3:
        raise ValueError(f"edges: {edges!r}: must be an integer >= 3")
    n = _unit_rows(normals, "normals")
    if mu == 0:
        return n[:, None, :].copy()
    t1, t2 = tangent_basis(n, first_tangents)
    theta = 2.0 * np.pi * np.arange(int(edges)) / int(edges)
    return (n[:, None, :] + mu * (np.cos(theta)[None, :, None] * t1[:, None, :]
                                  + np.sin(theta)[None, :, None] * t2[:, None, :]))


def contact_wrenches(positions: np.ndarray, forces: np.ndarray, *, center, length: float
                     ) -> np.ndarray:
    """(k, m, 6) the wrenches (f, (p_i - c) x f / L) of forces (k, m, 3)
    applied at positions (k, 3)."""
    if not np.isfinite(length) or length <= 0:
        raise ValueError(f"length: {length!r}: must be a positive number")
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    f = np.asarray(forces, dtype=float)
    lever = (p - np.asarray(center, dtype=float).reshape(3))[:, None, :]
    return np.concatenate([f, np.cross(lever, f) / length], axis=2)


def primitive_wrenches(positions: np.ndarray, normals: np.ndarray, *, mu: float, center,
                       length: float, edges: int = DEFAULT_EDGES,
                       first_tangents: np.ndarray | None = None) -> np.ndarray:
    """(k, m, 6) the wrench of every friction-cone edge of every contact."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    if positions.shape != normals.shape:
        raise ValueError(f"positions: shape {positions.shape} does not match normals "
                         f"{normals.shape}")
    forces = friction_cone_edges(normals, mu=mu, edges=edges, first_tangents=first_tangents)
    return contact_wrenches(positions, forces, center=center, length=length)


def _unit_rows(vectors: np.ndarray, name: str) -> np.ndarray:
    v = np.asarray(vectors, dtype=float).reshape(-1, 3)
    norms = np.linalg.norm(v, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-6):
        raise ValueError(f"{name}: every row must be a unit vector")
    return v / norms[:, None]


def _tolerance(points: np.ndarray) -> float:
    return RELATIVE_TOLERANCE * max(1.0, float(np.max(np.linalg.norm(points, axis=1))))


def wrench_hull(points: np.ndarray) -> ConvexHull | None:
    """The 6-D convex hull of (K, 6) wrenches, or None when they span fewer
    than 6 dimensions (Qhull cannot build a full-dimensional hull)."""
    points = np.asarray(points, dtype=float).reshape(-1, 6)
    if len(points) < 7:
        return None
    try:
        return ConvexHull(points)
    except QhullError:
        return None


def distance_to_hull(points: np.ndarray) -> float:
    """The distance from the origin to the convex hull of (K, d) points (0 if
    the origin is in it), by non-negative least squares (module docstring)."""
    points = np.asarray(points, dtype=float)
    weight = max(1.0, float(np.max(np.abs(points))))
    A = np.vstack([points.T, weight * np.ones(len(points))])
    b = np.zeros(A.shape[0])
    b[-1] = weight
    lam, _ = nnls(A, b, maxiter=50 * A.shape[1])
    nearest = points.T @ (lam / lam.sum())
    return float(np.linalg.norm(nearest))


def _inner_offset(hull: ConvexHull) -> float:
    """The least distance from the origin to a facet plane (negative: the
    origin is outside that facet)."""
    return float(np.min(-hull.equations[:, -1]))


def _flat(wrenches: np.ndarray) -> np.ndarray:
    w = np.asarray(wrenches, dtype=float)
    if w.ndim != 3 or w.shape[2] != 6:
        raise ValueError(f"wrenches: shape {w.shape}: must be (contacts, edges, 6)")
    return w.reshape(-1, 6)


def _l1(points: np.ndarray, tolerance: float) -> tuple[bool, float]:
    """(in force closure, eps_1) of the (K, 6) primitive wrenches."""
    hull = wrench_hull(points)
    if hull is not None:
        offset = _inner_offset(hull)
        if offset > tolerance:
            return True, offset
    distance = distance_to_hull(points) if len(points) else 0.0
    return False, (0.0 if distance <= tolerance else -distance)


def force_closure(wrenches: np.ndarray) -> bool:
    """Whether the origin is strictly inside the hull of the (k, m, 6)
    primitive wrenches (module docstring)."""
    points = _flat(wrenches)
    return len(points) > 0 and _l1(points, _tolerance(points))[0]


def epsilon_l1(wrenches: np.ndarray) -> float:
    """Ferrari-Canny's L1 epsilon of (k, m, 6) primitive wrenches: the signed
    distance from the origin to the boundary of their hull (module
    docstring); 0 for no wrenches."""
    points = _flat(wrenches)
    return _l1(points, _tolerance(points))[1] if len(points) else 0.0


def _support(wrenches: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The L-infinity set's support along each direction (D, 6): its value
    h(u) = sum_i max(0, max_k u.w_ik), (D,), and a point reaching it, (D, 6)."""
    dots = np.einsum("dj,ikj->dik", directions, wrenches)  # (D, k, m)
    best = dots.argmax(axis=2)  # (D, k)
    value = np.take_along_axis(dots, best[..., None], axis=2)[..., 0]
    used = value > 0.0
    contacts = np.arange(wrenches.shape[0])
    points = np.einsum("dik,di->dk", wrenches[contacts[None, :], best], used.astype(float))
    return np.where(used, value, 0.0).sum(axis=1), points


def _shrunk(points: np.ndarray, start: int) -> np.ndarray:
    """The points moved toward the origin by a fraction of at most
    _SHRINK, different for each (a fixed low-discrepancy sequence, no
    randomness): they stay inside the L-infinity set (convex, holding the
    origin), and are no longer exactly coplanar, which Qhull builds hulls
    of more robustly (module docstring)."""
    index = np.arange(start, start + len(points))
    return points * (1.0 - _SHRINK * np.mod(index * _GOLDEN, 1.0))[:, None]


def _initial_inner_hull(wrenches: np.ndarray, points: np.ndarray,
                        tolerance: float) -> ConvexHull:
    """A hull of points of the L-infinity set with the origin
    strictly inside: its support points along the 12 directions +-e_j, with
    the L1 points added if those alone do not surround the origin."""
    _, start = _support(wrenches, np.vstack([np.eye(6), -np.eye(6)]))
    start = np.unique(start, axis=0)
    hull = wrench_hull(start)
    if hull is None or _inner_offset(hull) <= tolerance:
        start = np.vstack([start, points])
    return ConvexHull(_shrunk(start, 0))


def epsilon_linf(wrenches: np.ndarray) -> float:
    """Ferrari-Canny's L-infinity epsilon of (k, m, 6) primitive wrenches:
    the radius of the largest ball about the origin inside the Minkowski sum
    of the contacts' hulls (with the origin), 0 outside force closure.
    Computed exactly (to RELATIVE_TOLERANCE) by growing an inner polytope
    from the sum's support function (module docstring).

    Raises:
        RuntimeError: the expansion did not converge in MAX_EXPANSION_ROUNDS.
    """
    wrenches = np.asarray(wrenches, dtype=float)
    points = _flat(wrenches)
    if not force_closure(wrenches):
        return 0.0
    return _expand_linf(wrenches, points, _tolerance(points))


def _expand_linf(wrenches: np.ndarray, points: np.ndarray, tolerance: float) -> float:
    """eps_inf of a grasp in force closure (see `epsilon_linf`)."""
    hull = _initial_inner_hull(wrenches, points, tolerance)
    upper = np.inf  # the least support value seen: eps_inf <= upper
    for _ in range(MAX_EXPANSION_ROUNDS):
        offsets = -hull.equations[:, -1]
        nearest = np.argsort(offsets)[:FACETS_PER_ROUND]
        lower = float(offsets[nearest[0]])  # the inner hull's eps <= eps_inf
        support, support_points = _support(wrenches, hull.equations[nearest, :6])
        upper = min(upper, float(support.min()))
        if upper - lower <= tolerance:
            return lower
        short = support > offsets[nearest] + tolerance
        new = np.unique(support_points[short][:POINTS_PER_ROUND], axis=0)
        new = _shrunk(new, len(hull.points))
        # The hull is rebuilt from its vertices and the new points, not grown
        # with Qhull's incremental mode: a topology error there ends the
        # whole process (exit status 5 or 7, seen on final grasps whose
        # normals are all square to the object's axis), where a rebuild
        # raises QhullError.
        try:
            hull = ConvexHull(np.vstack([hull.points[hull.vertices], new]))
        except QhullError:
            return lower  # no better inner hull: the bound reached so far
    raise RuntimeError(f"epsilon_linf: no convergence in {MAX_EXPANSION_ROUNDS} rounds")


def quality_from_contacts(positions: np.ndarray, normals: np.ndarray, *, mu: float, center,
                          length: float, edges: int = DEFAULT_EDGES,
                          linf_tolerance: float = RELATIVE_TOLERANCE) -> dict:
    """Force closure and both epsilons of a contact set.

    Args:
        positions: (k, 3) contact points, m.
        normals: (k, 3) unit normals, robot into object.
        mu: Coulomb friction coefficient (0: frictionless).
        center: the torque reference point c, m (for example the object's
            centroid).
        length: the torque's length scale L, m (for example the object's
            largest radius).
        edges: edges of each linearised friction cone.
        linf_tolerance: eps_inf's tolerance relative to the largest wrench
            (the expansion stops when its lower and upper bounds are this
            close); the default is exact to round-off, 1e-3 is 30 times
            cheaper on a final grasp of 9 contacts.

    Returns:
        {"force_closure": bool, "epsilon_l1": float, "epsilon_linf": float,
        "n_contacts": int}; epsilons in units of a unit normal force (N per
        N of normal force), see the module docstring. No contacts: not in
        force closure, both epsilons 0.
    """
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    if len(positions) == 0:
        return {"force_closure": False, "epsilon_l1": 0.0, "epsilon_linf": 0.0,
                "n_contacts": 0}
    wrenches = primitive_wrenches(positions, normals, mu=mu, center=center, length=length,
                                  edges=edges)
    points = _flat(wrenches)
    tolerance = _tolerance(points)
    closure, eps_1 = _l1(points, tolerance)
    eps_inf = _expand_linf(wrenches, points, tolerance * linf_tolerance / RELATIVE_TOLERANCE) \
        if closure else 0.0
    return {"force_closure": closure, "epsilon_l1": eps_1, "epsilon_linf": eps_inf,
            "n_contacts": len(positions)}
