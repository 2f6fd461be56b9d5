"""Synthetic wave-excited 6-DOF platform motion (stand-in for the thesis's unpublished AUV data).

Model (all terms are closed-form functions of time, so pose, twist and acceleration come from
the same sums and agree to numerical precision):

1. Irregular waves: ``eta(t) = sum_i a_i cos(omega_i t + phi_i)``, ``a_i = sqrt(2 S(omega_i)
   d_omega)`` from a JONSWAP or Pierson-Moskowitz spectrum (significant height ``hs``, peak
   period ``tp``), one random frequency per bin, random phases, and per-component directions
   ``theta_i`` drawn from a cos-2s spreading function around the mean direction. Irregular sea
   as a superposition of sinusoids is the model of Section 2.3.1 (Fig. 2.4) and Eq. 3.13.
2. Tank reflections (optional): each component is mirrored by a wall at distance ``distance``
   with coefficient ``coefficient``, travelling the other way with phase ``2 k_i L``: the
   interference of rebounded waves in a test tank (Section 2.3.1, item 2).
3. Per-DOF response (a motion RAO): for DOF j, ``H_j(omega) = gain_j / (1 - r^2 + 2 i zeta_j r)``,
   ``r = omega / omega_n,j`` (second-order resonance; ``natural_period=None`` gives a flat gain).
   Translations respond to the wave elevation (x, y projected on the wave direction in world,
   z fully); rotations respond to the wave slope ``k_i a_i`` (deep-water ``k = omega^2 / g``)
   projected on the body axes through the encounter angle ``beta_i = theta_i - psi(t)``: pitch
   ~ cos(beta), roll ~ sin(beta), yaw ~ sin(2 beta) (a yaw moment on a body that is not
   axisymmetric, Section 3.6.5, Eqs. 3.38-3.39).
4. Slow drift (optional): a mean drift velocity and yaw rate plus slow random wander (sums of
   long-period sinusoids) in x, y, z and yaw. Because the encounter angle follows the drifting
   heading, the roll/pitch/yaw response amplitudes change over time too: the SPIR's
   nonstationarity (Section 3.6.5).

Orientation is built from the roll, pitch and yaw sums (ZYX, Eq. 3.1, by
:func:`swell.spatial.rpy_to_quaternion`) and the angular velocity and acceleration from their
analytic derivatives through the exact Euler-rate map (:mod:`swell.motion.kinematics`).

Presets are in :data:`PRESETS`; see :func:`antarctic_auv` and :func:`spir` for what their
numbers are based on.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from swell.errors import InvalidArgumentError
from swell.motion.kinematics import angular_acceleration_from_rpy, angular_velocity_from_rpy
from swell.motion.trajectory import DOF_NAMES, GRAVITY, BaseTrajectory
from swell.spatial import rpy_to_quaternion

__all__ = [
    "PRESETS",
    "DofResponse",
    "SeaStateConfig",
    "SlowDrift",
    "TankReflection",
    "WaveSpectrum",
    "antarctic_auv",
    "generate",
    "load_sea_state",
    "spir",
]


@dataclasses.dataclass(frozen=True)
class WaveSpectrum:
    """Wave energy spectrum and directional spreading.

    ``kind``: ``"jonswap"`` (DNV-RP-C205 form, peak enhancement ``gamma``, sigma 0.07/0.09) or
    ``"pierson-moskowitz"`` (``gamma = 1``). ``hs`` significant wave height (m), ``tp`` peak
    period (s). ``direction``: mean direction the waves travel towards, world frame (rad, from
    +x towards +y). ``spreading_s``: exponent of the cos-2s spreading function
    ``D(theta) ~ cos^{2s}((theta - direction) / 2)``; ``None`` means long-crested (one direction).
    ``n_components`` frequencies between ``f_min_ratio`` and ``f_max_ratio`` times the peak
    frequency.
    """

    hs: float = 0.32
    tp: float = 1.2
    kind: Literal["jonswap", "pierson-moskowitz"] = "jonswap"
    gamma: float = 3.3
    direction: float = 0.0
    spreading_s: float | None = None
    n_components: int = 200
    f_min_ratio: float = 0.5
    f_max_ratio: float = 3.0

    def __post_init__(self) -> None:
        if self.hs < 0 or self.tp <= 0:
            raise InvalidArgumentError(
                f"need hs >= 0 m and tp > 0 s, got hs={self.hs}, tp={self.tp}", name="hs"
            )
        if self.kind not in ("jonswap", "pierson-moskowitz"):
            raise InvalidArgumentError(
                f"spectrum kind must be 'jonswap' or 'pierson-moskowitz', got {self.kind!r}",
                name="kind",
            )
        if not 0 < self.f_min_ratio < self.f_max_ratio:
            raise InvalidArgumentError("need 0 < f_min_ratio < f_max_ratio", name="f_min_ratio")
        if self.n_components < 1:
            raise InvalidArgumentError("n_components must be >= 1", name="n_components")

    def density(self, omega: np.ndarray) -> np.ndarray:
        """One-sided spectral density S(omega) in m^2 s / rad."""
        omega = np.asarray(omega, dtype=float)
        wp = 2 * np.pi / self.tp
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            s_pm = (
                (5.0 / 16.0) * self.hs**2 * wp**4 * omega**-5.0 * np.exp(-1.25 * (wp / omega) ** 4)
            )
        s_pm = np.where(omega > 0, s_pm, 0.0)
        if self.kind == "pierson-moskowitz" or self.gamma == 1.0:
            return s_pm
        sigma = np.where(omega <= wp, 0.07, 0.09)
        a_gamma = 1.0 - 0.287 * np.log(self.gamma)
        peak = self.gamma ** np.exp(-((omega - wp) ** 2) / (2 * sigma**2 * wp**2))
        return a_gamma * s_pm * peak


@dataclasses.dataclass(frozen=True)
class DofResponse:
    """Response of one DOF to the waves (a second-order motion RAO).

    ``gain``: static gain, in m per m of wave amplitude for x, y, z and rad per rad of wave slope
    for roll, pitch, yaw. ``natural_period`` (s) and ``damping`` (ratio) of the resonance; None
    for a flat response. ``phase``: extra phase (rad) added to this DOF's response.
    """

    gain: float = 0.0
    natural_period: float | None = None
    damping: float = 0.3
    phase: float = 0.0

    def rao(self, omega: np.ndarray) -> np.ndarray:
        """Complex response H(omega): gain x second-order transfer function x e^{i phase}."""
        omega = np.asarray(omega, dtype=float)
        h = np.full(omega.shape, self.gain, dtype=complex)
        if self.natural_period is not None:
            r = omega * self.natural_period / (2 * np.pi)
            h = h / (1.0 - r**2 + 2j * self.damping * r)
        return h * np.exp(1j * self.phase)


@dataclasses.dataclass(frozen=True)
class TankReflection:
    """Waves rebounding from a tank wall at ``distance`` m with amplitude ratio ``coefficient``."""

    coefficient: float = 0.3
    distance: float = 2.0


@dataclasses.dataclass(frozen=True)
class SlowDrift:
    """Slow drift and yaw of the platform (nonstationary motion, Section 3.6.5).

    ``velocity``: mean drift velocity (vx, vy) in world, m/s. ``yaw_rate``: mean yaw rate, rad/s.
    ``wander_std``: standard deviation of the slow wander of (x, y, z, yaw) in (m, m, m, rad),
    each a sum of ``n_wander`` sinusoids with periods uniform in ``wander_periods`` (s).
    """

    velocity: tuple[float, float] = (0.0, 0.0)
    yaw_rate: float = 0.0
    wander_std: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    wander_periods: tuple[float, float] = (20.0, 120.0)
    n_wander: int = 6


@dataclasses.dataclass(frozen=True)
class SeaStateConfig:
    """Everything the sea-state generator needs (loadable from TOML, see :func:`load_sea_state`)."""

    name: str = "custom"
    spectrum: WaveSpectrum = dataclasses.field(default_factory=WaveSpectrum)
    response: Mapping[str, DofResponse] = dataclasses.field(default_factory=dict)
    reflection: TankReflection | None = None
    drift: SlowDrift | None = None
    initial_yaw: float = 0.0
    description: str = ""

    def __post_init__(self) -> None:
        unknown = set(self.response) - set(DOF_NAMES)
        if unknown:
            raise InvalidArgumentError(
                f"unknown DOF(s) in response: {sorted(unknown)}; use {DOF_NAMES}", name="response"
            )

    @property
    def peak_period(self) -> float:
        """The configured wave peak period ``tp`` (s)."""
        return self.spectrum.tp

    def response_peak_period(self, dof: str) -> float:
        """Period (s) at which this DOF's response spectrum ``|H|^2 S (x k^2)`` peaks."""
        omega = np.linspace(0.2, 4.0, 4000) * 2 * np.pi / self.spectrum.tp
        resp = self.response.get(dof, DofResponse())
        power = np.abs(resp.rao(omega)) ** 2 * self.spectrum.density(omega)
        if dof in ("roll", "pitch", "yaw"):
            power = power * (omega**2 / GRAVITY) ** 2
        return float(2 * np.pi / omega[np.argmax(power)])

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (stored in trajectory metadata, and the TOML layout)."""
        return dataclasses.asdict(self) | {
            "response": {k: dataclasses.asdict(v) for k, v in self.response.items()}
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SeaStateConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise."""
        data = dict(data)
        allowed = {f.name for f in dataclasses.fields(cls)}
        extra = set(data) - allowed
        if extra:
            raise InvalidArgumentError(
                f"unknown sea-state keys {sorted(extra)}; allowed {sorted(allowed)}", name="data"
            )
        if "spectrum" in data:
            data["spectrum"] = WaveSpectrum(**data["spectrum"])
        if "response" in data:
            data["response"] = {k: DofResponse(**v) for k, v in data["response"].items()}
        if data.get("reflection") is not None:
            data["reflection"] = TankReflection(**data["reflection"])
        if data.get("drift") is not None:
            d = dict(data["drift"])
            for key in ("velocity", "wander_std", "wander_periods"):
                if key in d:
                    d[key] = tuple(d[key])
            data["drift"] = SlowDrift(**d)
        return cls(**data)


def load_sea_state(path: str | Path) -> SeaStateConfig:
    """Read a :class:`SeaStateConfig` from TOML (layout of :meth:`SeaStateConfig.to_dict`)."""
    with open(path, "rb") as fh:
        return SeaStateConfig.from_dict(tomllib.load(fh))


# ---------------------------------------------------------------------------- presets
def _tank_vehicle(
    name: str,
    description: str,
    spectrum: dict[str, float],
    gains: dict[str, float],
    resonance: tuple[float, float],
    yaw: DofResponse,
    drift: SlowDrift | None,
) -> SeaStateConfig:
    """A vehicle in the UTS test tank (both presets): the tank's waves (``hs 0.32 m``, ``tp
    1.2 s``, JONSWAP with ``spectrum`` options, 200 components) and wall reflections; surge and
    sway follow the wave elevation a quarter period ahead with a flat gain, heave, roll and pitch
    resonate at ``resonance = (natural period s, damping ratio)``, roll and pitch a quarter period
    behind the wave slope; ``gains`` per DOF."""
    period, damping = resonance
    flat = {"natural_period": None, "phase": np.pi / 2}
    resonant = {"natural_period": period, "damping": damping}
    return SeaStateConfig(
        name=name,
        spectrum=WaveSpectrum(hs=0.32, tp=1.2, kind="jonswap", n_components=200, **spectrum),
        response={
            "x": DofResponse(gain=gains["x"], **flat),
            "y": DofResponse(gain=gains["y"], **flat),
            "z": DofResponse(gain=gains["z"], **resonant),
            "roll": DofResponse(gain=gains["roll"], **resonant, phase=-np.pi / 2),
            "pitch": DofResponse(gain=gains["pitch"], **resonant, phase=-np.pi / 2),
            "yaw": yaw,
        },
        reflection=TankReflection(coefficient=0.25, distance=2.0),
        drift=drift,
        description=description,
    )


def antarctic_auv() -> SeaStateConfig:
    """The 17 kg cylindrical "Antarctic AUV" floating in the UTS test tank.

    Based on: tank waves ~320 mm high, 4 m long (Section 3.6.5) -> ``hs = 0.32`` m; periodicity
    of about 1.2 s in its IMU data (Section 3.5.2) -> ``tp = 1.2`` s, narrow-banded JONSWAP
    (``gamma = 6``, manually generated tank waves) with short-crested spreading from the tank
    geometry and wall reflections (Section 2.3.1). Fully submerged body near the surface: heave
    follows the wave attenuated by ~exp(-k d) (``gain 0.35``) with a damped resonance at the
    wave period; roll and pitch ~ 0.15 of the (steep) wave slope; being axisymmetric it has
    little yaw (Section 3.6.5, Fig. 3.8) and no drift, so the motion is stationary (Section 3.2.3:
    positive-definite autocovariance). Resulting magnitudes (std): heave ~3 cm, surge/sway ~1-2 cm,
    roll/pitch ~2 deg, yaw ~0.1 deg, heave acceleration ~1 m/s^2 -- the scale of the wave-excited
    IMU samples of Figs. 3.2 and 4.5, whose axis values are not given in the text.
    """
    return _tank_vehicle(
        name="antarctic_auv",
        description="Antarctic AUV (17 kg, cylindrical) in a wave tank: stationary, tp 1.2 s",
        spectrum={"gamma": 6.0, "direction": 0.5, "spreading_s": 15.0},
        gains={"x": 0.2, "y": 0.2, "z": 0.35, "roll": 0.15, "pitch": 0.15},
        resonance=(1.2, 0.4),
        yaw=DofResponse(gain=0.01, natural_period=None),
        drift=None,
    )


def spir() -> SeaStateConfig:
    """The 45 kg boxy Submerged Pile Inspection Robot (SPIR) in the same tank.

    Based on: the same tank waves as the Antarctic AUV (Section 2.3.1 item 1: the tank harmonics
    give similar waveforms for both vehicles) -> ``hs 0.32 m, tp 1.2 s``. Heavier and longer: a
    broader, more damped response and stronger pitch; a rectangular body takes a net wave force
    and a yaw moment (Section 3.6.5, Eqs. 3.38-3.39), so it drifts with the waves (1.5 cm/s) and
    turns slowly (0.4 deg/s) with slow wander in x, y, heave (Fig. 3.6: nonstationary heave) and
    yaw; the changing heading changes the roll/pitch/yaw response over time. This makes the
    motion nonstationary, as the thesis found for the SPIR (Section 3.6.5, Fig. 3.6). Resulting
    magnitudes: heave ~3 cm wave motion plus ~2 cm slow wander, roll/pitch ~2-3 deg, yaw turning
    by tens of degrees per minute with ~1 deg of wave yaw (Figs. 3.5, 5.3 show the scale only
    qualitatively).
    """
    return _tank_vehicle(
        name="spir",
        description="SPIR (45 kg, boxy) in a wave tank: nonstationary drift and yaw, tp 1.2 s",
        spectrum={"gamma": 3.3, "direction": 0.0, "spreading_s": 8.0},
        gains={"x": 0.25, "y": 0.25, "z": 0.3, "roll": 0.12, "pitch": 0.2},
        resonance=(1.3, 0.5),
        yaw=DofResponse(gain=0.06, natural_period=1.3, damping=0.5),
        drift=SlowDrift(
            velocity=(0.004, 0.002),
            yaw_rate=np.radians(0.2),
            wander_std=(0.05, 0.05, 0.015, np.radians(3.0)),
            wander_periods=(15.0, 90.0),
            n_wander=6,
        ),
    )


PRESETS: dict[str, SeaStateConfig] = {"antarctic_auv": antarctic_auv(), "spir": spir()}


# ---------------------------------------------------------------------------- generator
@dataclasses.dataclass(frozen=True)
class _Components:
    omega: np.ndarray  # (M,) rad/s
    amp: np.ndarray  # (M,) m
    phase: np.ndarray  # (M,) rad
    theta: np.ndarray  # (M,) rad, travel direction in world
    k: np.ndarray  # (M,) rad/m


def _wave_components(
    spec: WaveSpectrum, refl: TankReflection | None, rng: np.random.Generator
) -> _Components:
    wp = 2 * np.pi / spec.tp
    edges = np.linspace(spec.f_min_ratio * wp, spec.f_max_ratio * wp, spec.n_components + 1)
    d_omega = np.diff(edges)
    omega = edges[:-1] + rng.uniform(0.0, 1.0, spec.n_components) * d_omega
    amp = np.sqrt(2.0 * spec.density(omega) * d_omega)
    phase = rng.uniform(0.0, 2 * np.pi, spec.n_components)
    if spec.spreading_s is None:
        theta = np.full(spec.n_components, spec.direction)
    else:
        grid = np.linspace(-np.pi, np.pi, 2001)
        pdf = np.cos(grid / 2) ** (2 * spec.spreading_s)
        cdf = np.cumsum(pdf)
        cdf /= cdf[-1]
        theta = spec.direction + np.interp(rng.uniform(0, 1, spec.n_components), cdf, grid)
    k = omega**2 / GRAVITY
    if refl is not None and refl.coefficient > 0:
        omega = np.concatenate([omega, omega])
        amp = np.concatenate([amp, refl.coefficient * amp])
        phase = np.concatenate([phase, phase + 2 * k * refl.distance])
        theta = np.concatenate([theta, theta + np.pi])
        k = np.concatenate([k, k])
    return _Components(omega, amp, phase, theta, k)


def _spectral_sum(
    t: np.ndarray, omega: np.ndarray, phase: np.ndarray, coef: np.ndarray, chunk: int = 4096
) -> np.ndarray:
    """Sum ``Re(coef_j e^{i(omega t + phase)})`` and its two time derivatives.

    ``coef`` is (M, K) complex (K independent sums sharing the components). Returns (3, N, K):
    value, first and second derivative. Chunked over time to bound memory.
    """
    out = np.empty((3, t.size, coef.shape[1]))
    c_cos, c_sin = coef.real, coef.imag  # Re(c e^{i a}) = c_r cos a - c_i sin a
    for s in range(0, t.size, chunk):
        arg = np.outer(t[s : s + chunk], omega) + phase
        ca, sa = np.cos(arg), np.sin(arg)
        out[0, s : s + chunk] = ca @ c_cos - sa @ c_sin
        out[1, s : s + chunk] = -(sa * omega) @ c_cos - (ca * omega) @ c_sin
        w2 = omega**2
        out[2, s : s + chunk] = -(ca * w2) @ c_cos + (sa * w2) @ c_sin
    return out


def _drift_terms(
    drift: SlowDrift | None, initial_yaw: float, t: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Drift of (x, y, z, yaw): (3, N, 4) value and two derivatives."""
    out = np.zeros((3, t.size, 4))
    out[0, :, 3] = initial_yaw
    if drift is None:
        return out
    vx, vy = drift.velocity
    out[0, :, 0] += vx * t
    out[1, :, 0] += vx
    out[0, :, 1] += vy * t
    out[1, :, 1] += vy
    out[0, :, 3] += drift.yaw_rate * t
    out[1, :, 3] += drift.yaw_rate
    n = max(int(drift.n_wander), 1)
    lo, hi = drift.wander_periods
    for j, std in enumerate(drift.wander_std):
        periods = rng.uniform(lo, hi, n)
        phases = rng.uniform(0, 2 * np.pi, n)
        if std <= 0:
            continue
        w = 2 * np.pi / periods
        a = np.full(n, std * np.sqrt(2.0 / n))  # sum of n sinusoids with this std
        coef = (a * np.exp(1j * phases))[:, None]
        s = _spectral_sum(t, w, np.zeros(n), coef)
        out[:, :, j] += s[:, :, 0]
    return out


def generate(
    preset: str | SeaStateConfig, duration: float, rate: float, seed: int = 0, t0: float = 0.0
) -> BaseTrajectory:
    """Generate wave-excited base motion at ``rate`` Hz for ``duration`` seconds.

    ``preset`` is a key of :data:`PRESETS` (``"antarctic_auv"``, ``"spir"``) or a
    :class:`SeaStateConfig`. Same seed, same motion. Pose, twist and acceleration are analytic
    (see the module docstring); ``metadata["derivatives"]["estimated"]`` is False.
    """
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise InvalidArgumentError(
                f"unknown sea-state preset {preset!r}; available: {sorted(PRESETS)}", name="preset"
            )
        config = PRESETS[preset]
    elif isinstance(preset, SeaStateConfig):
        config = preset
    else:
        raise TypeError(f"preset must be a preset name or SeaStateConfig, got {type(preset)}")
    if not (np.isfinite(duration) and duration > 0):
        raise InvalidArgumentError(
            f"duration must be positive seconds, got {duration}", name="duration"
        )
    if not (np.isfinite(rate) and rate > 0):
        raise InvalidArgumentError(f"rate must be positive Hz, got {rate}", name="rate")
    n = int(np.floor(duration * rate + 1e-9)) + 1
    t = t0 + np.arange(n) / rate
    rng = np.random.default_rng(seed)
    comp = _wave_components(config.spectrum, config.reflection, rng)
    drift = _drift_terms(config.drift, config.initial_yaw, t, rng)  # (3, N, 4): x, y, z, yaw

    resp = {d: config.response.get(d, DofResponse()) for d in DOF_NAMES}
    # Translations: world-frame projections of the elevation; no heading dependence.
    base = comp.amp.astype(complex)
    coefs = [
        base * resp["x"].rao(comp.omega) * np.cos(comp.theta),
        base * resp["y"].rao(comp.omega) * np.sin(comp.theta),
        base * resp["z"].rao(comp.omega),
    ]
    # Rotations: slope k a projected through the encounter angle beta = theta - psi(t).
    # cos(m beta - b0) = cos(m theta - b0) cos(m psi) + sin(m theta - b0) sin(m psi), so each
    # rotational DOF is g(t) u(t) + h(t) w(t) with u, w ordinary spectral sums.
    rot_spec = {"roll": (1, np.pi / 2), "pitch": (1, 0.0), "yaw": (2, np.pi / 2)}
    slope = comp.amp * comp.k
    for dof, (m, b0) in rot_spec.items():
        h = slope * resp[dof].rao(comp.omega)
        coefs.append(h * np.cos(m * comp.theta - b0))
        coefs.append(h * np.sin(m * comp.theta - b0))
    sums = _spectral_sum(t, comp.omega, comp.phase, np.column_stack(coefs))  # (3, N, 9)

    psi, psi_d, psi_dd = drift[0, :, 3], drift[1, :, 3], drift[2, :, 3]
    q = np.zeros((3, n, 6))
    q[:, :, 0:3] = sums[:, :, 0:3]
    q[:, :, 0] += drift[:, :, 0]
    q[:, :, 1] += drift[:, :, 1]
    q[:, :, 2] += drift[:, :, 2]
    for j, (dof, (m, _)) in enumerate(rot_spec.items()):
        u, w = sums[:, :, 3 + 2 * j], sums[:, :, 4 + 2 * j]
        g = np.cos(m * psi)
        hh = np.sin(m * psi)
        g_d = -m * hh * psi_d
        h_d = m * g * psi_d
        g_dd = -m * m * g * psi_d**2 - m * hh * psi_dd
        h_dd = -m * m * hh * psi_d**2 + m * g * psi_dd
        col = DOF_NAMES.index(dof)
        q[0, :, col] = g * u[0] + hh * w[0]
        q[1, :, col] = g_d * u[0] + g * u[1] + h_d * w[0] + hh * w[1]
        q[2, :, col] = (
            g_dd * u[0] + 2 * g_d * u[1] + g * u[2] + h_dd * w[0] + 2 * h_d * w[1] + hh * w[2]
        )
    q[:, :, 5] += drift[:, :, 3]

    rpy, rpy_d, rpy_dd = q[0, :, 3:], q[1, :, 3:], q[2, :, 3:]
    return BaseTrajectory(
        t=t,
        position=q[0, :, :3],
        quaternion=rpy_to_quaternion(rpy),
        twist_world=np.column_stack([q[1, :, :3], angular_velocity_from_rpy(rpy, rpy_d)]),
        acceleration_world=np.column_stack(
            [q[2, :, :3], angular_acceleration_from_rpy(rpy, rpy_d, rpy_dd)]
        ),
        metadata={
            "source": f"swell.motion.sea.generate(preset={config.name!r})",
            "preset": config.name,
            "seed": int(seed),
            "duration": float(duration),
            "rate": float(rate),
            "sea_state": config.to_dict(),
            "measured_dofs": list(DOF_NAMES),
            "derivatives": {
                "estimated": False,
                "method": "analytic derivatives of the spectral sums",
            },
            "frames": "world z up; base pose R_world_base = Rz(yaw) Ry(pitch) Rx(roll)",
        },
    )
