"""Kinematics shared by the controller and the trial set-up.

`ActuatedKinematics` maps the robot's 19 actuated joints to the plant's
generalized coordinates, through the coupler constraints (a coupled joint
follows q = ratio * q_driver + offset), and gives the translational Jacobians
of points on bodies with respect to the actuated joint rates (the blocks of
the paper's augmented Jacobian, eq. 4). `damped_least_squares` is the
resolved-motion-rate solve.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.optimize import nnls


def damped_least_squares(jacobian: np.ndarray, task_rate: np.ndarray,
                         damping: float) -> np.ndarray:
    """q_dot = J^T (J J^T + lambda^2 I)^-1 x_dot.

    [ours, docs/method.md "A probe, phase by phase"] Damped least squares instead of the paper's
    plain pseudoinverse, so that near singularities (a rigid palm asked to
    move two contacts apart) the rates stay bounded; a quarter of pinv's cost.
    """
    rows = jacobian.shape[0]
    gram = jacobian @ jacobian.T
    gram.flat[::rows + 1] += damping ** 2  # + lambda^2 I, without making I
    return jacobian.T @ np.linalg.solve(gram, task_rate)


def keep_off_least_squares(jacobian: np.ndarray, task_rate: np.ndarray, damping: float,
                           rows: np.ndarray) -> np.ndarray:
    """The damped least-squares rates that move no constrained point toward
    the surface it keeps off [ours, docs/method.md "A probe, phase by phase"]:

        min |J q_dot - x_dot|^2 + lambda^2 |q_dot|^2   subject to   A q_dot <= 0,

    one row of A per point (its approach speed per unit joint rate). Solved
    on its dual, a non-negative least-squares problem: with
    J^T J + lambda^2 I = L L^T, z = L^-1 J^T x_dot and G = L^-1 A^T, the
    multipliers mu >= 0 minimise |G mu - z| and q_dot = L^-T (z - G mu).
    """
    n = jacobian.shape[1]
    hessian = jacobian.T @ jacobian
    hessian.flat[::n + 1] += damping ** 2
    L = np.linalg.cholesky(hessian)
    # (numpy's general solve: for these sizes it is far cheaper than scipy's
    # triangular one, measured 0.03 against 10 ms a call here.)
    z = np.linalg.solve(L, jacobian.T @ task_rate)
    G = np.linalg.solve(L, rows.T)
    mu, _ = nnls(G, z)
    return np.linalg.solve(L.T, z - G @ mu)


class ActuatedKinematics:
    """The robot's actuated joints as the controller sees them.

    Args:
        plant: the finalized plant.
        robot: the robot's model instance.
        coupling: list of (coupled joint name, driver joint name, ratio,
            offset) read from the model's coupler constraints.
    """

    def __init__(self, plant: MultibodyPlant, robot, coupling):
        self.plant = plant
        self.robot = robot
        self.coupling = list(coupling)
        self._world_frame = plant.world_frame()
        self.actuated_joints = []
        for i in plant.GetJointActuatorIndices(robot):
            self.actuated_joints.append(plant.get_joint_actuator(i).joint())
        self.joint_names = [j.name() for j in self.actuated_joints]
        self.num_actuated = len(self.actuated_joints)
        nq, nv = plant.num_positions(), plant.num_velocities()
        # q = C qa + q_offset, v = C va (revolute joints: q and v align).
        self.C = np.zeros((nv, self.num_actuated))
        self.q_offset = np.zeros(nq)
        for column, j in enumerate(self.actuated_joints):
            self.C[j.velocity_start(), column] = 1.0
        for coupled, driver, ratio, offset in coupling:
            jc = plant.GetJointByName(coupled, robot)
            jd = plant.GetJointByName(driver, robot)
            column = self.joint_names.index(jd.name())
            self.C[jc.velocity_start(), column] = ratio
            self.q_offset[jc.position_start()] = offset
        assert nq == nv, "revolute robot expected"
        self.lower = np.array([j.position_lower_limits()[0] for j in self.actuated_joints])
        self.upper = np.array([j.position_upper_limits()[0] for j in self.actuated_joints])
        self.velocity_limit = np.array([j.velocity_upper_limits()[0]
                                        for j in self.actuated_joints])
        self.q_index = np.array([j.position_start() for j in self.actuated_joints])

    def full_positions(self, qa: np.ndarray) -> np.ndarray:
        """All generalized positions (coupled joints included) from actuated."""
        return self.C @ qa + self.q_offset

    def actuated_positions(self, q: np.ndarray) -> np.ndarray:
        return q[self.q_index]

    def points_jacobian(self, context, body_frame, p_BQ: np.ndarray) -> np.ndarray:
        """J (3k x num_actuated) of k points (rows of p_BQ) fixed on one body,
        in the world, rows [x0, y0, z0, x1, ...]: one Drake call for all."""
        world = self._world_frame
        J_v = self.plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, body_frame, np.asarray(p_BQ).T, world, world)
        return J_v @ self.C

    def frame_jacobian(self, context, frame) -> np.ndarray:
        """Spatial J (6 x num_actuated) of a frame's origin, in the world."""
        J_v = self.plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, frame, np.zeros(3),
            self.plant.world_frame(), self.plant.world_frame())
        return J_v @ self.C


def coupling_from_sdf(sdf_text: str) -> list[tuple[str, str, float, float]]:
    """(coupled, driver, ratio, offset) of every `drake:mimic` in an SDF."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(sdf_text)
    result = []
    for joint in root.iter("joint"):
        for child in joint:
            if child.tag.endswith("mimic"):
                result.append((joint.get("name"), child.get("joint"),
                               float(child.get("multiplier", "1")),
                               float(child.get("offset", "0"))))
    return result


def solve_frame_pose(kin: ActuatedKinematics, context, frame, X_WF_target: RigidTransform,
                     qa_seed: np.ndarray, joint_mask: np.ndarray, *,
                     iterations: int = 300, damping: float = 0.02,
                     tolerance: float = 1e-6) -> tuple[np.ndarray, float]:
    """Inverse kinematics by damped least squares over the masked joints.

    Used only to set a trial's initial condition, before the simulation starts.

    Returns:
        (qa, residual): actuated positions within limits and the final pose
        error (norm of [rotation error (rad), position error (m)]).
    """
    plant = kin.plant
    qa = np.clip(qa_seed.astype(float).copy(), kin.lower, kin.upper)
    residual = np.inf
    for _ in range(iterations):
        plant.SetPositions(context, kin.robot, kin.full_positions(qa))
        X_WF = frame.CalcPoseInWorld(context)
        R_err = X_WF_target.rotation().multiply(X_WF.rotation().inverse())
        w = R_err.ToAngleAxis()
        rot_err = w.axis() * w.angle()
        pos_err = X_WF_target.translation() - X_WF.translation()
        err = np.concatenate([rot_err, pos_err])
        residual = float(np.linalg.norm(err))
        if residual < tolerance:
            break
        J = kin.frame_jacobian(context, frame)[:, joint_mask]
        dq = damped_least_squares(J, err, damping)
        step = np.zeros(kin.num_actuated)
        step[joint_mask] = dq
        qa = np.clip(qa + step, kin.lower, kin.upper)
    return qa, residual
