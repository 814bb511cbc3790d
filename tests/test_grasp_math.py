"""Tests of the grasp error, its gradients, virtual fingers and opposition spaces.

Gradients are checked against central finite differences on known geometry:
a sphere (where the local-sphere force model is exact), a cylinder and a plane
(where it is not, and the tests say so), and a box for the moment.
"""

import numpy as np
import pytest

from drake_wbgrasp.grasp import grasp_math, opposition

# Cylinder of the paper's experiments [paper §5]: radius 4 cm.
RADIUS = 0.04

# Central-difference step (m) and tolerance on derivatives (1/m or m/m). The
# truncation error is O(h²/R²) ≈ 1e-9 relative; round-off is ≈ 1e-16 / h.
FD_STEP = 1e-6
FD_TOLERANCE = 1e-6

ALL_REGIONS = {
    "palm_thumb_base",
    "palm_finger_base",
    "thumb_proximal",
    "thumb_distal",
    "index_proximal",
    "index_middle",
    "index_distal",
    "middle_proximal",
    "middle_middle",
    "middle_distal",
    "ring_proximal",
    "ring_middle",
    "ring_distal",
    "little_proximal",
    "little_middle",
    "little_distal",
}


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector, axis=-1, keepdims=True)


def _tangent_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal vectors perpendicular to a unit normal."""
    helper = np.array([1.0, 0.0, 0.0])
    if abs(normal @ helper) > 0.9:
        helper = np.array([0.0, 1.0, 0.0])
    first = _unit(np.cross(normal, helper))
    return first, np.cross(normal, first)


# --- Known geometry. Normals point into the object (the force on it). ---


def _sphere_contacts(
    generator: np.random.Generator, count: int, center: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    directions = _unit(generator.normal(size=(count, 3)))
    return center + radius * directions, -directions


def _move_on_sphere(
    positions: np.ndarray, displacements: np.ndarray, center: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Moves contacts by tangent displacements, back onto the sphere; new normals."""
    directions = _unit(positions - center + displacements)
    return center + radius * directions, -directions


def _patch_contacts(
    generator: np.random.Generator, count: int, radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contacts each on its own spherical patch of radius R (a bumpy object).

    The local-sphere model is exact at every contact, yet the normal lines do
    not meet in one point, so the moment is not zero (unlike on one sphere).
    """
    positions = 0.03 * generator.normal(size=(count, 3))
    normals = _unit(generator.normal(size=(count, 3)))
    centers = positions + radius * normals
    return positions, normals, centers


def _move_on_patches(
    positions: np.ndarray, displacements: np.ndarray, centers: np.ndarray,
    radius: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Moves each contact on its own patch (centre c_i); returns the new normals."""
    directions = _unit(positions - centers + displacements)
    return centers + radius * directions, -directions


def _cylinder_normal(point: np.ndarray) -> np.ndarray:
    """Normal into a cylinder whose axis is the z axis."""
    radial = np.array([point[0], point[1], 0.0])
    return -radial / np.linalg.norm(radial)


def _box_normal(point: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
    """Normal into an axis-aligned box centred at the origin, from its face."""
    axis = int(np.argmax(np.abs(point) / half_extents))
    normal = np.zeros(3)
    normal[axis] = -np.sign(point[axis])
    return normal


def _displacement_matrix(count: int, contact: int, direction: np.ndarray) -> np.ndarray:
    displacement = np.zeros((count, 3))
    displacement[contact] = direction
    return displacement


# --- Force Jacobian against finite differences. ---


def test_force_jacobian_matches_sphere():
    """On a sphere of radius R, J_f (with R) matches the true normal change."""
    generator = np.random.default_rng(1)
    center = np.array([0.1, -0.2, 0.3])
    positions, normals = _sphere_contacts(generator, 4, center, RADIUS)
    dut = grasp_math.force_jacobian(normals, RADIUS)
    for contact in range(4):
        for tangent in _tangent_basis(normals[contact]):
            step = _displacement_matrix(4, contact, FD_STEP * tangent)
            _, plus = _move_on_sphere(positions, step, center, RADIUS)
            _, minus = _move_on_sphere(positions, -step, center, RADIUS)
            numeric = (
                grasp_math.net_force(plus) - grasp_math.net_force(minus)
            ) / (2 * FD_STEP)
            model = dut[:, 3 * contact : 3 * contact + 3] @ tangent
            np.testing.assert_allclose(model, numeric, atol=FD_TOLERANCE)
            assert np.linalg.norm(numeric) == pytest.approx(1 / RADIUS, rel=1e-6)


def test_force_jacobian_on_cylinder_exact_only_around_circumference():
    """On a cylinder J_f is exact around the circumference, wrong along the axis."""
    angle, height = 0.7, 0.01
    point = np.array([RADIUS * np.cos(angle), RADIUS * np.sin(angle), height])
    normal = _cylinder_normal(point)
    circumferential = np.array([-np.sin(angle), np.cos(angle), 0.0])
    axial = np.array([0.0, 0.0, 1.0])

    def true_derivative(direction: np.ndarray) -> np.ndarray:
        if direction @ axial != 0.0:
            plus, minus = point + FD_STEP * direction, point - FD_STEP * direction
        else:
            # Move along the circle itself (arc length ±h).
            turn = FD_STEP / RADIUS
            plus, minus = (
                np.array(
                    [RADIUS * np.cos(angle + s), RADIUS * np.sin(angle + s), height]
                )
                for s in (turn, -turn)
            )
        return (_cylinder_normal(plus) - _cylinder_normal(minus)) / (2 * FD_STEP)

    dut = grasp_math.force_jacobian(normal[np.newaxis], RADIUS)
    np.testing.assert_allclose(
        dut @ circumferential, true_derivative(circumferential), atol=FD_TOLERANCE
    )
    # With R ≠ cylinder radius the circumferential derivative is off by R_c / R.
    wrong_radius = grasp_math.force_jacobian(normal[np.newaxis], 2 * RADIUS)
    np.testing.assert_allclose(
        wrong_radius @ circumferential,
        0.5 * true_derivative(circumferential),
        atol=FD_TOLERANCE,
    )
    # The model's limitation: along the axis the true normal does not change,
    # but the local-sphere model predicts a change of magnitude 1/R.
    np.testing.assert_allclose(true_derivative(axial), 0.0, atol=FD_TOLERANCE)
    assert np.linalg.norm(dut @ axial) == pytest.approx(1 / RADIUS)


def test_force_jacobian_on_plane_overestimates_by_one_over_radius():
    """On a plane the true ∂n/∂x is 0; the model's is 1/R, vanishing as R grows."""
    normal = np.array([0.0, 0.0, -1.0])

    def plane_normal(point: np.ndarray) -> np.ndarray:
        del point  # Flat: the same normal everywhere on z = 0.
        return normal

    point = np.array([0.02, -0.01, 0.0])
    for tangent in _tangent_basis(normal):
        numeric = (
            plane_normal(point + FD_STEP * tangent)
            - plane_normal(point - FD_STEP * tangent)
        ) / (2 * FD_STEP)
        np.testing.assert_allclose(numeric, 0.0, atol=FD_TOLERANCE)
        model = grasp_math.force_jacobian(normal[np.newaxis], RADIUS) @ tangent
        assert np.linalg.norm(model) == pytest.approx(1 / RADIUS)
        flat = grasp_math.force_jacobian(normal[np.newaxis], 1e9) @ tangent
        np.testing.assert_allclose(flat, numeric, atol=FD_TOLERANCE)


# --- Moment Jacobian against finite differences. ---


def test_moment_jacobian_matches_finite_differences_generic():
    """J_m (with the centroid term) matches FD of net_moment, normals fixed."""
    generator = np.random.default_rng(2)
    positions = 0.05 * generator.normal(size=(5, 3))
    normals = _unit(generator.normal(size=(5, 3)))
    assert np.linalg.norm(grasp_math.net_force(normals)) > 0.1  # centroid term on
    dut = grasp_math.moment_jacobian(positions, normals)
    numeric = np.zeros((3, 15))
    for column in range(15):
        step = np.zeros(15)
        step[column] = FD_STEP
        step = step.reshape(5, 3)
        numeric[:, column] = (
            grasp_math.net_moment(positions + step, normals)
            - grasp_math.net_moment(positions - step, normals)
        ) / (2 * FD_STEP)
    np.testing.assert_allclose(dut, numeric, atol=1e-8)


def test_moment_jacobian_reduces_to_minus_skew_when_force_is_zero():
    """With f = 0 each block of J_m is −[n_i]×."""
    normals = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0],
                        [0.0, 0.0, -1.0]])
    positions = np.random.default_rng(3).normal(size=(4, 3))
    dut = grasp_math.moment_jacobian(positions, normals)
    for contact, normal in enumerate(normals):
        np.testing.assert_allclose(
            dut[:, 3 * contact : 3 * contact + 3], -grasp_math.skew(normal)
        )


def test_moment_jacobian_matches_box_faces_with_true_normals():
    """On a box's flat faces J_m matches FD of the true moment (normals re-sensed)."""
    half_extents = np.array([0.05, 0.03, 0.02])
    positions = np.array(
        [
            [0.05, 0.01, -0.005],
            [-0.05, -0.012, 0.004],
            [0.01, 0.03, 0.003],
            [-0.02, 0.005, -0.02],
        ]
    )
    normals = np.array([_box_normal(p, half_extents) for p in positions])
    assert np.linalg.norm(grasp_math.net_force(normals)) > 0.5  # not balanced
    dut = grasp_math.moment_jacobian(positions, normals)
    step_size = 1e-4  # Stays on each face; m is linear there, so FD is exact.
    for contact in range(4):
        for tangent in _tangent_basis(normals[contact]):
            moments = []
            for sign in (1.0, -1.0):
                moved = positions + _displacement_matrix(
                    4, contact, sign * step_size * tangent
                )
                sensed = np.array([_box_normal(p, half_extents) for p in moved])
                np.testing.assert_array_equal(sensed, normals)
                moments.append(grasp_math.net_moment(moved, sensed))
            numeric = (moments[0] - moments[1]) / (2 * step_size)
            model = dut[:, 3 * contact : 3 * contact + 3] @ tangent
            np.testing.assert_allclose(model, numeric, atol=1e-10)


# --- The nullspace composition (eq. 3). ---


def test_force_nullspace_annihilated_by_force_jacobian():
    """J_f N_f ≈ 0, also when J_f is rank deficient (one contact, parallel)."""
    generator = np.random.default_rng(4)
    _, generic = _sphere_contacts(generator, 4, np.zeros(3), RADIUS)
    parallel = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    for normals in (generic, generic[:1], parallel):
        jacobian = grasp_math.force_jacobian(normals, RADIUS)
        dut = grasp_math.force_nullspace_projector(normals, RADIUS)
        assert np.abs(jacobian @ dut).max() < 1e-9
        np.testing.assert_allclose(dut @ dut, dut, atol=1e-9)  # a projector
        assert np.trace(dut) > 0.5  # and not the zero matrix


def test_moment_step_changes_force_only_to_second_order():
    """A step along −N_f J_mᵀ m changes the true f by O(h²) (ratio ≈ 4)."""
    generator = np.random.default_rng(5)
    positions, normals, centers = _patch_contacts(generator, 4, RADIUS)
    force_term = grasp_math.combined_gradient(
        positions, normals, RADIUS, moment_length=RADIUS, use_moment=False
    )
    # The moment part of eq. 3, N_f J_mᵀ m / L², as combined_gradient computes it.
    moment_term = grasp_math.combined_gradient(
        positions, normals, RADIUS, moment_length=RADIUS
    ) - force_term
    jacobian = grasp_math.force_jacobian(normals, RADIUS)
    assert np.linalg.norm(moment_term) > 1e-3
    assert np.abs(jacobian @ moment_term.ravel()).max() < 1e-9
    projectors = grasp_math.tangent_projectors(normals)
    moment_step = -np.einsum("kij,kj->ki", projectors, moment_term)
    force_step = -force_term
    force_0 = grasp_math.net_force(normals)

    def force_change(direction: np.ndarray, step: float) -> float:
        scaled = step * direction / np.abs(direction).max()
        _, moved = _move_on_patches(positions, scaled, centers, RADIUS)
        return float(np.linalg.norm(grasp_math.net_force(moved) - force_0))

    step = 1e-3
    ratio = force_change(moment_step, step) / force_change(moment_step, step / 2)
    assert 3.5 < ratio < 4.5, ratio
    # Contrast: a force step changes f at first order (ratio ≈ 2).
    ratio = force_change(force_step, step) / force_change(force_step, step / 2)
    assert 1.8 < ratio < 2.2, ratio


def test_displacements_descend_force_error_on_sphere():
    """A small contact_displacements step (0.1 mm) on a true sphere reduces ε_f."""
    generator = np.random.default_rng(6)
    center = np.array([0.0, 0.0, 0.5])
    for _ in range(20):
        count = int(generator.integers(2, 6))
        positions, normals = _sphere_contacts(generator, count, center, RADIUS)
        dut = grasp_math.contact_displacements(
            positions,
            normals,
            step_size=1e-4,
            assumed_radius=RADIUS,
            moment_length=RADIUS,
        )
        assert np.abs(dut).max() > 0.0
        _, moved = _move_on_sphere(positions, dut, center, RADIUS)
        assert grasp_math.force_error(moved) < grasp_math.force_error(normals)


def test_displacements_descend_force_error_with_moment_active():
    """Where m ≠ 0 (spherical patches), the combined step (0.1 mm) still reduces ε_f."""
    generator = np.random.default_rng(9)
    for _ in range(20):
        count = int(generator.integers(2, 6))
        positions, normals, centers = _patch_contacts(generator, count, RADIUS)
        assert grasp_math.moment_error(positions, normals) > 1e-8
        dut = grasp_math.contact_displacements(
            positions,
            normals,
            step_size=1e-4,
            assumed_radius=RADIUS,
            moment_length=RADIUS,
        )
        _, moved = _move_on_patches(positions, dut, centers, RADIUS)
        assert grasp_math.force_error(moved) < grasp_math.force_error(normals)


def test_moment_about_centroid_vanishes_on_a_sphere():
    """On one sphere all normal lines meet at its centre, so m about x̄ is 0."""
    generator = np.random.default_rng(10)
    positions, normals = _sphere_contacts(generator, 5, np.array([1.0, 2, 3]), RADIUS)
    assert grasp_math.force_error(normals) > 0.1
    np.testing.assert_allclose(
        grasp_math.net_moment(positions, normals), 0.0, atol=1e-15
    )


def test_force_only_descent_moves_along_the_projected_force():
    """With use_moment=False contact i moves along −P_i J_f,iᵀ f = P_i f / R, normalised:
    the longest displacement is the step size s (docs/method.md, "Step")."""
    generator = np.random.default_rng(7)
    positions, normals = _sphere_contacts(generator, 3, np.zeros(3), RADIUS)
    size = 0.01
    dut = grasp_math.contact_displacements(
        positions, normals, step_size=size, assumed_radius=RADIUS, moment_length=RADIUS,
        use_moment=False)
    direction = np.einsum("kij,j->ki", grasp_math.tangent_projectors(normals),
                          grasp_math.net_force(normals))
    expected = size * direction / np.linalg.norm(direction, axis=1).max()
    np.testing.assert_allclose(dut, expected, atol=1e-15)


# --- The combined error with its length scale, and the step rule. ---


def _central_difference(function, values: np.ndarray, step: float = FD_STEP) -> np.ndarray:
    """Central differences of a scalar function of a (k, 3) array, per entry."""
    gradient = np.zeros_like(values)
    for index in np.ndindex(values.shape):
        delta = np.zeros_like(values)
        delta[index] = step
        gradient[index] = (function(values + delta) - function(values - delta)) / (2 * step)
    return gradient


@pytest.mark.parametrize("moment_length", [0.0254, 0.05])
def test_gradient_terms_match_finite_differences_of_the_grasp_error(moment_length):
    """On spherical patches of radius R (where the local-sphere model is exact) the force
    term is the FD gradient of fᵀf/2, and the moment term the FD gradient of mᵀm/(2L²) under
    fixed normals projected by N_f; the FD of grasp_error under fixed normals is that of
    mᵀm/L² (the factor 2 is dropped by convention)."""
    generator = np.random.default_rng(11)
    positions, normals, centers = _patch_contacts(generator, 4, RADIUS)
    force_term, moment_term = grasp_math.gradient_terms(
        positions, normals, RADIUS, moment_length
    )

    def half_force_error(moved: np.ndarray) -> float:
        _, moved_normals = _move_on_patches(positions, moved - positions, centers, RADIUS)
        return 0.5 * grasp_math.force_error(moved_normals)

    def half_error_fixed_normals(moved: np.ndarray) -> float:
        return 0.5 * grasp_math.grasp_error(moved, normals, moment_length)

    numeric_force = _central_difference(half_force_error, positions)
    assert np.linalg.norm(numeric_force) > 1.0
    np.testing.assert_allclose(force_term, numeric_force, atol=1e-6 * np.abs(numeric_force).max())
    numeric_moment = _central_difference(half_error_fixed_normals, positions)
    moment = grasp_math.net_moment(positions, normals)
    np.testing.assert_allclose(
        numeric_moment.ravel(),
        grasp_math.moment_jacobian(positions, normals).T @ moment / moment_length**2,
        rtol=1e-6, atol=1e-9,
    )
    nullspace = grasp_math.force_nullspace_projector(normals, RADIUS)
    projected = (nullspace @ numeric_moment.ravel()).reshape(-1, 3)
    np.testing.assert_allclose(moment_term, projected, atol=1e-6 * np.abs(projected).max())
    # The projection matters here: part of the unprojected moment gradient moves f.
    assert np.linalg.norm(numeric_moment - projected) > 0.1 * np.linalg.norm(numeric_moment)
    np.testing.assert_allclose(
        grasp_math.combined_gradient(positions, normals, RADIUS, moment_length=moment_length),
        force_term + moment_term,
    )
    assert grasp_math.grasp_error(positions, normals, moment_length) == pytest.approx(
        grasp_math.force_error(normals)
        + grasp_math.moment_error(positions, normals) / moment_length**2
    )


def test_the_moment_term_scales_as_one_over_the_length_squared():
    """Halving L multiplies the moment term by 4 and leaves the force term unchanged."""
    positions, normals, _ = _patch_contacts(np.random.default_rng(12), 3, RADIUS)
    force_long, moment_long = grasp_math.gradient_terms(positions, normals, RADIUS, 0.05)
    force_short, moment_short = grasp_math.gradient_terms(positions, normals, RADIUS, 0.025)
    np.testing.assert_array_equal(force_long, force_short)
    assert np.linalg.norm(moment_long) > 1e-3
    np.testing.assert_allclose(moment_short, 4.0 * moment_long)


def _step(positions, normals, **options):
    defaults = dict(step_size=0.01, assumed_radius=RADIUS, moment_length=RADIUS)
    return grasp_math.regrasp_step(positions, normals, **{**defaults, **options})


def test_moment_part_of_the_step_stays_in_the_force_nullspace():
    """J_f @ moment_part ≈ 0, and the step is its force and moment parts' sum."""
    generator = np.random.default_rng(13)
    for _ in range(10):
        count = int(generator.integers(2, 6))
        positions, normals, _ = _patch_contacts(generator, count, RADIUS)
        jacobian = grasp_math.force_jacobian(normals, RADIUS)
        step = _step(positions, normals)
        assert np.linalg.norm(step.moment_part) > 1e-6
        assert np.abs(jacobian @ step.moment_part.ravel()).max() < 1e-9 * np.abs(
            jacobian).max() * np.abs(step.moment_part).max()
        np.testing.assert_allclose(step.displacements, step.force_part + step.moment_part)


@pytest.mark.parametrize("size", [0.005, 0.01, 0.02])
def test_the_step_is_normalised_along_the_negative_gradient(size):
    """The longest displacement is the step size, and the step is the tangent-projected
    negative gradient scaled by one common factor (its direction kept), for any L."""
    generator = np.random.default_rng(15)
    for length in (RADIUS, 0.0254):
        positions, normals, _ = _patch_contacts(generator, 4, RADIUS)
        step = _step(positions, normals, step_size=size, moment_length=length)
        assert np.linalg.norm(step.displacements, axis=1).max() == pytest.approx(size)
        gradient = grasp_math.combined_gradient(positions, normals, RADIUS,
                                                moment_length=length)
        direction = -np.einsum("kij,kj->ki", grasp_math.tangent_projectors(normals), gradient)
        scale = size / np.linalg.norm(direction, axis=1).max()
        np.testing.assert_allclose(step.displacements, scale * direction, atol=1e-15)
        np.testing.assert_allclose(np.einsum("ki,ki->k", step.displacements, normals), 0.0,
                                   atol=1e-15)


def test_moment_share_is_a_fraction_and_zero_without_the_moment():
    """moment_share is in [0, 1]; 0 for a force-only step and for a zero step; 1 for a
    pure couple (f = 0, so the force part is 0)."""
    generator = np.random.default_rng(14)
    for _ in range(10):
        positions, normals, _ = _patch_contacts(generator, int(generator.integers(2, 6)),
                                                RADIUS)
        share = _step(positions, normals).moment_share
        assert 0.0 < share < 1.0
        assert _step(positions, normals, use_moment=False).moment_share == 0.0
    antipodal = np.array([[RADIUS, 0.0, 0.0], [-RADIUS, 0.0, 0.0]])
    opposed = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert _step(antipodal, opposed).moment_share == 0.0
    couple = antipodal + np.array([[0.0, 0.0, 0.01], [0.0, 0.0, -0.01]])
    assert _step(couple, opposed).moment_share == pytest.approx(1.0)


def test_a_couple_is_reduced_by_the_moment_step():
    """Offset antipodal contacts (f = 0, m ≠ 0): the step is all moment, moves each contact
    by the step size, and lowers the couple to first order (the linear model's moment
    shrinks)."""
    positions = np.array([[RADIUS, 0.0, 0.01], [-RADIUS, 0.0, -0.01]])
    normals = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    moment = grasp_math.net_moment(positions, normals)
    step = _step(positions, normals, step_size=0.004)
    np.testing.assert_allclose(np.linalg.norm(step.displacements, axis=1), 0.004)
    jacobian = grasp_math.moment_jacobian(positions, normals)
    linear = moment + jacobian @ step.displacements.ravel()
    assert np.linalg.norm(linear) < np.linalg.norm(moment)


# --- Hand-made cases. ---


def test_antipodal_contacts_have_zero_wrench_and_do_not_move():
    """Two antipodal contacts: zero net force and moment, zero displacement."""
    positions = np.array([[RADIUS, 0.0, 0.0], [-RADIUS, 0.0, 0.0]])
    normals = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(grasp_math.net_force(normals), 0.0)
    np.testing.assert_allclose(grasp_math.net_moment(positions, normals), 0.0)
    assert grasp_math.force_error(normals) == 0.0
    assert grasp_math.moment_error(positions, normals) == 0.0
    dut = grasp_math.contact_displacements(
        positions, normals, step_size=0.01, assumed_radius=RADIUS,
        moment_length=RADIUS,
    )
    np.testing.assert_allclose(dut, 0.0, atol=1e-15)


def test_offset_antipodal_contacts_have_moment():
    """Two opposed but offset normals: zero force, moment = couple."""
    positions = np.array([[RADIUS, 0.0, 0.01], [-RADIUS, 0.0, -0.01]])
    normals = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(grasp_math.net_force(normals), 0.0)
    # (0.04, 0, 0.01) × (−1, 0, 0) + (−0.04, 0, −0.01) × (1, 0, 0).
    np.testing.assert_allclose(
        grasp_math.net_moment(positions, normals), [0.0, -0.02, 0.0]
    )


def test_three_contacts_at_120_degrees_balance():
    """Three contacts 120° apart on a circle: zero net force and moment."""
    angles = np.deg2rad([10.0, 130.0, 250.0])
    radial = np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], axis=1)
    positions, normals = RADIUS * radial, -radial
    np.testing.assert_allclose(grasp_math.net_force(normals), 0.0, atol=1e-15)
    np.testing.assert_allclose(
        grasp_math.net_moment(positions, normals), 0.0, atol=1e-15
    )


def test_virtual_finger_averages_members():
    """A VF of two contacts: mean position (eq. 5), normalised normal sum (eq. 6)."""
    positions = np.array([[0.0, 0.0, 0.0], [0.02, 0.04, -0.02]])
    normals = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    position, normal = grasp_math.virtual_finger(positions, normals)
    np.testing.assert_allclose(position, [0.01, 0.02, -0.01])
    np.testing.assert_allclose(normal, [np.sqrt(0.5), np.sqrt(0.5), 0.0])


def test_virtual_finger_with_cancelling_normals_falls_back_to_first():
    """A VF whose normals cancel takes its first member's normal."""
    positions = np.zeros((2, 3))
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    _, normal = grasp_math.virtual_finger(positions, normals)
    np.testing.assert_allclose(normal, [0.0, 0.0, 1.0])


def test_single_contact_does_not_move():
    """A single contact gets a zero displacement (nothing to oppose)."""
    dut = grasp_math.contact_displacements(
        np.array([[RADIUS, 0.0, 0.0]]),
        np.array([[-1.0, 0.0, 0.0]]),
        step_size=1.0,
        assumed_radius=RADIUS,
        moment_length=RADIUS,
    )
    assert dut.shape == (1, 3)
    np.testing.assert_array_equal(dut, 0.0)
    assert np.linalg.norm(grasp_math.combined_gradient(
        np.array([[RADIUS, 0.0, 0.0]]), np.array([[-1.0, 0.0, 0.0]]), RADIUS,
        moment_length=RADIUS,
    )) == pytest.approx(0.0)


def test_displacements_are_normalised_and_tangent():
    """The longest displacement is the step size, and δx_i ⟂ n_i."""
    generator = np.random.default_rng(8)
    positions, normals = _sphere_contacts(generator, 5, np.zeros(3), RADIUS)
    dut = grasp_math.contact_displacements(
        positions, normals, step_size=0.005, assumed_radius=RADIUS, moment_length=RADIUS)
    assert np.linalg.norm(dut, axis=1).max() == pytest.approx(0.005)
    np.testing.assert_allclose(np.einsum("ki,ki->k", dut, normals), 0.0, atol=1e-15)


def test_bad_shapes_are_rejected():
    """Mismatched positions and normals raise a ValueError naming the argument."""
    with pytest.raises(ValueError, match="positions"):
        grasp_math.net_moment(np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="assumed_radius"):
        grasp_math.force_jacobian(np.eye(3), 0.0)


# --- Opposition spaces. ---


def _cylinder_contact(angle: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    point = np.array([RADIUS * np.cos(angle), RADIUS * np.sin(angle), height])
    return point, _cylinder_normal(point)


def test_default_spaces_validate():
    """PALMAR and THUMB_FINGERS validate against the hand's region set."""
    spaces = opposition.default_opposition_spaces()
    assert [space.name for space in spaces] == ["palmar", "thumb_fingers"]
    for space in spaces:
        opposition.validate_opposition_space(space, ALL_REGIONS)
    assert spaces[0].move_hand is False and spaces[0].move_arm is True
    spaces[0].virtual_fingers.clear()  # Copies: the module default is intact.
    assert len(opposition.PALMAR.virtual_fingers) == 2


@pytest.mark.parametrize(
    "virtual_fingers, offending",
    [
        ([opposition.VirtualFinger(name="lonely", regions=["thumb_distal"])],
         "virtual_fingers"),
        ([opposition.VirtualFinger(name="empty_vf", regions=[]),
          opposition.VirtualFinger(name="b", regions=["thumb_distal"])],
         "empty_vf"),
        ([opposition.VirtualFinger(name="a", regions=["elbow_pad"]),
          opposition.VirtualFinger(name="b", regions=["thumb_distal"])],
         "elbow_pad"),
        ([opposition.VirtualFinger(name="a", regions=["index_distal"]),
          opposition.VirtualFinger(name="b", regions=["index_distal"])],
         "index_distal"),
    ],
)
def test_validation_failures_name_the_offender(virtual_fingers, offending):
    """Each malformed space raises a one-line ValueError naming the offender."""
    space = opposition.OppositionSpace(name="bad", virtual_fingers=virtual_fingers)
    with pytest.raises(ValueError, match=offending) as info:
        opposition.validate_opposition_space(space, ALL_REGIONS)
    assert "\n" not in str(info.value)


def test_space_displacements_shared_within_virtual_finger():
    """All members of a VF in contact get the VF's (identical, nonzero) step."""
    sensed = {
        "palm_thumb_base": _cylinder_contact(0.0, 0.0),
        "thumb_distal": _cylinder_contact(0.5, 0.01),
        "palm_finger_base": _cylinder_contact(2.4, -0.005),
        "index_distal": _cylinder_contact(2.9, 0.02),
        "middle_distal": _cylinder_contact(3.1, 0.0),
        "ring_proximal": _cylinder_contact(3.5, -0.02),  # Not in the space.
    }
    kwargs = dict(step_size=0.05, assumed_radius=RADIUS, moment_length=RADIUS)
    dut = opposition.space_displacements(opposition.THUMB_FINGERS, sensed, **kwargs)
    assert set(dut) == set(sensed) - {"ring_proximal"}
    np.testing.assert_array_equal(dut["thumb_distal"], dut["palm_thumb_base"])
    for region in ("index_distal", "middle_distal"):
        np.testing.assert_array_equal(dut[region], dut["palm_finger_base"])
    assert np.linalg.norm(dut["palm_finger_base"]) > 0.0
    assert not np.allclose(dut["palm_finger_base"], dut["palm_thumb_base"])
    # The same as contact_displacements on the two VFs (eqs. 5-6).
    fingers = [
        grasp_math.virtual_finger(
            np.array([sensed[r][0] for r in members]),
            np.array([sensed[r][1] for r in members]),
        )
        for members in (
            ["thumb_distal", "palm_thumb_base"],
            ["palm_finger_base", "index_distal", "middle_distal"],
        )
    ]
    expected = grasp_math.contact_displacements(
        np.array([x for x, _ in fingers]), np.array([n for _, n in fingers]), **kwargs
    )
    np.testing.assert_allclose(dut["thumb_distal"], expected[0])
    np.testing.assert_allclose(dut["index_distal"], expected[1])


def test_space_displacements_zero_with_one_virtual_finger_in_contact():
    """With only one VF in contact its members get zero displacement."""
    sensed = {
        "thumb_distal": _cylinder_contact(0.5, 0.01),
        "palm_thumb_base": _cylinder_contact(0.0, 0.0),
    }
    dut = opposition.space_displacements(
        opposition.THUMB_FINGERS,
        sensed,
        step_size=1.0,
        assumed_radius=RADIUS,
        moment_length=RADIUS,
    )
    assert set(dut) == set(sensed)
    for displacement in dut.values():
        np.testing.assert_array_equal(displacement, 0.0)
    probe = opposition.evaluate_space(
        opposition.THUMB_FINGERS, sensed, step_size=1.0,
        assumed_radius=RADIUS, moment_length=RADIUS,
    )
    assert not probe.complete and probe.step is None
    assert probe.missing_fingers == ("fingers",)


def test_space_wrench_over_virtual_fingers():
    """Palmar wrench: opposed palm contacts cancel; none in contact gives zeros."""
    sensed = {
        "palm_thumb_base": _cylinder_contact(0.0, 0.0),
        "palm_finger_base": _cylinder_contact(np.pi, 0.0),
        "thumb_distal": _cylinder_contact(1.0, 0.0),  # Not in palmar.
    }
    force, moment = opposition.space_wrench(opposition.PALMAR, sensed)
    np.testing.assert_allclose(force, 0.0, atol=1e-15)
    np.testing.assert_allclose(moment, 0.0, atol=1e-15)
    sensed["palm_finger_base"] = _cylinder_contact(np.pi / 2, 0.0)
    force, _ = opposition.space_wrench(opposition.PALMAR, sensed)
    assert np.linalg.norm(force) == pytest.approx(np.sqrt(2))
    force, moment = opposition.space_wrench(opposition.PALMAR, {})
    np.testing.assert_array_equal(np.concatenate([force, moment]), 0.0)


def test_order_proximal_to_distal_puts_palmar_first():
    """With palm depth 7 and tips 10-11, palmar is a stage before thumb_fingers."""
    depths = {"palm_thumb_base": 7.0, "palm_finger_base": 7.0, "thumb_distal": 10.0,
              "index_distal": 11.0, "middle_distal": 11.0, "ring_distal": 10.0,
              "little_distal": 10.0}
    thumb_fingers, palmar = opposition.THUMB_FINGERS, opposition.PALMAR
    dut = opposition.order_proximal_to_distal([thumb_fingers, palmar], depths)
    assert [[space.name for space in stage] for stage in dut] == [
        ["palmar"],
        ["thumb_fingers"],
    ]
    merged = opposition.order_proximal_to_distal(
        [thumb_fingers, palmar], depths, tolerance=5.0
    )
    assert [[space.name for space in stage] for stage in merged] == [
        ["palmar", "thumb_fingers"]
    ]


def test_opposition_space_yaml_round_trip():
    """An OppositionSpace survives yaml_dump_typed then yaml_load_typed."""
    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

    for space in opposition.default_opposition_spaces():
        text = yaml_dump_typed(space)
        dut = yaml_load_typed(schema=opposition.OppositionSpace, data=text)
        assert dut == space
    with pytest.raises(Exception, match="bogus"):
        yaml_load_typed(schema=opposition.OppositionSpace, data="bogus: 1\n")


def test_region_depths_from_plant_counts_movable_joints():
    """Depth counts revolute/prismatic joints to the world, not welds."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import (
        PrismaticJoint,
        RevoluteJoint,
        SpatialInertia,
        WeldJoint,
    )

    plant = MultibodyPlant(time_step=0.0)
    robot = plant.AddModelInstance("robot")
    inertia = SpatialInertia.SolidSphereWithMass(1.0, 0.1)
    base, link, palm, tip = (
        plant.AddRigidBody(name, robot, inertia)
        for name in ("base", "link", "palm", "tip")
    )
    plant.AddJoint(WeldJoint("root", plant.world_frame(), base.body_frame(),
                             RigidTransform()))
    plant.AddJoint(RevoluteJoint("shoulder", base.body_frame(), link.body_frame(),
                                 [0.0, 0.0, 1.0]))
    plant.AddJoint(WeldJoint("wrist_mount", link.body_frame(), palm.body_frame(),
                             RigidTransform()))
    plant.AddJoint(PrismaticJoint("finger", palm.body_frame(), tip.body_frame(),
                                  [1.0, 0.0, 0.0]))
    plant.Finalize()
    dut = opposition.region_depths_from_plant(
        plant, {"base_pad": "base", "palm_pad": "palm", "tip_pad": "tip"}, robot
    )
    assert dut == {"base_pad": 0.0, "palm_pad": 1.0, "tip_pad": 2.0}
