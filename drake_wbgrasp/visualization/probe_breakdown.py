"""One probe's displacement law taken apart, step by step, with grasp_math's
functions (`explain_probe`), for the notebooks."""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_wbgrasp.controller.probe import ProbeSnapshot
from drake_wbgrasp.grasp import grasp_math
from drake_wbgrasp.grasp.opposition import OppositionSpace
from drake_wbgrasp.scenario.schema import ControllerConfig


@dataclasses.dataclass(frozen=True)
class ProbeBreakdown:
    """Every intermediate quantity of one probe's displacement law.

    k is the number of virtual fingers with a member in contact.

    Attributes:
        space: the active opposition space's name.
        finger_names: (k,) the VFs in contact, in the space's order.
        finger_members: (k,) the member regions in contact of each VF.
        positions: (k, 3) x_VF (eq. 5), m.
        normals: (k, 3) n_VF (eq. 6).
        net_force: f = Σ n_VF.
        net_moment: m = Σ (x_VF − x̄) × n_VF.
        force_error: ε_f = fᵀf (eq. 1).
        moment_error: ε_m = mᵀm (eq. 2).
        moment_length: L, m (the scenario's moment_length, or R if null).
        error: ε = ε_f + ε_m / L², the error the controller logs.
        force_jacobian: J_f (3, 3k).
        moment_jacobian: J_m (3, 3k).
        force_gradient: (k, 3) J_fᵀ f, the force term.
        moment_gradient: (k, 3) J_mᵀ m / L², before projection.
        nullspace: N_f = I − J_f^# J_f (3k, 3k).
        projected_moment_gradient: (k, 3) N_f J_mᵀ m / L².
        gradient: (k, 3) the combined gradient (eq. 3 as docs/method.md reads it).
        force_change_of_moment_step: J_f N_f J_mᵀ m, ≈ 0: the moment step does
            not change f to first order.
        step_scale: the search's step scale at the probe.
        displacements: (k, 3) δx of each VF at that scale, tangent and
            normalised, m; zero when the search did not step from this probe
            (its decision was to go back to the best grasp, or to hold).
        region_displacements: region -> δx, every member executes its VF's
            displacement [paper §4.1].
    """

    space: str
    finger_names: tuple[str, ...]
    finger_members: tuple[tuple[str, ...], ...]
    positions: np.ndarray
    normals: np.ndarray
    net_force: np.ndarray
    net_moment: np.ndarray
    force_error: float
    moment_error: float
    moment_length: float
    error: float
    force_jacobian: np.ndarray
    moment_jacobian: np.ndarray
    force_gradient: np.ndarray
    moment_gradient: np.ndarray
    nullspace: np.ndarray
    projected_moment_gradient: np.ndarray
    gradient: np.ndarray
    force_change_of_moment_step: np.ndarray
    step_scale: float
    displacements: np.ndarray
    region_displacements: dict


def explain_probe(snapshot: ProbeSnapshot, space: OppositionSpace,
                  config: ControllerConfig) -> ProbeBreakdown:
    """Takes one probe's displacement apart, with grasp_math's functions.

    Recomputes what the controller computed at the probe from the probe's
    sensed contacts: the virtual fingers, f, m, the errors, both gradients,
    the nullspace projection and the displacements (which equal the
    snapshot's, for the space's regions).

    Args:
        snapshot: the probe (e.g. `last_probe(grasp, context)`).
        space: the opposition space active at the probe.
        config: the controller's parameters (step size, R, L).
    """
    sensed = {name: (snapshot.positions[i], snapshot.normals[i])
              for i, name in enumerate(snapshot.regions)}
    names, members, positions, normals = [], [], [], []
    for finger in space.virtual_fingers:
        touching = tuple(region for region in finger.regions if region in sensed)
        if not touching:
            continue
        x_vf, n_vf = grasp_math.virtual_finger(
            np.array([sensed[r][0] for r in touching]),
            np.array([sensed[r][1] for r in touching]))
        names.append(finger.name)
        members.append(touching)
        positions.append(x_vf)
        normals.append(n_vf)
    k = len(names)
    positions = np.array(positions).reshape(k, 3)
    normals = np.array(normals).reshape(k, 3)
    R = config.assumed_radius
    L = config.moment_length if config.moment_length is not None else R
    f = grasp_math.net_force(normals)
    m = grasp_math.net_moment(positions, normals)
    J_f = grasp_math.force_jacobian(normals, R)
    J_m = grasp_math.moment_jacobian(positions, normals)
    N_f = grasp_math.force_nullspace_projector(normals, R)
    force_gradient = (J_f.T @ f).reshape(k, 3)
    moment_gradient = (J_m.T @ m).reshape(k, 3) / L**2
    projected = (N_f @ moment_gradient.reshape(-1)).reshape(k, 3)
    if snapshot.decision == "step" and snapshot.complete:
        displacements = grasp_math.contact_displacements(
            positions, normals, step_size=config.step_size * snapshot.step_scale,
            assumed_radius=R, moment_length=L)
    else:
        displacements = np.zeros((k, 3))
    return ProbeBreakdown(
        space=space.name, finger_names=tuple(names), finger_members=tuple(members),
        positions=positions, normals=normals, net_force=f, net_moment=m,
        force_error=float(f @ f), moment_error=float(m @ m), moment_length=L,
        error=float(f @ f + m @ m / L**2),
        force_jacobian=J_f, moment_jacobian=J_m, force_gradient=force_gradient,
        moment_gradient=moment_gradient, nullspace=N_f,
        projected_moment_gradient=projected,
        gradient=grasp_math.combined_gradient(positions, normals, R, moment_length=L),
        force_change_of_moment_step=J_f @ projected.reshape(-1),
        step_scale=snapshot.step_scale, displacements=displacements,
        region_displacements={region: displacements[i] for i, group in enumerate(members)
                              for region in group})

