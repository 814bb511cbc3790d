"""Net-wrench grasp errors, their gradients and the contact displacement law.

This module is the home of the grasp controller's mathematics (Platt, Fagg &
Grupen, ICRA 2003, §3 and eqs. 5-6 of §4.1). It is pure numpy so that it can
be tested alone against finite differences; nothing here knows about Drake.

Conventions (all functions):
  * ``positions`` is a ``(k, 3)`` array of contact positions x_i in the world
    frame, metres.
  * ``normals`` is a ``(k, 3)`` array of unit contact normals n_i in the world
    frame. n_i is the direction of the unit force the robot applies ON the
    object, so it points into the object. [paper §3] each contact applies a
    unit force along its sensed normal (docs/method.md on reading "tangential").
    Normals are used as given; callers pass unit vectors.
  * Jacobians are ``(3, 3k)``: column block i is the derivative with respect to
    x_i; the generalised contact position is x = (x_1, ..., x_k) stacked.

Monogram-style names are not used here because every quantity is in the world
frame W; the functions work on plain contact sets.
"""

import dataclasses

import numpy as np

# [ours] Relative singular-value cutoff for the pseudoinverse of J_f. J_f is
# rank deficient for a single contact or for parallel normals (every P_i then
# shares the same null direction), and nearly so for nearly parallel normals.
_PINV_RCOND = 1e-9

# [ours] Below this norm a sum of unit normals counts as zero (virtual finger).
_ZERO_NORMAL_SUM = 1e-9


def _as_contacts(
    positions: np.ndarray | None, normals: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray]:
    """Checks and converts a contact set to float ``(k, 3)`` arrays.

    Args:
        positions: Contact positions, ``(k, 3)``, or None when not needed.
        normals: Contact normals, ``(k, 3)``.

    Returns:
        ``(positions, normals)`` as float arrays of shape ``(k, 3)``.

    Raises:
        ValueError: If a shape is not ``(k, 3)`` or the two counts differ.
    """
    normals = _as_points(normals, "normals")
    if positions is None:
        return None, normals
    positions = _as_points(positions, "positions")
    if positions.shape != normals.shape:
        raise ValueError(
            f"positions: shape {positions.shape} is not allowed; expected "
            f"{normals.shape} to match normals"
        )
    return positions, normals


def _as_points(values: np.ndarray, field: str) -> np.ndarray:
    """`values` as a float ``(k, 3)`` array (empty: ``(0, 3)``); a
    ValueError naming `field` if the shape is not ``(k, 3)``."""
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        array = array.reshape(0, 3)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(
            f"{field}: shape {array.shape} is not allowed; expected (k, 3)"
        )
    return array


def skew(vector: np.ndarray) -> np.ndarray:
    """Returns the cross-product matrix [v]× with [v]× a = v × a.

    Args:
        vector: A 3-vector v.

    Returns:
        The ``(3, 3)`` skew-symmetric matrix [v]×.
    """
    vx, vy, vz = np.asarray(vector, dtype=float)
    return np.array([[0.0, -vz, vy], [vz, 0.0, -vx], [-vy, vx, 0.0]])


def net_force(normals: np.ndarray) -> np.ndarray:
    """Net force of unit contact forces, f = Σ n_i.

    [paper §3.1] every contact applies a unit force along its normal; eq. 1
    uses ε_f = fᵀf.

    Args:
        normals: Unit contact normals, ``(k, 3)``, pointing into the object.

    Returns:
        f, ``(3,)``, in units of the contact force (N for unit newton forces).
        Zero for an empty contact set.
    """
    _, normals = _as_contacts(None, normals)
    return normals.sum(axis=0)


def contact_centroid(positions: np.ndarray) -> np.ndarray:
    """Centroid x̄ of the contact positions (the moment reference point).

    Args:
        positions: Contact positions, ``(k, 3)``, metres.

    Returns:
        x̄, ``(3,)``, metres; zero for an empty set.
    """
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    if positions.shape[0] == 0:
        return np.zeros(3)
    return positions.mean(axis=0)


def net_moment(positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Net moment about the contacts' centroid, m = Σ (x_i − x̄) × n_i.

    [ours, after Platt et al. T-RO 2010] the object's centre is unknown to the
    controller, so the moment is taken about the centroid x̄ of the contacts
    given (docs/method.md). Eq. 2 uses ε_m = mᵀm.

    Args:
        positions: Contact positions, ``(k, 3)``, metres.
        normals: Unit contact normals, ``(k, 3)``.

    Returns:
        m, ``(3,)``, in force units × metres; zero for an empty set.
    """
    positions, normals = _as_contacts(positions, normals)
    if positions.shape[0] == 0:
        return np.zeros(3)
    lever_arms = positions - contact_centroid(positions)
    return np.cross(lever_arms, normals).sum(axis=0)


def force_error(normals: np.ndarray) -> float:
    """Force error ε_f = fᵀf (eq. 1).

    Args:
        normals: Unit contact normals, ``(k, 3)``.

    Returns:
        ε_f, squared force units.
    """
    f = net_force(normals)
    return float(f @ f)


def moment_error(positions: np.ndarray, normals: np.ndarray) -> float:
    """Moment error ε_m = mᵀm (eq. 2), moment about the contacts' centroid.

    Args:
        positions: Contact positions, ``(k, 3)``, metres.
        normals: Unit contact normals, ``(k, 3)``.

    Returns:
        ε_m, squared moment units.
    """
    m = net_moment(positions, normals)
    return float(m @ m)


def tangent_projectors(normals: np.ndarray) -> np.ndarray:
    """Projectors onto the contacts' tangent planes, P_i = I − n_i n_iᵀ.

    Args:
        normals: Unit contact normals, ``(k, 3)``.

    Returns:
        ``(k, 3, 3)`` array; entry i is P_i.
    """
    _, normals = _as_contacts(None, normals)
    return np.eye(3)[np.newaxis, :, :] - np.einsum("ki,kj->kij", normals, normals)


def force_jacobian(normals: np.ndarray, assumed_radius: float) -> np.ndarray:
    """Jacobian of the net force with respect to the contact positions.

    The object's geometry is unknown, so each contact's normal is modelled as
    that of a sphere of radius R touching the object at the contact
    ([ours, after T-RO 2010], docs/method.md): ∂n_i/∂x_i = −P_i / R. With the
    normal pointing into the object, sliding a contact by a tangent vector t
    turns its normal by −t/R. Hence J_f = [−P_1/R ... −P_k/R].

    The model is exact to first order on a sphere of radius R. On other
    surfaces it is exact only along directions whose normal curvature is 1/R:
    along a cylinder's axis, or anywhere on a plane, the true derivative is
    zero while the model's is not.

    Args:
        normals: Unit contact normals, ``(k, 3)``.
        assumed_radius: R, metres, > 0.

    Returns:
        J_f, ``(3, 3k)``.

    Raises:
        ValueError: If ``assumed_radius`` is not positive.
    """
    if not assumed_radius > 0.0:
        raise ValueError(
            f"assumed_radius: {assumed_radius} is not allowed; expected > 0 m"
        )
    projectors = tangent_projectors(normals)
    # Lay the (k, 3, 3) blocks side by side: row r, column 3i + c = P_i[r, c].
    return -np.transpose(projectors, (1, 0, 2)).reshape(3, -1) / assumed_radius


def moment_jacobian(positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Jacobian of the net moment with the normals held fixed.

    [ours] The surface is treated as locally flat, so moving a contact does not
    change its normal (docs/method.md). Differentiating
    m = Σ x_i × n_i − x̄ × f with x̄ = Σ x_i / k gives, exactly,

        ∂m/∂x_i = −[n_i]× + [f]× / k,

    the second term coming from the centroid moving with the contact. When the
    net force f is zero this reduces to the plain −[n_i]× (the moment is then
    independent of the reference point).

    Args:
        positions: Contact positions, ``(k, 3)``, metres. Only their count
            matters: with fixed normals m is linear in the positions.
        normals: Unit contact normals, ``(k, 3)``.

    Returns:
        J_m, ``(3, 3k)``.
    """
    positions, normals = _as_contacts(positions, normals)
    count = normals.shape[0]
    if count == 0:
        return np.zeros((3, 0))
    centroid_term = skew(net_force(normals)) / count
    blocks = [-skew(normal) + centroid_term for normal in normals]
    return np.hstack(blocks)


def force_nullspace_projector(
    normals: np.ndarray, assumed_radius: float
) -> np.ndarray:
    """Nullspace projector of the force Jacobian, N_f = I − J_f^# J_f.

    The pseudoinverse drops singular values below a relative cutoff, so N_f is
    a true orthogonal projector even when J_f is rank deficient (one contact,
    parallel normals).

    Args:
        normals: Unit contact normals, ``(k, 3)``.
        assumed_radius: R, metres, > 0.

    Returns:
        N_f, ``(3k, 3k)``, symmetric, with J_f N_f ≈ 0.
    """
    jacobian = force_jacobian(normals, assumed_radius)
    pseudoinverse = np.linalg.pinv(jacobian, rcond=_PINV_RCOND)
    return np.eye(jacobian.shape[1]) - pseudoinverse @ jacobian


def grasp_error(positions: np.ndarray, normals: np.ndarray, moment_length: float) -> float:
    """The combined error ε = ε_f + ε_m / L² (eqs. 1-2 made commensurate).

    ε_f is in force², ε_m in (force × length)²; adding them needs a length L
    (docs/method.md, "Units"). The paper's Robonaut model measured lengths in
    inches, which amounts to L = 0.0254 m; the project's default is the
    assumed radius R of the local-sphere model (see `regrasp_step`).

    Args:
        positions: Contact positions, ``(k, 3)``, metres.
        normals: Unit contact normals, ``(k, 3)``.
        moment_length: L, metres, > 0.

    Returns:
        ε, squared force units.
    """
    _check_length("moment_length", moment_length)
    return force_error(normals) + moment_error(positions, normals) / moment_length**2


def _check_length(field: str, value: float) -> None:
    if not value > 0.0:
        raise ValueError(f"{field}: {value} is not allowed; expected > 0 m")


def gradient_terms(
    positions: np.ndarray,
    normals: np.ndarray,
    assumed_radius: float,
    moment_length: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The two terms of the gradient of "moment subject to force" (eq. 3).

    [paper §3.2] the moment law is projected into the nullspace of the force
    law. Eq. 3 as printed multiplies a 3×3 projector into a 1×3k row; the
    consistent reading (docs/method.md) is

        g = J_fᵀ f + N_f J_mᵀ m / L²,   N_f = I₃ₖ − J_f^# J_f,

    the gradient of ε_f + ε_m / L² with the moment's part restricted to the
    nullspace of J_f. [ours] The factor 2 of ∂(fᵀf)/∂x = 2 J_fᵀ f (and of
    the moment term) is dropped: it is absorbed in the step size.

    Args:
        positions: Contact positions, ``(k, 3)``, metres.
        normals: Unit contact normals, ``(k, 3)``.
        assumed_radius: R of the local-sphere model, metres, > 0.
        moment_length: L of the combined error, metres, > 0.

    Returns:
        ``(force_term, moment_term)``, each ``(k, 3)``; row i is the part of
        the gradient with respect to x_i (force²/m).
    """
    positions, normals = _as_contacts(positions, normals)
    _check_length("moment_length", moment_length)
    count = normals.shape[0]
    if count == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    force_jac = force_jacobian(normals, assumed_radius)
    force_term = force_jac.T @ net_force(normals)
    nullspace = force_nullspace_projector(normals, assumed_radius)
    moment_jac = moment_jacobian(positions, normals)
    moment_term = nullspace @ (moment_jac.T @ net_moment(positions, normals)) / moment_length**2
    return force_term.reshape(count, 3), moment_term.reshape(count, 3)


def combined_gradient(
    positions: np.ndarray,
    normals: np.ndarray,
    assumed_radius: float,
    *,
    moment_length: float,
    use_moment: bool = True,
) -> np.ndarray:
    """Gradient of "moment subject to force" (eq. 3), per contact.

    The sum of `gradient_terms` (or its force term alone).

    Args:
        positions: Contact positions, ``(k, 3)``, metres.
        normals: Unit contact normals, ``(k, 3)``.
        assumed_radius: R of the local-sphere model, metres, > 0.
        moment_length: L of the combined error, metres, > 0.
        use_moment: If False, return the force term J_fᵀ f alone.

    Returns:
        g, ``(k, 3)``; row i is the gradient with respect to x_i.
    """
    force_term, moment_term = gradient_terms(positions, normals, assumed_radius,
                                             moment_length)
    return force_term + moment_term if use_moment else force_term


#: [ours] Below this, m per unit of the normalised step, the gradient has no
#: direction to follow (the contacts are at a stationary point of the error).
_NO_GRADIENT = 1e-12


@dataclasses.dataclass(frozen=True)
class RegraspStep:
    """One regrasp step and what it is made of.

    Attributes:
        displacements: ``(k, 3)`` δx_i, metres.
        force_part: ``(k, 3)`` the force law's part of δx, m.
        moment_part: ``(k, 3)`` the moment law's part of δx, m.
    """

    displacements: np.ndarray
    force_part: np.ndarray
    moment_part: np.ndarray

    @property
    def moment_share(self) -> float:
        """‖moment part‖ / (‖force part‖ + ‖moment part‖), in [0, 1]; 0 for
        a zero step."""
        force, moment = np.linalg.norm(self.force_part), np.linalg.norm(self.moment_part)
        total = force + moment
        return float(moment / total) if total > 0.0 else 0.0


def regrasp_step(
    positions: np.ndarray,
    normals: np.ndarray,
    *,
    step_size: float,
    assumed_radius: float,
    moment_length: float,
    use_moment: bool = True,
) -> RegraspStep:
    """Regrasp displacement of each contact: a step of `step_size` along the
    negative gradient, δx_i = −s P_i g_i / max_j |P_j g_j|.

    [paper §3] the controller displaces the contacts "by a small amount in the
    direction of the negative error gradient": the step is normalised on
    purpose, so that the contact that moves most moves `step_size` (s,
    metres) and the others in proportion (docs/method.md, "Step"). A
    curvature-scaled step (a fraction of the local-sphere model's Newton
    step) stalls where the error has its maximum: two contacts with parallel
    normals (both palm pads on the top of a cylinder) have a vanishing
    gradient there, and the palmar search from such a start barely moved. The
    line search across probes (`search`) makes the normalised step converge:
    it halves the step where the error rises. Displacements are 2-D: each is
    projected onto its contact's tangent plane (lift-off and re-acquisition
    handle the normal direction); the tangent projection keeps the moment
    part in the nullspace of J_f, since J_f P = J_f blockwise, and the common
    scale keeps the step's direction.

    Args:
        positions: Contact positions, ``(k, 3)``, metres.
        normals: Unit contact normals, ``(k, 3)``.
        step_size: s, the longest displacement of a contact, metres, ≥ 0.
        assumed_radius: R of the local-sphere model, metres, > 0.
        moment_length: L of the combined error, metres, > 0.
        use_moment: If False, descend the force error alone.

    Returns:
        The step; all zeros for fewer than two contacts (a single contact has
        nothing to oppose) and where the gradient vanishes.

    Raises:
        ValueError: If ``step_size`` is negative.
    """
    if step_size < 0.0:
        raise ValueError(f"step_size: {step_size} is not allowed; expected >= 0 m")
    positions, normals = _as_contacts(positions, normals)
    count = normals.shape[0]
    zeros = np.zeros((count, 3))
    if count < 2:
        return RegraspStep(zeros, zeros, zeros)
    force_term, moment_term = gradient_terms(positions, normals, assumed_radius,
                                             moment_length)
    if not use_moment:
        moment_term = np.zeros_like(moment_term)
    projectors = tangent_projectors(normals)
    force_dir = -np.einsum("kij,kj->ki", projectors, force_term)
    moment_dir = -np.einsum("kij,kj->ki", projectors, moment_term)
    longest = float(np.linalg.norm(force_dir + moment_dir, axis=1).max())
    if longest * step_size < _NO_GRADIENT:
        return RegraspStep(zeros, zeros, zeros)
    scale = step_size / longest
    force_part, moment_part = scale * force_dir, scale * moment_dir
    return RegraspStep(force_part + moment_part, force_part, moment_part)


def contact_displacements(
    positions: np.ndarray,
    normals: np.ndarray,
    **step_options,
) -> np.ndarray:
    """The displacements of `regrasp_step` alone, ``(k, 3)``, metres."""
    return regrasp_step(positions, normals, **step_options).displacements


def virtual_finger(
    positions: np.ndarray, normals: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Averages a group of contacts into one virtual-finger contact.

    [paper §4.1, eqs. 5-6] x_VF = Σ x_i / |VF|, n_VF = Σ n_i / |Σ n_i|.

    Args:
        positions: Member contact positions, ``(k, 3)``, k ≥ 1, metres.
        normals: Member unit normals, ``(k, 3)``.

    Returns:
        ``(x_vf, n_vf)``: the virtual finger's position ``(3,)`` in metres and
        its unit normal ``(3,)``.

    Raises:
        ValueError: If the group is empty.
    """
    positions, normals = _as_contacts(positions, normals)
    if positions.shape[0] == 0:
        raise ValueError("positions: 0 contacts is not allowed; expected >= 1")
    position = positions.mean(axis=0)
    normal_sum = normals.sum(axis=0)
    length = np.linalg.norm(normal_sum)
    if length < _ZERO_NORMAL_SUM:
        # [ours] Eq. 6 is undefined when the members' normals cancel (e.g. two
        # opposed contacts in one VF). Fall back to the first member's normal
        # direction so the VF still has a unit normal; such a VF applies no
        # net force by itself, and this choice is arbitrary but deterministic.
        first = normals[0]
        return position, first / np.linalg.norm(first)
    return position, normal_sum / length
