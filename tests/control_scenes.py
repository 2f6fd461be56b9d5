"""Scenes shared by the controller tests: one control tick's inputs, a KKT reference solve."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from swell.control import AccelerationReference, ArmState, BaseMotionMeasurement


def tick(robot, q, dq=None, R_world_base=None, offset=(0.0, 0.0, 0.0), acceleration=None):
    """(ArmState, base measurement, reference) for one tick: the base still at the origin with
    orientation ``R_world_base``, the reference at the end-effector's pose moved by ``offset``
    (m, world) with world acceleration ``acceleration`` (default zero) and no twist."""
    R = np.eye(3) if R_world_base is None else R_world_base
    T_world_base = pin.SE3(R, np.zeros(3))
    T = T_world_base * robot.fk(q)
    ref = AccelerationReference(
        (T.translation + np.asarray(offset))[None],
        T.rotation[None],
        np.zeros(6),
        np.zeros(6) if acceleration is None else np.asarray(acceleration, dtype=float),
    )
    base = BaseMotionMeasurement(T_world_base, np.zeros(6), np.zeros(6))
    dq = np.zeros(robot.nv) if dq is None else dq
    return ArmState(np.array(q, dtype=float), np.array(dq, dtype=float)), base, ref


def kkt(weight, jac, b, a):
    """argmin 1/2 (x - a)^T W (x - a) s.t. J x = b, by the KKT system."""
    n, m = weight.shape[0], jac.shape[0]
    matrix = np.block([[weight, jac.T], [jac, np.zeros((m, m))]])
    return np.linalg.solve(matrix, np.concatenate((weight @ a, b)))[:n]
