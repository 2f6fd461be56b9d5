"""The pose fixes of :class:`~swell.estimate.imu_fusion.ImuFusion`: a fix as given checked and
normalised (``check_fix``, ``check_initial_pose``), the record the filter keeps of it
(``FixRecord``) in its key-sorted list (``insert_fix``, ``fixes_to_replay``), the start state a
first fix gives (``start_state``), and the fixes a replay applies packed into the arrays the
compiled replay loop reads (``FixBuffers``).

The filter itself (its IMU nodes, replay and outputs) is in :mod:`swell.estimate.imu_fusion`.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from swell.errors import InvalidArgumentError
from swell.estimate import _fusion_kernels as kernels
from swell.estimate.fusion_config import FixStatus, ImuFusionConfig
from swell.spatial import rotation_to_quaternion

__all__ = [
    "FixBuffers",
    "FixRecord",
    "check_fix",
    "check_initial_pose",
    "fixes_to_replay",
    "insert_fix",
    "start_state",
]

_NO_QUAT = np.array([0.0, 0.0, 0.0, 1.0])
_NO_QUAT.setflags(write=False)


@dataclass(eq=False)
class FixRecord:
    """One pose fix (or the :meth:`~swell.estimate.imu_fusion.ImuFusion.initialize` pose) as the
    filter keeps it, ordered by ``key = (t, seq)``."""

    t: float
    seq: int
    position: np.ndarray
    quaternion: np.ndarray | None  # None: position only
    noise: np.ndarray  # (3, 3) or (6, 6)
    status: FixStatus = FixStatus.WAITING
    from_initialize: bool = False  # made by ImuFusion.initialize(), not a sensor fix
    velocity: np.ndarray | None = None  # initial velocity (initialize() only)
    x0: np.ndarray | None = None  # the start state, when this record starts the filter
    P0: np.ndarray | None = None

    @property
    def key(self) -> tuple[float, int]:
        return (self.t, self.seq)


def insert_fix(records: list[FixRecord], fix: FixRecord) -> None:
    """Insert ``fix`` into ``records``, kept sorted by ``(t, seq)``."""
    bisect.insort(records, fix, key=_key)


def fixes_to_replay(
    records: list[FixRecord], after: float | None, start: FixRecord | None, t_last: float
) -> list[FixRecord]:
    """The live fixes (``records``, sorted by key) a replay applies, up to the stamp ``t_last``
    of the newest node: those stamped after ``after`` (the stamp of the valid node the replay
    starts from) or, with ``after`` None, those after the start fix ``start`` in key order
    (none if the filter has not started)."""
    if after is not None:
        first = bisect.bisect_right(records, after, key=_stamp)
    elif start is not None:
        first = bisect.bisect_right(records, start.key, key=_key)
    else:
        first = len(records)
    last = bisect.bisect_right(records, t_last, key=_stamp)
    return records[first:last]


def _stamp(fix: FixRecord) -> float:
    return fix.t


def _key(fix: FixRecord) -> tuple[float, int]:
    return fix.key


def check_fix(
    t: float,
    position: np.ndarray,
    attitude: np.ndarray | None,
    covariance: np.ndarray | None,
    default_noise: dict[int, np.ndarray],
) -> tuple[float, np.ndarray, np.ndarray | None, np.ndarray, bool]:
    """The arguments of :meth:`~swell.estimate.imu_fusion.ImuFusion.add_fix` as ``(t, p, q, V,
    finite)``: position (3,), unit quaternion (x, y, z, w) or None, noise (3, 3) or (6, 6)
    (``default_noise[m]`` when ``covariance`` is None), and whether all is finite (with the
    attitude within 10 % of unit norm before it is normalised). Wrong shapes raise
    InvalidArgumentError."""
    p = np.array(position, dtype=np.float64)
    if p.shape != (3,):
        raise InvalidArgumentError(
            f"ImuFusion.add_fix: position must have shape (3,), got {p.shape}", name="position"
        )
    q = None
    if attitude is not None:
        att = np.asarray(attitude, dtype=np.float64)
        if att.shape == (4,):
            q = att.copy()
        elif att.shape == (3, 3):
            q = rotation_to_quaternion(att) if np.isfinite(att).all() else np.full(4, np.nan)
        else:
            raise InvalidArgumentError(
                "ImuFusion.add_fix: attitude must be a (4,) quaternion (x, y, z, w) or a "
                f"(3, 3) rotation matrix, got shape {att.shape}",
                name="attitude",
            )
    m = 3 if q is None else 6
    if covariance is None:
        V = default_noise[m]
    else:
        V = np.array(covariance, dtype=np.float64)
        if V.shape != (m, m):
            raise InvalidArgumentError(
                f"ImuFusion.add_fix: covariance must be ({m}, {m}) for a fix "
                f"{'with' if q is not None else 'without'} attitude, got {V.shape}",
                name="covariance",
            )
    t = float(t)
    finite = math.isfinite(t) and np.isfinite(p).all() and np.isfinite(V).all()
    if q is not None:
        norm = float(np.linalg.norm(q)) if np.isfinite(q).all() else math.nan
        finite = finite and abs(norm - 1.0) < 0.1
        q = q / norm if finite else q
    return t, p, q, V, finite


def check_initial_pose(
    t: float,
    position: np.ndarray,
    rotation: np.ndarray,
    pose_covariance: np.ndarray,
    velocity: np.ndarray | None,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The arguments of :meth:`~swell.estimate.imu_fusion.ImuFusion.initialize` as ``(t, p, q,
    cov, v)`` (velocity zero when None); wrong shapes or non-finite values raise
    InvalidArgumentError."""
    cov = np.array(pose_covariance, dtype=np.float64)
    rot = np.asarray(rotation, dtype=np.float64)
    q = rotation_to_quaternion(rot) if rot.shape == (3, 3) else rot / np.linalg.norm(rot)
    p = np.array(position, dtype=np.float64)
    v = np.zeros(3) if velocity is None else np.array(velocity, dtype=np.float64)
    if cov.shape != (6, 6) or q.shape != (4,) or p.shape != (3,) or v.shape != (3,):
        raise InvalidArgumentError(
            "ImuFusion.initialize: need position (3,), rotation (4,) or (3, 3), "
            f"pose_covariance (6, 6), velocity (3,); got {p.shape}, {rot.shape}, "
            f"{cov.shape}, {v.shape}",
            name="pose_covariance",
        )
    values = (float(t), *p, *q, *v, *cov.ravel())
    if not all(math.isfinite(val) for val in values):
        raise InvalidArgumentError(
            "ImuFusion.initialize: t, position, rotation, velocity and pose_covariance "
            "must be finite",
            name="t",
        )
    return float(t), p, q, cov, v


def start_state(fix: FixRecord, config: ImuFusionConfig) -> tuple[np.ndarray, np.ndarray]:
    """The nominal state and 15-D error covariance the filter starts from at ``fix``: its pose
    (and velocity, if given; else zero), zero biases; the pose block of the covariance is the
    fix's own ``[dp; dtheta]`` covariance, velocity and biases get the config's priors."""
    x0 = np.zeros(kernels.NOMINAL_SIZE)
    x0[0:3] = fix.position
    if fix.velocity is not None:
        x0[3:6] = fix.velocity
    x0[6:10] = fix.quaternion
    P0 = np.zeros((kernels.ERROR_SIZE, kernels.ERROR_SIZE))
    V = fix.noise
    P0[0:3, 0:3] = V[0:3, 0:3]
    P0[0:3, 6:9] = V[0:3, 3:6]
    P0[6:9, 0:3] = V[3:6, 0:3]
    P0[6:9, 6:9] = V[3:6, 3:6]
    P0[3:6, 3:6] = np.eye(3) * config.initial_velocity_std**2
    P0[9:12, 9:12] = np.eye(3) * config.initial_accel_bias_std**2
    P0[12:15, 12:15] = np.eye(3) * config.initial_gyro_bias_std**2
    return x0, P0


class FixBuffers:
    """The fixes one replay applies, packed for :func:`~swell.estimate._fusion_kernels.replay`:
    stamps ``t`` (n,), positions ``p`` (n, 3), quaternions ``q`` (n, 4; identity for a
    position-only fix), noise ``V`` (n, 6, 6; only the (3, 3) block for position only), whether
    each has an attitude ``att``, its chi-square ``gate``, and the ``nis`` the kernel writes back
    (NaN for a fix not reached). Grown, never shrunk, so a replay allocates nothing."""

    def __init__(self, n: int) -> None:
        self.grow(n)

    def grow(self, n: int) -> None:
        cap = max(16, 2 * n)
        self.t = np.empty(cap)
        self.p = np.empty((cap, 3))
        self.q = np.empty((cap, 4))
        self.V = np.zeros((cap, 6, 6))
        self.att = np.zeros(cap, dtype=bool)
        self.gate = np.empty(cap)
        self.nis = np.empty(cap)

    def pack(self, used: list[FixRecord], gate: dict[int, float]) -> int:
        """Write ``used`` into the buffers (growing them if needed) and return how many."""
        n = len(used)
        if n > self.t.shape[0]:
            self.grow(n)
        fix_t, fix_p, fix_q, fix_V = self.t, self.p, self.q, self.V
        fix_att, fix_gate, nis = self.att, self.gate, self.nis
        for i, fix in enumerate(used):
            fix_t[i] = fix.t
            fix_p[i] = fix.position
            att = fix.quaternion is not None
            fix_att[i] = att
            if att:
                fix_q[i] = fix.quaternion
                fix_V[i] = fix.noise
                fix_gate[i] = gate[6]
            else:
                fix_q[i] = _NO_QUAT
                fix_V[i, :3, :3] = fix.noise
                fix_gate[i] = gate[3]
            nis[i] = math.nan
        return n
