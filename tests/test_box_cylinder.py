"""The exact box-cylinder geometry the kinematic world reads near the object
(`station.box_cylinder`), against algorithms of its own: a golden-section
search for the distance and the vertex-hull depth for the inside."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_wbgrasp.station.box_cylinder import box_cylinder_distance, nearest_to_axis
from drake_wbgrasp.station.object_geometry import (
    _distance_to_box,
    box_in_cylinder_depth,
    box_to_segment_distance,
    box_vertices,
)

RADIUS, LENGTH = 0.04, 0.30


def _hull_side(vertices_W: np.ndarray, X_WC, radius: float, length: float):
    """The reference form, vectorised over the box's vertex pairs: the
    exact signed distance (m) of a box (its 8 vertices, world) to a
    cylinder (pose X_WC, axis its z, centred), the box's nearest point's
    projection on the side and the side's inward normal there (world), when
    the whole box lies between the end-cap planes and the axis misses it
    (then a cap is never nearer than the side). None otherwise: a cap may be
    nearest, or the box is more than half a radius deep."""
    origin = X_WC.translation()
    axis = X_WC.rotation().col(2)
    relative = vertices_W - origin
    if np.abs(relative @ axis).max() > 0.5 * length:
        return None
    distance, point = nearest_to_axis(relative, axis)
    if distance < 0.5 * radius:
        return None
    along = float(point @ axis)
    outward = (point - along * axis) / distance
    return distance - radius, origin + along * axis + radius * outward, -outward


def _poses(count: int, seed: int):
    """Boxes near the cylinder's side: random sizes and distances (2 mm in
    to 10 mm out), every third turned by multiples of 45 degrees (axes
    parallel to the cylinder's, faces square to it: the ties)."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        half = rng.uniform(0.003, 0.02, 3)
        rpy = rng.choice([0.0, np.pi / 4, np.pi / 2, np.pi], 3) if k % 3 == 0 \
            else rng.uniform(-3.0, 3.0, 3)
        u = rng.normal(size=2)
        u /= np.linalg.norm(u)
        out = RADIUS + np.linalg.norm(half) * rng.uniform(0.0, 1.0) + rng.uniform(-0.002, 0.01)
        yield half, RigidTransform(RotationMatrix(RollPitchYaw(*rpy)),
                                   [*(out * u), rng.uniform(-0.1, 0.1)])


def _side(half, X_CB):
    pose = X_CB.GetAsMatrix34().tolist()
    return box_cylinder_distance(pose, [row[3] for row in pose], tuple(half), RADIUS, LENGTH)


def test_side_distance_is_the_exact_distance_and_depth():
    """Outside, the signed distance equals the box's distance to the axis
    segment less the radius (a golden-section search), and the contact on
    the side lies that far from the box with the side's inward normal; inside,
    it is minus the vertex hull's depth. It agrees with the vertex hull's
    form (`_hull_side`, over all vertex pairs)."""
    read = inside = 0
    for half, X_CB in _poses(1500, seed=3):
        side = _side(half, X_CB)
        hull = _hull_side(X_CB.multiply(box_vertices(half).T).T, RigidTransform(),
                                 RADIUS, LENGTH)
        assert (side is None) == (hull is None)
        if side is None:
            continue
        read += 1
        distance, point, normal = side
        assert distance == pytest.approx(hull[0], abs=1e-15)
        X_BC = X_CB.inverse()
        a, b = X_BC.multiply([0.0, 0.0, -LENGTH / 2]), X_BC.multiply([0.0, 0.0, LENGTH / 2])
        if distance > 0.0:
            assert distance == pytest.approx(box_to_segment_distance(a, b, half) - RADIUS,
                                             abs=1e-12)
            assert _distance_to_box(X_BC.multiply(np.array(point)), half) == pytest.approx(
                distance, abs=1e-12)
        else:
            inside += 1
            assert -distance == pytest.approx(
                box_in_cylinder_depth(X_CB, half, RigidTransform(), RADIUS, LENGTH), abs=1e-12)
        assert np.hypot(point[0], point[1]) == pytest.approx(RADIUS, abs=1e-15)
        np.testing.assert_allclose(normal, [-point[0] / RADIUS, -point[1] / RADIUS, 0.0],
                                   atol=1e-12)
    assert read > 1000 and inside > 50


def test_a_face_along_the_axis_touches_in_its_middle():
    """A pad lying flat on the side, its length along the axis, touches at
    its middle: the tie along the axis goes to the middle, not an end."""
    half = (0.002, 0.005, 0.015)  # thin along x, long along the cylinder's z
    X_CB = RigidTransform([RADIUS + 0.002 + 0.0001, 0.0, 0.03])
    distance, point, normal = _side(half, X_CB)
    assert distance == pytest.approx(0.0001, abs=1e-15)
    np.testing.assert_allclose(point, [RADIUS, 0.0, 0.03], atol=1e-15)
    np.testing.assert_allclose(normal, [-1.0, 0.0, 0.0], atol=1e-15)


def _cylinder_samples(spacing: float = 0.0005) -> np.ndarray:
    """Points on the finite cylinder's surface near its +z cap: the side's
    last 2 cm and the cap's disk, `spacing` apart."""
    angles = np.arange(0.0, 2.0 * np.pi, spacing / RADIUS)
    zs = np.arange(LENGTH / 2 - 0.02, LENGTH / 2 + 1e-12, spacing)
    side = np.array([[RADIUS * np.cos(a), RADIUS * np.sin(a), z] for a in angles for z in zs])
    rings = [[r * np.cos(a), r * np.sin(a), LENGTH / 2] for r in np.arange(0.0, RADIUS, spacing)
             for a in np.arange(0.0, 2.0 * np.pi, spacing / max(r, spacing))]
    return np.vstack([side, np.array(rings)])


def test_past_a_cap_plane_it_is_a_lower_bound():
    """A box reaching past the +z cap plane: the distance is never more
    than the true one (sampled on the cylinder's surface, to the sampling's
    half spacing), and positive; it has no side contact."""
    samples = _cylinder_samples()
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(60):
        half = rng.uniform(0.003, 0.01, 3)
        R = RotationMatrix(RollPitchYaw(*rng.uniform(-3.0, 3.0, 3)))
        u = rng.normal(size=2)
        u /= np.linalg.norm(u)
        p = np.array([*(u * rng.uniform(0.0, RADIUS + 0.02)), LENGTH / 2 + rng.uniform(0.0, 0.02)])
        X_CB = RigidTransform(R, p)
        side = _side(half, X_CB)
        if side is None:
            continue
        X_BC = X_CB.inverse()
        in_box = X_BC.multiply(samples.T).T
        true = np.linalg.norm(in_box - np.clip(in_box, -half, half), axis=1).min()
        if true <= 0.0:
            continue
        checked += 1
        bound, point, normal = side
        assert point is None and normal is None
        assert 0.0 < bound <= true + 0.0005
    assert checked > 20


def test_with_the_axis_through_the_box_it_gives_way():
    """A box the axis passes through is not read this way (the reader keeps
    the scene graph's distance and the exact depth)."""
    assert _side((0.005, 0.005, 0.005), RigidTransform([0.001, 0.0, 0.0])) is None
