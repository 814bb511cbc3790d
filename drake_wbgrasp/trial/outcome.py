"""How a trial ended: its best and last grasp, their quality, and (if asked)
whether the final grasp holds the object.

The paper judges a grasp by its net force and moment under unit contact
forces. A trial's outcome adds what the grasp-analysis literature asks of the
final grasp (`grasp_quality`: force closure and the Ferrari-Canny epsilon),
on the contacts as sensed and on the true contacts, so that sensing error
shows, and, with `hold_test.enabled`, the physical hold test (`hold_test`).
Evaluation may use the true object; the controller never does.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import QhullError

from drake_wbgrasp.controller.probe import ProbeSnapshot
from drake_wbgrasp.grasp import grasp_quality
from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.object_geometry import object_geometry, object_pose

#: [ours] eps_inf to 0.1 % of the largest wrench (report precision) rather
#: than to round-off: a final grasp's quality then costs tens of ms.
LINF_TOLERANCE = 1e-3

#: [ours] Sensed and true contacts this close (m, and unit normals' components)
#: are the same contacts: round-off.
SAME_CONTACT = 1e-12

#: The outcome's columns of trials.csv, in order (the hold test's follow when
#: it runs: `hold_test.HoldResult.as_row`).
OUTCOME_KEYS = (
    "best_probe", "best_net_force", "best_net_moment", "best_error",
    "last_net_force", "last_net_moment", "last_error",
    "force_closure", "epsilon_l1", "epsilon_linf",
    "force_closure_true", "epsilon_l1_true", "epsilon_linf_true",
    "sensing_position_error_m", "sensing_normal_error_deg",
)


def search_outcome(rows: list[dict]) -> dict:
    """The search's best grasp (of the last space it searched) and its last
    grasp, as logged: net force and moment over the paper's contacts (N,
    N*m) and the active space's error (N^2)."""
    if not rows:
        return dict.fromkeys(OUTCOME_KEYS[:7], math.nan)
    last = rows[-1]
    best_probe = int(last.get("best_probe") or last["probe"])
    best = next((row for row in rows if int(row["probe"]) == best_probe), last)
    return {"best_probe": best_probe, "best_net_force": best["net_force"],
            "best_net_moment": best["net_moment"], "best_error": best["error"],
            "last_net_force": last["net_force"], "last_net_moment": last["net_moment"],
            "last_error": last["error"]}


def true_contacts(scenario: Scenario, positions: np.ndarray, normals: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The true object's surface point nearest each sensed contact position,
    and the object's inward normal there (a cylinder's side or an end cap, a
    box's face, a mesh's triangle: `object_geometry`), world, m. Given the
    sensed normals, the normal at a box's or a mesh's edge is the one of the
    faces' normal cone nearest the sensed normal (`true_normals`): a contact
    on an edge admits every normal between its faces', and taking one face's
    would judge the grasp on a normal it does not have."""
    X_WO = object_pose(scenario.object)
    p_O = X_WO.inverse().multiply(np.asarray(positions, dtype=float).T).T
    geometry = object_geometry(scenario.object)
    points, inward = geometry.nearest_surface(p_O)
    R = X_WO.rotation().matrix()
    if normals is not None:
        n_O = (R.T @ np.asarray(normals, dtype=float).reshape(-1, 3).T).T
        inward = geometry.true_normals(p_O, n_O)
    return (X_WO.multiply(np.array(points).T).T, (R @ np.array(inward).T).T)


def _quality(positions, normals, options) -> dict:
    """`grasp_quality.quality_from_contacts`, or NaN where Qhull cannot
    build the hull (a topology error on nearly degenerate wrenches): an
    evaluation never fails the trial it evaluates."""
    try:
        return grasp_quality.quality_from_contacts(positions, normals, **options)
    except (QhullError, RuntimeError):
        return {"force_closure": math.nan, "epsilon_l1": math.nan, "epsilon_linf": math.nan}


def quality_outcome(scenario: Scenario, snapshot: ProbeSnapshot | None) -> dict:
    """Force closure and the Ferrari-Canny epsilons (L1, L-infinity) of the
    last probe's contacts, as sensed and as they truly are, with mu the
    object's friction coefficient (the pads' is 1, and Drake combines two
    coefficients as 2 a b / (a + b)), torques about the object's centroid
    over its length scale (a round shape's radius, else half its smallest
    bounding-box extent: `object_geometry`); and how far the sensed contacts
    lie from the true ones (largest position error, m, and normal error,
    degrees: `object_geometry.normal_errors_deg`, which on a box or a mesh
    takes every normal the surface has within 2 mm, as at an edge)."""
    keys = OUTCOME_KEYS[7:]
    if snapshot is None or len(snapshot.positions) == 0:
        return dict.fromkeys(keys, math.nan)
    c = scenario.object
    geometry = object_geometry(c)
    mu = 2 * c.mu * 1.0 / (c.mu + 1.0)
    center = object_pose(c).multiply(geometry.centroid)
    length = geometry.length_scale
    options = dict(mu=mu, center=center, length=length, linf_tolerance=LINF_TOLERANCE)
    sensed = _quality(snapshot.positions, snapshot.normals, options)
    points, normals = true_contacts(scenario, snapshot.positions, snapshot.normals)
    # Sensed contacts that are the true ones to round-off (the kinematic
    # world senses the exact surface) have the same quality: not computed
    # twice.
    same = np.allclose(points, snapshot.positions, rtol=0.0, atol=SAME_CONTACT) and \
        np.allclose(normals, snapshot.normals, rtol=0.0, atol=SAME_CONTACT)
    true = sensed if same else _quality(points, normals, options)
    R_OW = object_pose(c).rotation().inverse()
    p_O = (R_OW.matrix() @ (snapshot.positions - object_pose(c).translation()).T).T
    normal_errors = geometry.normal_errors_deg(p_O, (R_OW.matrix() @ snapshot.normals.T).T)

    def closure(q):
        return math.nan if q["force_closure"] is math.nan else int(q["force_closure"])

    return {"force_closure": closure(sensed),
            "epsilon_l1": sensed["epsilon_l1"], "epsilon_linf": sensed["epsilon_linf"],
            "force_closure_true": closure(true),
            "epsilon_l1_true": true["epsilon_l1"], "epsilon_linf_true": true["epsilon_linf"],
            "sensing_position_error_m": float(np.linalg.norm(
                points - snapshot.positions, axis=1).max()),
            "sensing_normal_error_deg": float(normal_errors.max())}
