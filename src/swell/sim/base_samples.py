"""Base motion over one torque-plant tick, sampled every half RK4 substep (``TorquePlant``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError


@dataclass(frozen=True)
class BaseSamples:
    """Base motion over one control tick at 2 * substeps + 1 instants (half-substep spacing).

    Attributes:
        rotations: (K, 3, 3) R_world_base.
        twists: (K, 6) [v; w] of the base origin, world frame.
        accelerations: (K, 6) [dv/dt; dw/dt], world frame.
        quaternions: (K, 4) the same orientations as quaternions (x, y, z, w), or None to
            convert from ``rotations``.
    """

    rotations: np.ndarray
    twists: np.ndarray
    accelerations: np.ndarray
    quaternions: np.ndarray | None = None

    @classmethod
    def still(cls, count: int, R_world_base: np.ndarray | None = None) -> BaseSamples:
        R = np.eye(3) if R_world_base is None else np.asarray(R_world_base, dtype=float)
        return cls(np.repeat(R[None], count, axis=0), np.zeros((count, 6)), np.zeros((count, 6)))

    def check(self, count: int) -> None:
        """``InvalidArgumentError`` unless every array covers ``count`` instants with its shape
        (the compiled plant tick reads them without bounds checks)."""
        n = np.shape(self.rotations)[0] if np.ndim(self.rotations) else 0
        if n != count:
            raise InvalidArgumentError(
                f"base samples must cover the tick at {count} instants (2 * substeps + 1), got {n}"
            )
        shapes = {
            "rotations": (np.shape(self.rotations), (count, 3, 3)),
            "twists": (np.shape(self.twists), (count, 6)),
            "accelerations": (np.shape(self.accelerations), (count, 6)),
        }
        if self.quaternions is not None:
            shapes["quaternions"] = (np.shape(self.quaternions), (count, 4))
        for name, (shape, want) in shapes.items():
            if shape != want:
                raise InvalidArgumentError(
                    f"base samples: {name} must have shape {want}, got {shape}", name
                )

    def free_flyer(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio free-flyer quaternions (K, 4), velocities (K, 6) and accelerations (K, 6)
        (base frame, spatial; see ``BaseState.free_flyer_velocity``)."""
        R = self.rotations
        R_t = np.swapaxes(R, 1, 2)
        v = np.einsum("kij,kj->ki", R_t, self.twists[:, :3])
        w = np.einsum("kij,kj->ki", R_t, self.twists[:, 3:])
        dv = np.einsum("kij,kj->ki", R_t, self.accelerations[:, :3]) - _cross(w, v)
        dw = np.einsum("kij,kj->ki", R_t, self.accelerations[:, 3:])
        if self.quaternions is not None:
            quats = self.quaternions
        else:
            quats = np.array([pin.Quaternion(r).normalized().coeffs() for r in R])
        return quats, np.hstack((v, w)), np.hstack((dv, dw))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (K, 3) arrays (``np.cross``'s arithmetic without its overhead)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out
