"""The torque plant (rigid body, prescribed base motion, RK4) and the Chapter 5 scenario."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.robots import load
from swell.robots.dynamics import BaseState, forward_dynamics, torque_split
from swell.sim.metrics import run_metrics
from swell.sim.scenario import ScenarioError, load_scenario, parse_scenario
from swell.sim.study import run_scenario
from swell.sim.torque_plant import BaseSamples, TorquePlant

DT = 0.01


@pytest.fixture(scope="module")
def sawyer():
    return load("sawyer")


def test_energy_is_conserved_with_zero_torque_and_no_gravity(sawyer):
    rng = np.random.default_rng(0)
    plant = TorquePlant(sawyer, DT, sawyer.home, 0.8 * rng.standard_normal(7), 10, np.zeros(3))
    e0 = plant.energy()
    still = BaseSamples.still(plant.samples_per_tick)
    for _ in range(50):
        plant.step(np.zeros(7), still)
    assert plant.limit_hits == 0
    assert e0 > 0.01
    assert abs(plant.energy() - e0) < 1e-6 * e0
    assert np.abs(plant.q - sawyer.home).max() > 0.1  # it did move


def test_energy_balance_under_gravity_and_constant_torque(sawyer):
    """Zero torque: kinetic + potential energy is constant. Constant torque tau: the energy
    gained is the work tau . (q(T) - q(0))."""
    still = BaseSamples.still(21)
    plant = TorquePlant(sawyer, DT, sawyer.home)
    e0 = plant.energy()
    for _ in range(20):
        plant.step(np.zeros(7), still)
    assert plant.limit_hits == 0
    assert np.abs(plant.dq).max() > 0.3  # it fell
    assert abs(plant.energy() - e0) < 1e-6 * abs(e0)

    tau = np.array([2.0, 20.0, -3.0, 8.0, 0.5, -0.5, 0.2])
    plant = TorquePlant(sawyer, DT, sawyer.home)
    e0, q0 = plant.energy(), plant.q.copy()
    for _ in range(10):
        plant.step(tau, still)
    assert plant.limit_hits == 0
    work = tau @ (plant.q - q0)
    assert abs(plant.energy() - e0 - work) < 1e-5 * abs(work) + 1e-8
    assert abs(work) > 0.1


def _moving_base(count: int, seed: int = 1) -> tuple[BaseSamples, BaseState]:
    rng = np.random.default_rng(seed)
    R = pin.exp3(0.1 * rng.standard_normal(3))
    twist, acc = 0.3 * rng.standard_normal(6), 1.0 * rng.standard_normal(6)
    samples = BaseSamples(
        np.repeat(R[None], count, axis=0), np.tile(twist, (count, 1)), np.tile(acc, (count, 1))
    )
    return samples, BaseState(R, twist, acc)


def test_commanded_and_realised_accelerations_agree(sawyer):
    """tau from inverse dynamics on the moving base (Eq. 5.8) gives the commanded qdd: exactly
    at the start of the tick, and on average over a tick to first order in dt."""
    rng = np.random.default_rng(2)
    q0, dq0 = sawyer.home + 0.1 * rng.standard_normal(7), 0.2 * rng.standard_normal(7)
    ddq = rng.standard_normal(7)
    plant = TorquePlant(sawyer, DT, q0, dq0)
    samples, state = _moving_base(plant.samples_per_tick)
    tau = torque_split(sawyer, q0, dq0, ddq, state).total
    quats, v_b, a_b = samples.free_flyer()
    np.testing.assert_allclose(
        plant.acceleration(q0, dq0, tau, quats[0], v_b[0], a_b[0]), ddq, atol=1e-8
    )
    np.testing.assert_allclose(forward_dynamics(sawyer, q0, dq0, tau, state), ddq, atol=1e-8)
    plant.step(tau, samples)
    realised = (plant.dq - dq0) / DT
    assert np.abs(realised - ddq).max() < 0.05 * (1 + np.abs(ddq).max())
    np.testing.assert_allclose(plant.q, q0 + DT * dq0 + 0.5 * DT**2 * ddq, atol=1e-4)


def test_effort_limits_are_clipped_and_reported(sawyer):
    plant = TorquePlant(sawyer, DT, sawyer.home)
    still = BaseSamples.still(plant.samples_per_tick)
    tau = np.zeros(7)
    tau[1] = 500.0
    report = plant.step(tau, still)
    assert report.clipped and plant.torque_clips == 1
    assert report.applied_torque[1] == sawyer.effort_limit[1]
    report = plant.step(np.zeros(7), still)
    assert not report.clipped and plant.torque_clips == 1


def test_joint_limit_stops_are_counted(sawyer):
    q0 = sawyer.home.copy()
    q0[6] = sawyer.upper[6] - 1e-3
    dq0 = np.zeros(7)
    dq0[6] = 2.0
    plant = TorquePlant(sawyer, DT, q0, dq0, gravity_world=np.zeros(3))
    report = plant.step(np.zeros(7), BaseSamples.still(plant.samples_per_tick))
    assert report.limit_hit and plant.limit_hits == 1
    assert plant.q[6] <= sawyer.upper[6] and plant.dq[6] <= 0.0


def test_plant_bad_input(sawyer):
    with pytest.raises(ValueError, match="substeps"):
        TorquePlant(sawyer, DT, sawyer.home, substeps=0)
    with pytest.raises(ValueError, match="q0"):
        TorquePlant(sawyer, DT, np.zeros(3))
    plant = TorquePlant(sawyer, DT, sawyer.home)
    with pytest.raises(ValueError, match="base samples"):
        plant.step(np.zeros(7), BaseSamples.still(5))
    with pytest.raises(ValueError, match="joint torque command"):
        plant.step(np.full(7, np.nan), BaseSamples.still(21))


def _short(methods: list[str], duration: float):
    scenario = load_scenario("ch5_pjtm").shortened(duration, tuning_duration=1.0)
    scenario.methods = [m for m in scenario.methods if m.name in methods]
    scenario.mismatch = None
    return scenario


@pytest.mark.slow
def test_ch5_scenario_short_run_within_limits(tmp_path):
    """A few seconds of the Table 5.2 scenario: every method tracks the line, keeps the torque
    and joint limits, and reports the Table 5.2 metric. The torque figures are drawn from the
    logs.

    Expected deviation from the thesis, pinned on purpose: Table 5.2 has PJTM L = 10 spending 20%
    less torque than WLN (a ratio of 0.80). On our models the gravity prediction saves nothing
    (RESULTS.md, Chapter 5 verdict): the ratio stays within 5% of 1. A change that makes PJTM
    save torque, or cost more, fails here on purpose, so that RESULTS.md is brought up to date.
    """
    result = run_scenario(_short(["wln", "pjtm_L0", "pjtm_L10"], 3.0))
    means = {}
    for name, method in result.methods.items():
        m = method.metrics
        assert not m["diverged"], name
        assert m["position_error_mm"]["mean"] < 5.0, name
        assert m["max_torque_ratio"] <= 1.0 and m["torque_limit_violations"] == 0, name
        assert m["joint_limit_violations"] == 0 and m["plant_torque_clips"] == 0, name
        limit = method.log.effort_limit
        assert np.all(np.abs(method.log.tau_applied[: method.log.n]) <= limit), name
        means[name] = m["sum_abs_torque_Nm"]["mean"]
        assert 10.0 < means[name] < 100.0, name
    thesis_ratio, measured = 0.80, means["pjtm_L10"] / means["wln"]
    assert abs(measured - 1) < 0.05 and abs(measured - thesis_ratio) > 0.1  # see docstring
    assert result.improvement("pjtm_L10", "sum_abs_torque_Nm") is not None
    assert run_metrics(result.methods["wln"].log)["sum_abs_torque_Nm"]["mean"] > 0
    from swell.report.figures import write_figures

    paths = write_figures(result, tmp_path, ["torque_over_time", "joint_torques_and_positions"])
    assert set(paths) == {"torque_over_time", "joint_torques_and_positions"}
    for path in paths.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ch5_scenario_file_errors_name_the_key():
    import tomllib
    from importlib import resources

    text = resources.files("swell.sim.scenarios").joinpath("ch5_pjtm.toml").read_text()
    data = tomllib.loads(text)
    data["methods"][2]["horizon"] = -1
    with pytest.raises(ScenarioError, match=r"methods\[2\].horizon"):
        parse_scenario(data)
    data = tomllib.loads(text)
    data["methods"][0]["gamma"] = -0.5
    with pytest.raises(ScenarioError, match=r"methods\[0\].gamma"):
        parse_scenario(data)
    data = tomllib.loads(text)
    data["tuning"]["gamma"] = []
    with pytest.raises(ScenarioError, match="tuning.gamma"):
        parse_scenario(data)
    data = tomllib.loads(text)
    data["plant"]["substeps"] = 0
    with pytest.raises(ScenarioError, match="plant.substeps"):
        parse_scenario(data)
    data = tomllib.loads(text)
    data["methods"][2]["gravity_sign"] = 2
    with pytest.raises(ScenarioError, match=r"methods\[2\].gravity_sign"):
        parse_scenario(data)
    data = tomllib.loads(text)
    data["methods"][2]["gravity_sign"] = -1
    assert parse_scenario(data).methods[2].gravity_sign == -1.0
