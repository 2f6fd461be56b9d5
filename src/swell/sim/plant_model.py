"""How the simulated (true) arm differs from the model the controller is given.

By default the torque plant *is* the controller's model: it shares the controller's ``Robot``
(its Pinocchio model and data) and applies the scenario's ``ExternalWrench`` exactly as the
controller is told of it. A ``PlantModel`` makes the true arm differ, in the ways a real arm
differs from its datasheet model:

- **Payload.** The payload the arm carries is ``payload_mass_scale`` times the mass the
  controller is told (the told payload is read from the scenario's world-frame wrench, see
  ``split_payload``), with its centre of mass at ``payload_com_offset`` from the end-effector
  origin (end-effector axes; the controller assumes it at the origin). A payload that differs
  is carried as a **rigid body** fixed to the acting frame's parent joint
  (``swell.robots.variants.add_payload``): a uniform sphere of ``payload_radius`` (0: a point
  mass). The plant then applies no separate payload wrench (only what the told wrench has
  beyond the payload's weight, e.g. a scenario's extra moment, is still applied as a wrench).
  Why a body rather than the static wrench of the true payload, [-(s m) g; r_world x (-(s m) g)]
  recomputed at every RK4 stage: the body gives that same static torque (the tests check it,
  ``tests/test_plant_model.py``) *and* the payload's inertia, Eq. 6.19 in full, which every
  controller here neglects (Eq. 6.20); on a moving base that includes the payload's loading by
  the base's acceleration, m (g - a), which a weight-only wrench misses. The moment arm turns
  with the end-effector by construction, and the RNEA the plant already runs carries it, so it
  costs no extra Jacobian per stage. ``payload_inertia=True`` carries the told payload as a body
  even when mass and centre match, to isolate the neglected inertia.
- **Links.** ``link_mass_scale`` scales each link's mass and its rotational inertia about its
  centre of mass together, the centre unchanged (``swell.robots.variants.scale_link_inertias``).
- **Joint friction**, in the forward dynamics at every RK4 stage:

      tau_f = -D_v qd - tau_c tanh(qd / v_eps)

  ``viscous_friction`` D_v (N m s/rad) and ``coulomb_friction`` tau_c (N m), a scalar or one
  per joint (virtual joints have none). The sign function is smoothed over ``v_eps``
  (``coulomb_velocity``, default 0.02 rad/s). Near rest the friction acts as a damper of
  rate d_i = D_v,i + tau_c,i / v_eps on joint i, which makes the joint equation stiff: the
  linearised qd' = -M^-1 diag(d) qd has eigenvalues up to about d_i (M^-1)_ii, and RK4 is stable
  on the negative real axis only for h lambda < 2.785. A Sawyer's hand joint has M_77 = 4e-4
  kg m^2 ((M^-1)_77 up to 2.8e3), so 0.3 N m of Coulomb friction smoothed over 0.02 rad/s
  gives h lambda = 37 at the 1 ms substep: unstable. The plant therefore widens the smoothing
  per joint to v_eps,i = max(v_eps, tau_c,i / (kappa / (h w_i) - D_v,i)), w_i the largest
  (M^-1)_ii over q0 and 256 seeded configurations spanning the joint ranges, kappa = 1 (a
  factor 2.8 inside RK4's limit, for the configuration dependence and the joints' coupling:
  with 0.3 N m and 0.05 N m s/rad on every joint, the largest h lambda of the whole
  M^-1 diag(d) over 3000 other random configurations is 1.5 (Sawyer), 1.8 (UR3) and 2.2
  (Robolink); ``tests/test_plant_model.py`` checks it). The widths used are
  ``TorquePlant.friction.velocity``; a widened one is logged. A viscous coefficient alone too
  stiff for the substep (h w_i D_v,i > kappa) is an ``InvalidArgumentError``: use more
  ``substeps``. More substeps also narrow the widened band.

"Exact" (``PlantModel()``, every field at its default, or any model with ``exact`` True): no
copy is made, the plant shares the controller's robot, no body is attached, the told wrench is
applied as today and no friction term is evaluated, so every result is bit-identical to a plant
without a ``PlantModel``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError
from swell.robots.model import Robot
from swell.robots.variants import add_payload, scale_link_inertias
from swell.robots.wrench import ExternalWrench

logger = logging.getLogger(__name__)

RK4_MARGIN = 1.0  # kappa: h * (friction damping rate) per joint, RK4's real-axis limit is 2.785
STABILITY_SAMPLES = 256  # seeded configurations (besides q0) over which (M^-1)_ii is maximised


def _per_joint(value: object, name: str) -> float | tuple[float, ...]:
    """A scalar or a sequence as a float or a tuple of floats (hashable, comparable)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite, a number or one per joint", name)
    return float(arr) if arr.ndim == 0 else tuple(float(v) for v in arr)


@dataclass(frozen=True)
class PlantModel:
    """How the true arm differs from the controller's model (module docstring).

    Attributes:
        payload_mass_scale: the carried payload's mass over the told one (the scenario's
            ``[wrench] payload_mass``), >= 0.
        payload_com_offset: the payload's centre of mass from the end-effector (the wrench's
            frame) origin, m, in that frame's axes (the controller assumes zero).
        payload_radius: radius (m) of the uniform sphere the payload body is; 0: a point mass.
        payload_inertia: carry the told payload as a rigid body even when mass and centre
            match (its inertia, Eq. 6.19, then the only payload mismatch). A payload that
            differs is always a body.
        link_mass_scale: true link mass (and rotational inertia) over the model's, > 0: one
            factor or one per joint's link.
        viscous_friction: D_v, N m s/rad, >= 0, a scalar or one per joint.
        coulomb_friction: tau_c, N m, >= 0, a scalar or one per joint.
        coulomb_velocity: v_eps, rad/s (m/s for a prismatic joint), > 0: the speed over which
            the Coulomb sign is smoothed (widened per joint for RK4 stability, see above).
    """

    payload_mass_scale: float = 1.0
    payload_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    payload_radius: float = 0.0
    payload_inertia: bool = False
    link_mass_scale: float | tuple[float, ...] = 1.0
    viscous_friction: float | tuple[float, ...] = 0.0
    coulomb_friction: float | tuple[float, ...] = 0.0
    coulomb_velocity: float = 0.02

    def __post_init__(self) -> None:
        for name in ("payload_mass_scale", "payload_radius", "coulomb_velocity"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0):
                raise InvalidArgumentError(f"{name} must be finite and >= 0, got {value}", name)
            object.__setattr__(self, name, value)
        if self.coulomb_velocity <= 0:
            raise InvalidArgumentError(
                f"coulomb_velocity must be > 0 rad/s, got {self.coulomb_velocity}",
                "coulomb_velocity",
            )
        offset = np.asarray(self.payload_com_offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise InvalidArgumentError(
                f"payload_com_offset must be 3 finite numbers (m), got {self.payload_com_offset!r}",
                "payload_com_offset",
            )
        object.__setattr__(self, "payload_com_offset", tuple(float(v) for v in offset))
        object.__setattr__(self, "payload_inertia", bool(self.payload_inertia))
        for name in ("link_mass_scale", "viscous_friction", "coulomb_friction"):
            value = _per_joint(getattr(self, name), name)
            low = np.asarray(value)
            if name == "link_mass_scale" and not np.all(low > 0):
                raise InvalidArgumentError(f"{name} must be > 0, got {value}", name)
            if not np.all(low >= 0):
                raise InvalidArgumentError(f"{name} must be >= 0, got {value}", name)
            object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ what differs
    @property
    def payload_differs(self) -> bool:
        """True if the plant carries the payload as a body (scale, offset, radius or the flag)."""
        return (
            self.payload_mass_scale != 1.0
            or any(v != 0.0 for v in self.payload_com_offset)
            or self.payload_radius != 0.0
            or self.payload_inertia
        )

    @property
    def links_differ(self) -> bool:
        return bool(np.any(np.asarray(self.link_mass_scale) != 1.0))

    @property
    def has_friction(self) -> bool:
        return bool(
            np.any(np.asarray(self.viscous_friction) != 0.0)
            or np.any(np.asarray(self.coulomb_friction) != 0.0)
        )

    @property
    def exact(self) -> bool:
        """True if the plant is the controller's model (shared robot, told wrench, no friction)."""
        return not (self.payload_differs or self.links_differ or self.has_friction)

    # ------------------------------------------------------------------ building the plant
    def plant_robot(
        self, robot: Robot, wrench: ExternalWrench | None, gravity_world: np.ndarray
    ) -> tuple[Robot, ExternalWrench | None]:
        """The plant's robot and the wrench it still applies.

        ``robot`` itself and ``wrench`` unchanged when neither the links nor the payload differ
        (friction alone needs no copy). Otherwise a copy with the links scaled and, when the
        payload differs, the true payload attached as a body at the wrench's frame; the wrench
        returned is then the told one without the payload's weight (None if nothing is left).
        """
        if not (self.links_differ or self.payload_differs):
            return robot, wrench
        plant = scale_link_inertias(robot, self.link_mass_scale) if self.links_differ else None
        if not self.payload_differs:
            return plant, wrench
        mass, rest = split_payload(wrench, gravity_world)
        if mass == 0.0:
            raise InvalidArgumentError(
                "the plant model changes the payload (payload_mass_scale, payload_com_offset, "
                "payload_radius or payload_inertia) but the told wrench carries none: give a "
                "world-frame payload wrench ([wrench] payload_mass)",
                "payload_mass_scale",
            )
        carried = self.payload_mass_scale * mass
        plant = add_payload(
            robot if plant is None else plant,
            carried,
            self.payload_com_offset,
            self.payload_radius,
            wrench.frame,
        )
        return plant, rest

    def friction(self, robot: Robot, h: float, q0: np.ndarray) -> JointFriction | None:
        """The joint friction for substep ``h`` (s) on ``robot`` (the plant's), None without
        any; the Coulomb smoothing widened where RK4 needs it (module docstring)."""
        if not self.has_friction:
            return None
        viscous = _joint_values(robot, self.viscous_friction, "viscous_friction")
        coulomb = _joint_values(robot, self.coulomb_friction, "coulomb_friction")
        worst = largest_inverse_mass_diagonal(robot, q0)
        rate_limit = RK4_MARGIN / (h * worst)  # largest stable damping rate per joint, 1/s
        room = rate_limit - viscous
        stiff = (viscous > 0) & (room <= 0)
        if stiff.any():
            j = int(np.flatnonzero(stiff)[0])
            raise InvalidArgumentError(
                f"viscous friction {viscous[j]} N m s/rad on joint {robot.joint_names[j]!r} is "
                f"too stiff for the {h * 1e3:g} ms substep (h (M^-1)_ii D = "
                f"{h * worst[j] * viscous[j]:.2f} > {RK4_MARGIN}): use more substeps",
                "viscous_friction",
            )
        velocity = np.full(robot.nv, self.coulomb_velocity)
        sliding = coulomb > 0
        velocity[sliding] = np.maximum(self.coulomb_velocity, coulomb[sliding] / room[sliding])
        widened = velocity > self.coulomb_velocity
        if widened.any():
            logger.info(
                "torque plant: Coulomb smoothing widened from %g rad/s to %s on joints %s for "
                "RK4 stability at the %g ms substep",
                self.coulomb_velocity,
                np.round(velocity[widened], 4).tolist(),
                [robot.joint_names[j] for j in np.flatnonzero(widened)],
                h * 1e3,
            )
        return JointFriction(viscous, coulomb, velocity)


@dataclass(frozen=True)
class JointFriction:
    """Per-joint friction tau_f = -viscous qd - coulomb tanh(qd / velocity) (N m), arrays of
    length nv (read-only); zero on virtual joints."""

    viscous: np.ndarray
    coulomb: np.ndarray
    velocity: np.ndarray
    _inverse_velocity: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("viscous", "coulomb", "velocity"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not np.all(self.velocity > 0):
            raise InvalidArgumentError("friction velocity must be > 0 on every joint", "velocity")
        inverse = 1.0 / self.velocity
        inverse.setflags(write=False)
        object.__setattr__(self, "_inverse_velocity", inverse)

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """tau_f at joint velocities ``dq`` (N m), opposing the motion."""
        return -self.viscous * dq - self.coulomb * np.tanh(dq * self._inverse_velocity)


def _joint_values(robot: Robot, value: float | tuple[float, ...], name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    arr = np.full(robot.nv, float(arr)) if arr.ndim == 0 else arr.copy()
    if arr.shape != (robot.nv,):
        raise InvalidArgumentError(
            f"{name} must be one number or {robot.nv} for robot {robot.name!r}, got {value!r}",
            name,
        )
    arr[robot.virtual] = 0.0  # massless virtual joints have no friction
    return arr


def largest_inverse_mass_diagonal(robot: Robot, q0: np.ndarray) -> np.ndarray:
    """Per joint, the largest (M^-1)_ii (of the real joints' block) over ``q0`` and
    ``STABILITY_SAMPLES`` configurations drawn with seed 0 over the whole joint ranges; inf on
    virtual joints (they carry no friction)."""
    rng = np.random.default_rng(0)
    real = ~robot.virtual
    block = np.ix_(real, real)
    worst = np.zeros(int(real.sum()))
    for k in range(STABILITY_SAMPLES + 1):
        q = q0 if k == 0 else robot.random_configuration(rng, margin=0.0)
        mass = pin.crba(robot.model, robot.data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        worst = np.maximum(worst, np.diag(np.linalg.inv(mass[block])))
    out = np.full(robot.nv, np.inf)
    out[real] = worst
    return out


def split_payload(
    wrench: ExternalWrench | None, gravity_world: np.ndarray
) -> tuple[float, ExternalWrench | None]:
    """The told payload mass in ``wrench`` and the rest of the wrench.

    A world-frame wrench holding a payload applies [-m g; 0] (``ExternalWrench.payload``,
    Eq. 6.20): m = -f . g / |g|^2, the part of the force along gravity. The rest, the wrench
    minus [-m g; 0] (e.g. an extra moment), is returned as an ``ExternalWrench`` at the same
    frame, or None if it is zero. Mass 0 (and ``wrench`` as it is) for no wrench, a base- or
    local-frame wrench, or zero gravity.
    """
    if wrench is None or wrench.expressed_in != "world":
        return 0.0, wrench
    g = np.asarray(gravity_world, dtype=float)
    gg = float(g @ g)
    if gg == 0.0:
        return 0.0, wrench
    mass = max(-float(wrench.wrench[:3] @ g) / gg, 0.0)
    rest = wrench.wrench - np.concatenate((-mass * g, np.zeros(3)))
    rest[:3][np.abs(rest[:3]) < 1e-12 * max(1.0, mass * np.sqrt(gg))] = 0.0
    if not np.any(rest):
        return mass, None
    return mass, ExternalWrench(rest, wrench.frame, "world")
