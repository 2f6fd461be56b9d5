"""Sea-state generator: analytic derivatives, spectral peaks, determinism, (non)stationarity."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from statsmodels.tsa.stattools import kpss

from swell.motion import (
    PRESETS,
    SeaStateConfig,
    WaveSpectrum,
    dominant_period,
    generate,
    load_sea_state,
)


@pytest.mark.parametrize("preset", ["antarctic_auv", "spir"])
def test_derivatives_agree_with_finite_differences(preset: str) -> None:
    rate = 1000.0
    tr = generate(preset, duration=4.0, rate=rate, seed=5, t0=10.0)
    dt = 1.0 / rate
    p, v, a, r = tr.position, tr.twist_world, tr.acceleration_world, tr.rotation
    fd_lin = (p[2:] - p[:-2]) / (2 * dt)
    fd_ang = np.array([pin.log3(r[k + 1] @ r[k - 1].T) / (2 * dt) for k in range(1, len(tr) - 1)])
    fd_acc = (v[2:] - v[:-2]) / (2 * dt)
    # central differences are O(dt^2): relative error ~ (omega_max dt)^2 / 6 ~ 4e-5
    np.testing.assert_allclose(fd_lin, v[1:-1, :3], atol=1e-4 * np.abs(v[:, :3]).max())
    np.testing.assert_allclose(fd_ang, v[1:-1, 3:], atol=1e-4 * np.abs(v[:, 3:]).max())
    np.testing.assert_allclose(fd_acc, a[1:-1], atol=1e-4 * np.abs(a).max())


@pytest.mark.parametrize("preset", ["antarctic_auv", "spir"])
def test_spectral_peak_matches_configured_period(preset: str) -> None:
    config = PRESETS[preset]
    tr = generate(preset, duration=300.0, rate=20.0, seed=2)
    heave_acc = tr.acceleration_world[:, 2]
    tp = config.peak_period
    assert dominant_period(heave_acc, tr.rate, segment_seconds=60.0) == pytest.approx(tp, rel=0.1)
    # pose-level peaks of the wave-driven DOFs against the analytic response peak
    series = tr.dof_series()
    for dof in ("z", "pitch"):
        expected = config.response_peak_period(dof)
        assert expected == pytest.approx(tp, rel=0.1)
        measured = dominant_period(series[dof], tr.rate, segment_seconds=60.0, band=(0.3, 10.0))
        assert measured == pytest.approx(expected, rel=0.1)


def test_same_seed_same_motion_other_seed_differs() -> None:
    a = generate("spir", duration=10.0, rate=50.0, seed=7)
    b = generate("spir", duration=10.0, rate=50.0, seed=7)
    c = generate("spir", duration=10.0, rate=50.0, seed=8)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.acceleration_world, b.acceleration_world)
    assert np.abs(a.position - c.position).max() > 1e-3


def _kpss_p(x: np.ndarray) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # p-values outside the lookup table are clipped
        return float(kpss(x, regression="c", nlags="auto")[1])


def _segment_mean_ratio(x: np.ndarray, n: int = 4) -> float:
    parts = np.array_split(x, n)
    return float(np.std([p.mean() for p in parts]) / np.mean([p.std() for p in parts]))


def test_spir_is_nonstationary_antarctic_is_not() -> None:
    auv = generate("antarctic_auv", duration=120.0, rate=10.0, seed=1).dof_series()
    spir = generate("spir", duration=120.0, rate=10.0, seed=1).dof_series()
    for dof in ("x", "yaw"):
        # KPSS: null hypothesis "stationary"; statsmodels clips p to [0.01, 0.1]
        assert _kpss_p(auv[dof]) >= 0.1
        assert _kpss_p(spir[dof]) <= 0.02
        # the mean wanders across 30 s segments for the SPIR only
        assert _segment_mean_ratio(auv[dof]) < 0.1
        assert _segment_mean_ratio(spir[dof]) > 1.0


def test_preset_magnitudes_are_documented_scale() -> None:
    d = generate("antarctic_auv", duration=120.0, rate=20.0, seed=0).dof_series()
    assert 0.02 < np.std(d["z"]) < 0.05  # heave ~3 cm
    assert np.radians(1) < np.std(d["pitch"]) < np.radians(4)
    assert np.std(d["yaw"]) < np.radians(0.5)  # axisymmetric: little yaw


def test_pierson_moskowitz_and_long_crested() -> None:
    spec = WaveSpectrum(hs=1.0, tp=8.0, kind="pierson-moskowitz", spreading_s=None)
    omega = np.linspace(0.05, 5, 20000)
    m0 = np.trapezoid(spec.density(omega), omega)
    assert 4 * np.sqrt(m0) == pytest.approx(1.0, rel=0.02)  # Hs = 4 sqrt(m0)
    assert 2 * np.pi / omega[np.argmax(spec.density(omega))] == pytest.approx(8.0, rel=0.01)
    jonswap = WaveSpectrum(hs=1.0, tp=8.0, gamma=3.3)
    m0j = np.trapezoid(jonswap.density(omega), omega)
    assert 4 * np.sqrt(m0j) == pytest.approx(1.0, rel=0.05)


def test_config_toml_round_trip(tmp_path) -> None:
    config = PRESETS["spir"]
    data = config.to_dict()
    back = SeaStateConfig.from_dict(data)
    a = generate(config, duration=5.0, rate=20.0, seed=1)
    b = generate(back, duration=5.0, rate=20.0, seed=1)
    np.testing.assert_array_equal(a.position, b.position)
    toml = tmp_path / "sea.toml"
    toml.write_text('name = "flat"\n[spectrum]\nhs = 0.5\ntp = 2.0\n[response.z]\ngain = 1.0\n')
    flat = load_sea_state(toml)
    tr = generate(flat, duration=60.0, rate=10.0)
    assert np.std(tr.position[:, 2]) == pytest.approx(0.5 / 4, rel=0.2)
    assert np.abs(tr.euler).max() == 0.0


def test_generate_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="unknown sea-state preset"):
        generate("north_sea", 10, 10)
    with pytest.raises(ValueError, match="duration"):
        generate("spir", -1, 10)
    with pytest.raises(ValueError, match="unknown DOF"):
        SeaStateConfig(response={"heave": None})


def test_summary_flags_drift_only_for_spir() -> None:
    from swell.motion import summarize

    auv = summarize(generate("antarctic_auv", duration=150.0, rate=10.0, seed=1))
    spir = summarize(generate("spir", duration=150.0, rate=10.0, seed=1))
    assert all(row["dominant_period"] < 2.0 for row in auv.values())
    assert not any(row["record_limited"] for row in auv.values())
    assert spir["yaw"]["dominant_period"] > 10.0  # slow yaw wander dominates the SPIR's yaw
    assert spir["z"]["wave_band_period"] == pytest.approx(1.2, rel=0.15)
    assert auv["z"]["std"] == pytest.approx(0.033, rel=0.25)
