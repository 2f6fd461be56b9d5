"""EJTM's wrench terms (Eqs. 6.1-6.2, 6.7-6.10): the joint torque J^T R w, the cost c(q) and
its gradient, three ways.

``ejtm_cost`` and ``ejtm_gradient`` are the definitions (the gradient from Pinocchio's exact
Jacobian derivatives, ``Robot.jacobian_derivative``); ``wrench_terms_pinocchio`` is the same from
one frame Jacobian and one kinematics-derivative pass (any joint types); ``wrench_terms`` (numba,
called inside ``_ejtm_kernel.ejtm_tick``) and its numpy form ``wrench_terms_numpy`` compute it
from the frame Jacobian alone, with no further Pinocchio call, for arms whose joints each have
one degree of freedom (revolute, prismatic, helical: ``one_dof_joints``).

The gradient from the Jacobian alone. With w_hat = R w / |w| held fixed and u = G tau_hat
(tau_hat = J^T w_hat), grad_j = w_hat . d(J u)/dq_j (Eq. 6.10 corrected, ``swell.control.ejtm``).
J_k (the base-frame, LOCAL_WORLD_ALIGNED column k at the frame's origin p) is the twist of joint
k referred to p. For a chain of one-degree-of-freedom joints, each joint's twist (referred to a
point fixed in space) changes with an earlier joint j by the Lie bracket,
dJ_k/dq_j = ad(J_j) J_k for j < k and 0 for j >= k, ad([v1; w1]) [v2; w2] =
[w1 x v2 + v1 x w2; w1 x w2] (the bracket is unchanged by referring both twists to another
point; joints not supporting the frame have J_k = 0, and Pinocchio numbers a joint after its
parent, so j < k among the supporting joints means j is an ancestor of k). The reference point
p moves too, dp/dq_j = J_v e_j, which adds [omega x J_v e_j; 0] with omega = J_w u. So

    d(J u)/dq_j = ad(J_j) V_j + [omega x J_v e_j; 0],     V_j = sum_{k > j} J_k u_k,

and, for a local wrench (R = blockdiag(R_base_i, R_base_i) turns with the frame), the term
J_w e_j . ([f_b x (J u)_v] + [m_b x (J u)_w]) with [f_b; m_b] = w_hat (``ejtm_gradient``'s
docstring in ``swell.control.ejtm``). The tests check all three forms against each other and
against finite differences of c.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numba import njit

from swell.robots.model import Robot
from swell.robots.wrench import ExternalWrench, frame_jacobian

_WORLD = pin.ReferenceFrame.WORLD
_IDENTITY = np.eye(3)
_IDENTITY.setflags(write=False)


def torque_weighting(effort_limit: np.ndarray) -> np.ndarray:
    """Diagonal of G (Eq. 6.8): tau_max,i^-2; 0 for joints without a finite limit."""
    limit = np.asarray(effort_limit, dtype=float)
    return np.where(np.isfinite(limit), 1.0 / np.where(np.isfinite(limit), limit, 1.0) ** 2, 0.0)


def one_dof_joints(robot: Robot) -> bool:
    """Whether every joint of ``robot`` has one degree of freedom (``wrench_terms`` applies)."""
    return all(joint.nv == 1 for joint in robot.model.joints[1:])


def _unit_in_base(robot, q, wrench, R_world_base):
    """(frame index, J_i, w_hat = R w / |w| (zero for a zero wrench)) at q."""
    fid = wrench.frame_id(robot)
    jac = frame_jacobian(robot, q, fid)
    w = wrench.in_base(robot, fid, R_world_base)
    norm = float(np.linalg.norm(wrench.wrench))
    if norm == 0:
        return fid, jac, np.zeros(6)
    return fid, jac, w / norm


def ejtm_cost(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    weight: np.ndarray,
    R_world_base: np.ndarray | None = None,
) -> float:
    """c(q) = 1/2 tau_hat^T G tau_hat, tau_hat = J^T R w_hat (Eq. 6.7); ``weight`` = diag(G)."""
    q = robot.check_q(q)
    _, jac, w_hat = _unit_in_base(robot, q, wrench, R_world_base)
    tau_hat = jac.T @ w_hat
    return 0.5 * float(tau_hat @ (weight * tau_hat))


def ejtm_gradient(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    weight: np.ndarray,
    R_world_base: np.ndarray | None = None,
) -> np.ndarray:
    """grad c(q) (Eqs. 6.9-6.10, corrected as in ``swell.control.ejtm``), (n,)."""
    q = robot.check_q(q)
    fid, jac, w_hat = _unit_in_base(robot, q, wrench, R_world_base)
    if not np.any(w_hat):
        return np.zeros(robot.nv)
    tau_hat = jac.T @ w_hat
    g_tau = weight * tau_hat  # G tau_hat
    frame = robot.model.frames[fid].name
    d_jac = robot.jacobian_derivative(q, frame)  # (n, 6, n): d_jac[j] = dJ/dq_j
    grad = np.einsum("jrc,r,c->j", d_jac, w_hat, g_tau)  # tau_hat^T G (dJ/dq_j)^T w_hat
    if wrench.expressed_in == "local":
        # (dR/dq_j) w_hat = [omega_j x f_b; omega_j x m_b]; J (G tau_hat) dotted with it
        omega = jac[3:]  # (3, n)
        jg = jac @ g_tau  # (6,)
        f_b, m_b = w_hat[:3], w_hat[3:]
        grad += np.cross(omega.T, f_b) @ jg[:3] + np.cross(omega.T, m_b) @ jg[3:]
    return grad


def wrench_terms_pinocchio(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    weight: np.ndarray,
    R_world_base: np.ndarray,
) -> tuple[np.ndarray, float, np.ndarray]:
    """(J^T R w, c(q), grad c(q)) of ``wrench_joint_torque``, ``ejtm_cost`` and
    ``ejtm_gradient`` from one frame Jacobian and one first-order kinematics-derivative pass (any
    joint types).

    grad_j = w_hat^T (dJ/dq_j) u with u = G tau_hat is the q-derivative of w_hat . (J u), the
    frame's twist for joint velocity u. Pinocchio differentiates the spatial velocity [v_o; omega]
    (WORLD, at the origin of the base frame); the frame's linear velocity is v_o + omega x p, so

        d(J u)/dq_j = [dv_o/dq_j + d omega/dq_j x p + omega x J_v e_j;  d omega/dq_j]

    and grad = (dV/dq)^T [w_f; p x w_f + w_m] + J_v^T (w_f x omega), [w_f; w_m] = w_hat.
    """
    fid = wrench.frame_id(robot)
    model, data = robot.model, robot.data
    jac = frame_jacobian(robot, q, fid)
    p = data.oMf[fid].translation
    w_base = wrench.in_base(robot, fid, R_world_base)  # R w (Eq. 6.2)
    ext = jac.T @ w_base  # ``wrench_joint_torque``'s J^T R w, from the Jacobian at hand
    w = wrench.wrench
    norm = math.sqrt(float(w.dot(w)))  # ``np.linalg.norm``'s arithmetic, without its checks
    if norm == 0:
        return ext, 0.0, np.zeros(robot.nv)
    w_hat = w_base / norm
    tau_hat = jac.T @ w_hat
    g_tau = weight * tau_hat  # G tau_hat
    cost = 0.5 * float(tau_hat @ g_tau)
    pin.computeForwardKinematicsDerivatives(model, data, q, g_tau, np.zeros(robot.nv))
    dv_dq = pin.getFrameVelocityDerivatives(model, data, fid, _WORLD)[0]
    f_b, m_b = w_hat[:3], w_hat[3:]
    omega = jac[3:] @ g_tau
    at_origin = np.concatenate((f_b, pin.skew(p) @ f_b + m_b))
    grad = dv_dq.T @ at_origin + jac[:3].T @ (pin.skew(f_b) @ omega)
    if wrench.expressed_in == "local":
        jg = jac @ g_tau  # (6,)
        grad += jac[3:].T @ (pin.skew(f_b) @ jg[:3] + pin.skew(m_b) @ jg[3:])
    return ext, cost, grad


def wrench_rotation(
    robot: Robot, wrench: ExternalWrench, fid: int, R_world_base: np.ndarray
) -> np.ndarray:
    """The 3 x 3 matrix Q with R w = [Q^T f; Q^T m] (Eq. 6.2; ``ExternalWrench.in_base``):
    R_world_base for a world wrench, I for a base one, R_base_i^T for a local one (read from
    ``robot.data.oMf[fid]``, which must be current)."""
    if wrench.expressed_in == "world":
        return R_world_base
    if wrench.expressed_in == "base":
        return _IDENTITY
    return robot.data.oMf[fid].rotation.T


@njit(cache=True, nogil=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, nogil=True)
def wrench_terms(jac, wrench, rotation, weight, local, external, grad):
    """J^T R w into ``external``, grad c into ``grad`` (module docstring); returns c. ``jac``
    the acting frame's base-frame Jacobian (6 x n, one-degree-of-freedom joints), ``wrench``
    w (6,), ``rotation`` Q of ``wrench_rotation``, ``weight`` diag(G), ``local`` whether the
    wrench turns with the frame."""
    n = jac.shape[1]
    w_base = np.empty(6)  # R w = [Q^T f; Q^T m]
    for k in range(2):
        for i in range(3):
            w_base[3 * k + i] = (
                wrench[3 * k] * rotation[0, i]
                + wrench[3 * k + 1] * rotation[1, i]
                + wrench[3 * k + 2] * rotation[2, i]
            )
    norm2 = 0.0
    for r in range(6):
        norm2 += wrench[r] * wrench[r]
    u = np.empty(n)  # G tau_hat
    cost = 0.0
    for j in range(n):
        s = 0.0
        for r in range(6):
            s += jac[r, j] * w_base[r]
        external[j] = s
        grad[j] = 0.0
        u[j] = 0.0
    if norm2 == 0.0:
        return 0.0
    norm = np.sqrt(norm2)
    f0, f1, f2 = w_base[0] / norm, w_base[1] / norm, w_base[2] / norm
    m0, m1, m2 = w_base[3] / norm, w_base[4] / norm, w_base[5] / norm
    twist = np.zeros(6)  # J u
    for j in range(n):
        tau_hat = (
            jac[0, j] * f0 + jac[1, j] * f1 + jac[2, j] * f2
            + jac[3, j] * m0 + jac[4, j] * m1 + jac[5, j] * m2
        )  # fmt: skip
        u[j] = weight[j] * tau_hat
        cost += 0.5 * tau_hat * u[j]
        for r in range(6):
            twist[r] += jac[r, j] * u[j]
    o0, o1, o2 = twist[3], twist[4], twist[5]  # omega = J_w u
    if local:  # f_b x (J u)_v + m_b x (J u)_w, dotted with J_w e_j
        a = _cross(f0, f1, f2, twist[0], twist[1], twist[2])
        b = _cross(m0, m1, m2, o0, o1, o2)
        l0, l1, l2 = a[0] + b[0], a[1] + b[1], a[2] + b[2]
    suffix = np.zeros(6)  # V_j = sum_{k > j} J_k u_k
    for j in range(n - 1, -1, -1):
        v0, v1, v2 = jac[0, j], jac[1, j], jac[2, j]
        w0, w1, w2 = jac[3, j], jac[4, j], jac[5, j]
        a = _cross(w0, w1, w2, suffix[0], suffix[1], suffix[2])
        b = _cross(v0, v1, v2, suffix[3], suffix[4], suffix[5])
        c = _cross(o0, o1, o2, v0, v1, v2)
        d = _cross(w0, w1, w2, suffix[3], suffix[4], suffix[5])
        g = (
            f0 * (a[0] + b[0] + c[0]) + f1 * (a[1] + b[1] + c[1]) + f2 * (a[2] + b[2] + c[2])
            + m0 * d[0] + m1 * d[1] + m2 * d[2]
        )  # fmt: skip
        if local:
            g += w0 * l0 + w1 * l1 + w2 * l2
        grad[j] = g
        for r in range(6):
            suffix[r] += jac[r, j] * u[j]
    return cost


def wrench_terms_numpy(
    jac: np.ndarray, wrench: np.ndarray, rotation: np.ndarray, weight: np.ndarray, local: bool
) -> tuple[np.ndarray, float, np.ndarray]:
    """(J^T R w, c, grad c): ``wrench_terms`` in numpy (module docstring)."""
    w_base = (wrench.reshape(2, 3) @ rotation).reshape(6)
    external = jac.T @ w_base
    norm = math.sqrt(float(wrench @ wrench))
    n = jac.shape[1]
    if norm == 0:
        return external, 0.0, np.zeros(n)
    w_hat = w_base / norm
    f_b, m_b = w_hat[:3], w_hat[3:]
    tau_hat = jac.T @ w_hat
    u = weight * tau_hat
    cost = 0.5 * float(tau_hat @ u)
    columns = jac * u  # J_k u_k
    suffix = np.cumsum(columns[:, ::-1], axis=1)[:, ::-1] - columns  # V_j, (6, n)
    omega = jac[3:] @ u
    v, w = jac[:3].T, jac[3:].T  # (n, 3)
    linear = np.cross(w, suffix[:3].T) + np.cross(v, suffix[3:].T) + np.cross(omega, v)
    angular = np.cross(w, suffix[3:].T)
    grad = linear @ f_b + angular @ m_b
    if local:
        twist = jac @ u
        grad += w @ (np.cross(f_b, twist[:3]) + np.cross(m_b, twist[3:]))
    return external, cost, grad
