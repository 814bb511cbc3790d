"""Tests of force closure and the Ferrari-Canny epsilon (grasp_quality).

Known answers are derived in each test's docstring. Throughout: torques
about the centre c = 0 of a unit sphere or cube, divided by L = 1; n points
into the object; each friction-cone edge has a unit normal component.
"""

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial import ConvexHull

from drake_wbgrasp.grasp import grasp_quality
from drake_wbgrasp.grasp.grasp_quality import (
    epsilon_l1,
    epsilon_linf,
    force_closure,
    primitive_wrenches,
    quality_from_contacts,
)

ORIGIN = np.zeros(3)


def disc_contacts(k: int, phase: float = 0.0):
    """k contacts evenly spaced on the unit circle in the xy plane (the
    equator of the unit sphere), normals pointing at the centre."""
    phi = phase + 2.0 * np.pi * np.arange(k) / k
    p = np.c_[np.cos(phi), np.sin(phi), np.zeros(k)]
    return p, -p


def axial_tangents(k: int) -> np.ndarray:
    """t1 = e_z for every contact of `disc_contacts` (so t2 = n x e_z is the
    azimuthal direction): a 4-edge cone has edges along +-z and +-azimuth."""
    return np.tile([0.0, 0.0, 1.0], (k, 1))


def cube_contacts(s: float):
    """12 frictionless contacts on the cube [-1, 1]^3: on each face two, at
    the face centre offset by +-s along the next axis (x faces along y, y
    faces along z, z faces along x)."""
    positions, normals = [], []
    for i in range(3):
        j = (i + 1) % 3
        for side in (1.0, -1.0):
            for offset in (s, -s):
                p = np.zeros(3)
                p[i], p[j] = side, offset
                n = np.zeros(3)
                n[i] = -side
                positions.append(p)
                normals.append(n)
    return np.array(positions), np.array(normals)


def random_cylinder_grasp(rng, k: int, radius: float = 0.04):
    """k contacts at random on the side of a cylinder (axis z), inward normals."""
    phi = rng.uniform(0.0, 2.0 * np.pi, k)
    z = rng.uniform(-0.05, 0.05, k)
    p = np.c_[radius * np.cos(phi), radius * np.sin(phi), z]
    return p, -np.c_[np.cos(phi), np.sin(phi), np.zeros(k)]


def test_two_antipodal_frictionless_contacts_are_not_in_force_closure():
    """Contacts at (+-1, 0, 0) pushing at the centre: their wrenches are
    (-+e_x, 0) (no torque, the normals pass through c), two points on a line
    through the origin: a 1-D hull cannot hold the origin strictly inside a
    6-D set, so no force closure; the origin is their midpoint, on the hull,
    so eps_1 = 0, and eps_inf = 0."""
    p = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    dut = quality_from_contacts(p, -p, mu=0.0, center=ORIGIN, length=1.0)
    assert dut == {"force_closure": False, "epsilon_l1": 0.0, "epsilon_linf": 0.0,
                   "n_contacts": 2}


def test_two_antipodal_frictional_contacts_are_not_in_force_closure_in_6d():
    """Two point contacts with friction (mu = 1) at (+-1, 0, 0): every force
    acts at a point on the x axis, so none has a torque about that axis
    (tau_x = (p x f)_x = 0 for p on the x axis): the 16 primitive wrenches
    span only 5 dimensions, and no torque about the line joining the
    contacts can be resisted (that needs torsional friction, which point
    contacts lack). So not in force closure in 6-D, whatever mu (a planar
    analysis would say they are). The origin lies in their 5-D hull (the
    mean of each cone's edges is its normal, and the two normals cancel),
    so eps_1 = 0."""
    p = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    w = primitive_wrenches(p, -p, mu=1.0, center=ORIGIN, length=1.0)
    np.testing.assert_allclose(w[..., 3], 0.0, atol=1e-15)
    assert np.linalg.matrix_rank(w.reshape(-1, 6)) == 5
    assert not force_closure(w)
    assert epsilon_l1(w) == 0.0
    assert epsilon_linf(w) == 0.0


def test_four_frictional_contacts_on_a_disc_give_the_epsilon_derived_by_hand():
    """Four contacts at 90 degrees on the equator, mu = 1/2, 4 edges along
    +-z and +-azimuth a (t1 = e_z). With p = r (unit radial), n = -r:
    f = -r + mu t and tau = p x f = mu r x t, so the 16 wrenches are
    (-r +- mu e_z, -+ mu a) and (-r +- mu a, +- mu e_z): every torque is
    +-mu along one coordinate axis, all six signed axes occurring.

    L1, eps_1 = mu / sqrt(3): along u* = (0, 0, 0, 1, -1, -1) / sqrt(3) (pure
    torque) every wrench gives u*.w = +-mu / sqrt(3), so the hull's support
    h(u*) = mu / sqrt(3) bounds eps_1 from above; the wrench set is mirror
    symmetric under (f, tau) -> (-f, tau) (contact r maps to -r), so by
    convexity h(f, tau) >= h(0, tau): no direction with a force part does
    better than its torque part, and among pure torques h(0, b) =
    mu max|b_i| >= mu / sqrt(3) for |b| = 1. (Mixed directions also shorten
    b; the test checks h >= eps_1 on 20 000 random directions.)

    L-infinity, eps_inf = 2 mu: h_inf(u) sums over the contacts
    max(0, max_k u.w_ik). For a pure torque b: contacts at +-x give
    mu max(|b_y|, |b_z|) each, at +-y mu max(|b_x|, |b_z|) each, so
    h_inf = 2 mu (max(|b_y|, |b_z|) + max(|b_x|, |b_z|)) >= 2 mu for |b| = 1
    (in each case of which |b_i| is largest, the square of the bracket is
    at least b_x^2 + b_y^2 + b_z^2), with equality at b = e_x: 2 mu; the
    same symmetry gives h_inf(f, tau) >= h_inf(0, tau), and the random
    directions check the rest."""
    mu = 0.5
    p, n = disc_contacts(4)
    w = primitive_wrenches(p, n, mu=mu, center=ORIGIN, length=1.0, edges=4,
                           first_tangents=axial_tangents(4))
    flat = w.reshape(-1, 6)
    u_star = np.array([0, 0, 0, 1.0, -1.0, -1.0]) / math.sqrt(3)
    assert max(flat @ u_star) == pytest.approx(mu / math.sqrt(3), abs=1e-12)
    assert force_closure(w)
    assert epsilon_l1(w) == pytest.approx(mu / math.sqrt(3), abs=1e-9)
    assert epsilon_linf(w) == pytest.approx(2 * mu, abs=1e-6)
    directions = np.random.default_rng(0).normal(size=(20_000, 6))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    assert np.min((directions @ flat.T).max(axis=1)) >= mu / math.sqrt(3) - 1e-12
    support, _ = grasp_quality._support(w, directions)
    assert support.min() >= 2 * mu - 1e-12


def test_frictionless_cube_grasp_gives_the_epsilon_derived_by_hand():
    """The 12 frictionless contacts of `cube_contacts(s)`, s = 1/2: a contact
    on face x = 1 at (1, +-s, 0) has w = (-e_x, +-s e_tz) (torque
    p x n = (0, 0, +-s)); so the x faces' four wrenches are the rectangle
    (+-1, +-s) in the plane (f_x, tau_z), the y faces' in (f_y, tau_x), the
    z faces' in (f_z, tau_y): three mutually orthogonal planes.

    L1: the support of the hull of a union is the largest of the pieces'
    supports, h(u) = max_j h_j(u_j) >= max_j r_j |u_j| with r_j = min(1, s) =
    s the inradius of each rectangle; over |u| = 1 the least is where all
    three are equal, |u_j| = 1 / sqrt(3): eps_1 = s / sqrt(3).

    L-infinity: each contact's set is the segment [0, w]; a plane's four
    segments sum to the support |p + s q| + |p - s q| = 2 max(|p|, s|q|) at
    (p, q), whose least over p^2 + q^2 = r^2 is 2 s r / sqrt(1 + s^2) (at
    |p| = s|q|); summed over the planes with sum r_j >= 1:
    eps_inf = 2 s / sqrt(1 + s^2)."""
    s = 0.5
    p, n = cube_contacts(s)
    dut = quality_from_contacts(p, n, mu=0.0, center=ORIGIN, length=1.0)
    assert dut["force_closure"]
    assert dut["epsilon_l1"] == pytest.approx(s / math.sqrt(3), abs=1e-9)
    assert dut["epsilon_linf"] == pytest.approx(2 * s / math.sqrt(1 + s * s), abs=1e-6)


def test_frictionless_cones_have_one_edge_each():
    """mu = 0: each contact's cone is its normal alone."""
    p, n = cube_contacts(0.5)
    w = primitive_wrenches(p, n, mu=0.0, center=ORIGIN, length=1.0)
    assert w.shape == (12, 1, 6)
    np.testing.assert_allclose(w[:, 0, :3], n)


@pytest.mark.parametrize("k", [3, 4])
def test_linf_matches_the_explicit_minkowski_sum(k):
    """For 3 and 4 contacts of 4 edges the Minkowski sum can be formed
    outright ((4 + 1)^k sums of one point, or the origin, per contact) and
    its hull's nearest facet read off: the expansion gives the same."""
    p, n = disc_contacts(k)
    w = primitive_wrenches(p, n, mu=0.5, center=ORIGIN, length=1.0, edges=4,
                           first_tangents=axial_tangents(k))
    per_contact = [np.vstack([np.zeros(6), w[i]]) for i in range(k)]
    sums = np.array([np.sum(choice, axis=0) for choice in itertools.product(*per_contact)])
    expected = float(np.min(-ConvexHull(sums).equations[:, -1]))
    assert epsilon_linf(w) == pytest.approx(expected, abs=1e-6)


def test_epsilon_does_not_depend_on_the_order_of_the_contacts():
    """A permutation of the contacts permutes the wrenches: same hulls."""
    rng = np.random.default_rng(3)
    p, n = random_cylinder_grasp(rng, 7)
    kwargs = dict(mu=0.8, center=ORIGIN, length=0.04)
    dut = quality_from_contacts(p, n, **kwargs)
    order = rng.permutation(7)
    shuffled = quality_from_contacts(p[order], n[order], **kwargs)
    assert dut["force_closure"] and shuffled["force_closure"]
    for key in ("epsilon_l1", "epsilon_linf"):
        assert shuffled[key] == pytest.approx(dut[key], rel=1e-8)


def test_epsilon_is_not_positive_outside_force_closure():
    """Grasps that cannot be in force closure: eps_1 <= 0 and eps_inf = 0.
    Three frictionless contacts at (+-1, 0, 0) and (0, 1, 0) all pushing +z
    (a hand under a plate): every wrench has f_z = 1, so the hull lies in
    the plane f_z = 1; its torques p x e_z are (0, -1, 0), (0, 1, 0) and
    (1, 0, 0), whose hull holds the origin (the first two's midpoint), so
    the nearest point is (0, 0, 1, 0, 0, 0): eps_1 = -1 exactly. And
    contacts within 60 degrees of +x on a cylinder with mu = 0.3: every edge
    force has f_x <= -cos(60) + 0.3 < 0, so no wrench pulls toward +x."""
    p = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    n = np.tile([0, 0, 1.0], (3, 1))
    dut = quality_from_contacts(p, n, mu=0.0, center=ORIGIN, length=1.0)
    assert not dut["force_closure"]
    assert dut["epsilon_l1"] == pytest.approx(-1.0, abs=1e-9)
    assert dut["epsilon_linf"] == 0.0
    rng = np.random.default_rng(4)
    for _ in range(10):
        phi = rng.uniform(-np.pi / 3, np.pi / 3, 5)
        p = np.c_[0.04 * np.cos(phi), 0.04 * np.sin(phi), rng.uniform(-0.05, 0.05, 5)]
        n = -np.c_[np.cos(phi), np.sin(phi), np.zeros(5)]
        dut = quality_from_contacts(p, n, mu=0.3, center=ORIGIN, length=0.04)
        assert not dut["force_closure"]
        assert dut["epsilon_l1"] <= 0.0
        assert dut["epsilon_linf"] == 0.0


def test_linf_is_at_least_l1():
    """The L1 set (normal forces summing to 1) lies inside the L-infinity
    set (each in [0, 1]), so eps_inf >= eps_1, on random grasps."""
    rng = np.random.default_rng(5)
    checked = 0
    for k in (4, 6, 9):
        for _ in range(3):
            p, n = random_cylinder_grasp(rng, k)
            dut = quality_from_contacts(p, n, mu=1.0, center=ORIGIN, length=0.04)
            assert dut["epsilon_linf"] >= dut["epsilon_l1"] - 1e-9
            checked += dut["force_closure"]
    assert checked >= 5


def dexnet_epsilon_l1(wrenches: np.ndarray) -> float:
    """Dex-Net's formula (dexnet/grasping/quality.py, ferrari_canny_L1, as
    read; written here, not copied): the least norm over the hull's facets
    of the nearest point of each facet's simplex (a small QP per facet,
    solved here with SLSQP), 0 if the origin is outside."""
    points = wrenches.reshape(-1, 6)
    hull = ConvexHull(points)
    if np.max(hull.equations[:, -1]) > 0:
        return 0.0
    best = np.inf
    # A facet's simplex is no nearer than its plane: the facets are visited
    # nearest plane first, and once a plane lies farther than the best
    # simplex so far no later facet can be nearer (the same minimum as
    # solving every facet's QP, in a handful of QPs).
    planes = -hull.equations[:, -1]
    for facet in np.argsort(planes):
        if planes[facet] >= best:
            break
        vertices = points[hull.simplices[facet]]
        simplex = hull.simplices[facet]

        def norm2(weights, vertices=vertices):
            return float(np.sum((weights @ vertices) ** 2))

        result = minimize(norm2, np.full(len(simplex), 1.0 / len(simplex)),
                          method="SLSQP", bounds=[(0, 1)] * len(simplex),
                          constraints=[{"type": "eq", "fun": lambda x: np.sum(x) - 1}],
                          options={"ftol": 1e-14, "maxiter": 200})
        best = min(best, math.sqrt(result.fun))
    return best


def frogger_epsilon_l1(positions, normals, mu, edges, length) -> float:
    """FRoGGeR's formula (frogger/metrics.py ferrari_canny_L1 with
    grasping.compute_primitive_forces, as read; written here): edges of UNIT
    LENGTH, f = (mu cos, mu sin, 1) / sqrt(1 + mu^2) in the contact frame,
    torques scaled by sqrt(lamb) = 1 / L, eps = min(-b) over the hull's
    facets, -1 if the origin is outside."""
    forces = grasp_quality.friction_cone_edges(normals, mu=mu, edges=edges)
    forces = forces / math.sqrt(1.0 + mu * mu)
    w = grasp_quality.contact_wrenches(positions, forces, center=ORIGIN, length=length)
    q = float(np.min(-ConvexHull(w.reshape(-1, 6)).equations[:, -1]))
    return q if q >= 0 else -1.0


def test_epsilon_l1_agrees_with_published_formulas():
    """On three random grasps in force closure, eps_1 equals Dex-Net's
    nearest-facet-simplex formula (same edge normalisation) and FRoGGeR's
    facet offset times sqrt(1 + mu^2) (its edges have unit length)."""
    rng = np.random.default_rng(6)
    compared = 0
    while compared < 3:
        p, n = random_cylinder_grasp(rng, 4)
        mu, edges, length = 0.7, 6, 0.04
        w = primitive_wrenches(p, n, mu=mu, center=ORIGIN, length=length, edges=edges)
        if not force_closure(w):
            continue
        dut = epsilon_l1(w)
        assert dexnet_epsilon_l1(w) == pytest.approx(dut, rel=1e-6)
        assert frogger_epsilon_l1(p, n, mu, edges, length) * math.sqrt(1 + mu * mu) == \
            pytest.approx(dut, rel=1e-9)
        compared += 1


def test_no_contacts_and_bad_inputs():
    """No contacts: not in force closure, eps 0; bad inputs: ValueError."""
    assert quality_from_contacts(np.zeros((0, 3)), np.zeros((0, 3)), mu=1.0,
                                 center=ORIGIN, length=1.0) == {
        "force_closure": False, "epsilon_l1": 0.0, "epsilon_linf": 0.0, "n_contacts": 0}
    p, n = disc_contacts(3)
    for kwargs, field in ((dict(mu=-0.1, length=1.0), "mu"),
                          (dict(mu=0.5, length=0.0), "length")):
        with pytest.raises(ValueError, match=field):
            quality_from_contacts(p, n, center=ORIGIN, **kwargs)
    with pytest.raises(ValueError, match="normals"):
        quality_from_contacts(p, 2 * n, mu=0.5, center=ORIGIN, length=1.0)
    with pytest.raises(ValueError, match="edges"):
        quality_from_contacts(p, n, mu=0.5, center=ORIGIN, length=1.0, edges=2)
