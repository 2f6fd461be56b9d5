"""Inverse kinematics: a joint configuration that puts the end-effector at a pose (base frame).

Used to start a simulation on its reference and to check a reference for reachability. Damped
least-squares Newton iterations on the SE(3) log error, from several starting configurations,
keeping joints inside their limits; each step moves the configuration by
``Robot.integrate`` (``pinocchio.integrate``), so continuous joints stay on their circle.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from swell.errors import UnreachableError
from swell.robots.model import Robot


def solve_ik(
    robot: Robot,
    T_base_target: pin.SE3,
    q_init: np.ndarray | None = None,
    position_tolerance: float = 1e-5,
    angle_tolerance: float = 1e-4,
    max_iterations: int = 200,
    restarts: int = 8,
    seed: int = 0,
    what: str = "target pose",
) -> np.ndarray:
    """Joint configuration q with fk(q) = ``T_base_target`` (within tolerances), inside limits.

    Raises ``UnreachableError`` naming the pose and the best residual if no start converges
    (its ``what`` is ``what``, its ``residual`` the best position residual in m).
    """
    rng = np.random.default_rng(seed)
    starts = [robot.home if q_init is None else robot.check_q(q_init, "q_init")]
    starts += [robot.random_configuration(rng, margin=0.1) for _ in range(restarts)]
    best_q, best_err = starts[0], np.inf
    for q in starts:
        q = q.copy()
        for _ in range(max_iterations):
            T = robot.fk(q)
            # error twist in the base frame: translation difference and rotation log
            err = np.concatenate(
                (
                    T_base_target.translation - T.translation,
                    pin.log3(T_base_target.rotation @ T.rotation.T),
                )
            )
            pos_err, ang_err = np.linalg.norm(err[:3]), np.linalg.norm(err[3:])
            if pos_err < position_tolerance and ang_err < angle_tolerance:
                return center_revolute_joints(robot, q)
            jac = robot.jacobian(q)
            step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), err)
            q = robot.clamp(robot.integrate(q, step))[0]
        score = pos_err + 0.1 * ang_err
        if score < best_err:
            best_q, best_err = q, score
    T = robot.fk(best_q)
    residual = float(np.linalg.norm(T_base_target.translation - T.translation))
    raise UnreachableError(
        f"{what} at {np.round(T_base_target.translation, 4).tolist()} m (base frame) is not "
        f"reachable by {robot.name!r} within its joint limits (best residual "
        f"{1000 * residual:.1f} mm)",
        what=what,
        residual=residual,
    )


def center_revolute_joints(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The same pose with each bounded revolute joint moved by a multiple of 2 pi, within its
    limits, as close as possible to the middle of its range (more room to move before a limit).
    Continuous joints (stored as cos, sin) have no range and are left as they are."""
    q = q.copy()
    for j in range(1, robot.model.njoints):
        joint = robot.model.joints[j]
        if joint.nq != 1 or "R" not in joint.shortname().replace("Prismatic", ""):
            continue
        i, v = joint.idx_q, joint.idx_v
        lower, upper = robot.lower[v], robot.upper[v]
        middle = 0.5 * (lower + upper)
        best = q[i]
        for turns in (-2, -1, 1, 2):
            cand = q[i] + turns * 2 * np.pi
            if lower <= cand <= upper and abs(cand - middle) < abs(best - middle):
                best = cand
        q[i] = best
    return q
