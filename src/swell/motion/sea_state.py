"""What a sea state is for the generator (:mod:`swell.motion.sea`): wave spectrum, per-DOF
response, tank reflections, slow drift, loadable from TOML; and the two shipped presets, the
thesis's vehicles (:data:`PRESETS`: :func:`antarctic_auv`, :func:`spir`; their docstrings say
what their numbers are based on).
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from swell.errors import InvalidArgumentError
from swell.motion.trajectory import DOF_NAMES, GRAVITY

__all__ = [
    "PRESETS",
    "DofResponse",
    "SeaStateConfig",
    "SlowDrift",
    "TankReflection",
    "WaveSpectrum",
    "antarctic_auv",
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
