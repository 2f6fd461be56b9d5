"""Torque-level runs see the base through the sensor and drive the joints through actuators;
the start configuration and the end stops are scenario keys; runs are deterministic by seed."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from swell.control import Command
from swell.errors import InvalidArgumentError, ScenarioError
from swell.sim.actuator import ActuatorConfig, TorqueActuator
from swell.sim.scenario import parse_scenario
from swell.sim.study import ScenarioRunner, run_scenario
from swell.sim.torque_plant import BaseSamples, TorquePlant

MINI = {
    "name": "mini_torque",
    "robot": "sawyer",
    "rate": 100.0,
    "duration": 1.0,
    "skip": 0.2,
    "base": {"kind": "preset", "preset": "antarctic_auv", "seed": 1},
    "reference": {
        "kind": "line",
        "start": [0.6, -0.1, 0.3],
        "end": [0.6, 0.1, 0.3],
        "t_start": 0.2,
        "duration": 0.8,
        "rpy": [3.14159265, 0.0, 0.0],
    },
    "methods": [{"name": "wln", "controller": "wln", "gamma": 0.5}],
}


def _run(**tables) -> dict:
    data = copy.deepcopy(MINI)
    for key, value in tables.items():
        data[key] = value
    return run_scenario(parse_scenario(data)).methods["wln"].metrics


def _torque(metrics: dict) -> float:
    return metrics["sum_abs_torque_Nm"]["mean"]


def test_sensor_latency_and_noise_reach_torque_level_controllers():
    exact = _run()
    late = _run(sensor={"latency": 0.05})
    noisy = _run(sensor={"linear_acceleration_noise": 0.5, "seed": 3})
    assert _torque(late) != _torque(exact)
    assert late["position_error_mm"]["mean"] > exact["position_error_mm"]["mean"]
    assert _torque(noisy) != _torque(exact)
    assert _torque(_run(sensor={"linear_acceleration_noise": 0.5, "seed": 3})) == _torque(noisy)


def test_actuator_delay_lag_and_noise():
    ideal = TorqueActuator(2, 0.01, ActuatorConfig())
    tau = np.array([1.0, -2.0])
    assert ideal(tau) is tau  # the identity, bit for bit
    delayed = TorqueActuator(2, 0.01, ActuatorConfig(delay_steps=2))
    out = [delayed(np.full(2, float(k))) for k in range(5)]
    assert [o[0] for o in out] == [0.0, 0.0, 0.0, 1.0, 2.0]  # steady on the first command
    lagged = TorqueActuator(1, 0.01, ActuatorConfig(lag=0.05))
    lagged(np.zeros(1))
    alpha = 1 - np.exp(-0.01 / 0.05)
    np.testing.assert_allclose(lagged(np.ones(1)), alpha)
    np.testing.assert_allclose(lagged(np.ones(1)), alpha + alpha * (1 - alpha))
    noisy = TorqueActuator(3, 0.01, ActuatorConfig(noise=0.2, seed=1))
    samples = np.array([noisy(np.zeros(3)) for _ in range(4000)])
    assert abs(samples.std() - 0.2) < 0.01 and abs(samples.mean()) < 0.01
    for bad in ({"delay_steps": -1}, {"delay_steps": 1.5}, {"lag": -0.1}, {"noise": np.nan}):
        with pytest.raises(InvalidArgumentError):
            ActuatorConfig(**bad)


def test_actuator_keys_change_the_run_and_are_seeded():
    exact = _run()
    for plant in ({"torque_delay_steps": 2}, {"torque_lag": 0.02}, {"torque_noise": 0.3}):
        assert _torque(_run(plant=plant)) != _torque(exact), plant
    a = _run(plant={"torque_noise": 0.3, "seed": 1})
    b = _run(plant={"torque_noise": 0.3, "seed": 1})
    c = _run(plant={"torque_noise": 0.3, "seed": 2})
    a.pop("step_time_us"), b.pop("step_time_us")  # wall-clock timings differ run to run
    assert a == b and _torque(a) != _torque(c)


def test_without_end_stops_joints_pass_their_limits_and_are_counted(sawyer):
    q0 = sawyer.upper - 1e-3
    still = BaseSamples.still(21)
    stopped = TorquePlant(sawyer, 0.01, q0)
    free = TorquePlant(sawyer, 0.01, q0, end_stops=False)
    push = sawyer.effort_limit * 0.5
    for _ in range(3):
        stopped.step(push, still)
        free.step(push, still)
    assert np.all(stopped.q <= sawyer.upper + 1e-12) and stopped.limit_hits == 3
    assert np.any(free.q > sawyer.upper) and free.limit_hits == 3


def test_the_initial_configuration_is_a_scenario_key(sawyer):
    data = copy.deepcopy(MINI)
    default = ScenarioRunner(parse_scenario(data))
    config = default.loop_config(default.scenario.methods[0], 1.0)
    assert default.initial_configuration(config) is None
    starts = []
    for seed in (1, 2):
        data["initial"] = {"seed": seed}
        runner = ScenarioRunner(parse_scenario(data))
        starts.append(runner.initial_configuration(config))
    T0 = default.base.pose(default.base.t[0])
    p, R, _ = default.reference.sample(np.zeros(1))
    for q in starts:  # the same end-effector pose, other joint configurations
        T_world_ee = T0 * sawyer.fk(q)
        np.testing.assert_allclose(T_world_ee.translation, p[0], atol=1e-4)
    assert np.max(np.abs(starts[0] - starts[1])) > 0.05
    data["initial"] = {"q": sawyer.home.tolist()}
    runner = ScenarioRunner(parse_scenario(data))
    np.testing.assert_array_equal(runner.initial_configuration(config), sawyer.home)
    data["initial"] = {"q": [0.0, 0.0]}
    with pytest.raises(ScenarioError, match="'initial.q' must give 7"):
        ScenarioRunner(parse_scenario(data)).initial_configuration(config)
    data["initial"] = {"q": [0.0] * 7, "seed": 1}
    with pytest.raises(ScenarioError, match="not both"):
        parse_scenario(data)


def test_a_torque_command_must_carry_its_torque(sawyer):
    plant = TorquePlant(sawyer, 0.01, sawyer.home)
    with pytest.raises(InvalidArgumentError, match="joint_torque"):
        plant.apply(Command(joint_velocity=np.zeros(7)), 0)


def test_plant_model_and_mismatch_runs_are_scenario_keys():
    exact = _run()
    same = _run(plant={"model": {"link_mass_scale": 1.0}})  # the default: exact
    exact.pop("step_time_us"), same.pop("step_time_us")
    assert same == exact
    exact = _run()
    rubbing = _run(plant={"model": {"viscous_friction": 0.1, "coulomb_friction": 0.3}})
    assert _torque(rubbing) != _torque(exact)
    data = copy.deepcopy(MINI)
    data["mismatch"] = {"methods": ["wln"], "link_mass_scale": 1.05, "viscous_friction": 0.05}
    result = run_scenario(parse_scenario(data))
    assert set(result.methods) == {"wln", "wln@mismatch"}
    assert result.methods["wln@mismatch"].settings["plant_model"]["link_mass_scale"] == 1.05
    assert result.baseline_for("wln@mismatch") == "wln@mismatch"  # compared like with like
    assert any("@mismatch" in note for note in result.notes)
    data["mismatch"]["methods"] = ["pid"]
    with pytest.raises(ScenarioError, match="'mismatch.methods'"):
        parse_scenario(data)
    data["mismatch"] = {"methods": ["wln"], "link_mass_scale": [1.0, "x"]}
    with pytest.raises(ScenarioError, match="'mismatch.link_mass_scale' must be a number"):
        parse_scenario(data)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["ch5_pjtm", "ch6_heavy_lifting", "ch6_blasting", "ch6_moving_base"]
)
def test_every_torque_scenario_runs_short_with_its_mismatch_run(name):
    """One second of each shipped torque scenario (the blasting one on the 9-DOF arm with its
    virtual joints), its ``@mismatch`` runs included: finite metrics, the new keys reported."""
    from swell.sim.scenario import load_scenario

    scenario = load_scenario(name).shortened(1.0, tuning_duration=0.5)
    result = run_scenario(scenario)
    assert any(key.endswith("@mismatch") for key in result.methods)
    for key, method in result.methods.items():
        m = method.metrics
        assert np.isfinite(m["sum_abs_torque_Nm"]["mean"]), key
        assert np.isfinite(m["torque_roughness_Nm"]) and "valid" in m, key


def test_a_torque_level_method_with_an_online_forecaster():
    """PJTM fed an online ARMA forecast of the measured base (the warm-up fills its window)."""
    data = copy.deepcopy(MINI)
    data["methods"] = [{"name": "pjtm", "controller": "pjtm", "horizon": 10}]
    data["forecast"] = {"model": "arma:5,0", "window": 50}
    data["warmup"] = 1.0
    scenario = parse_scenario(data)
    assert scenario.online_forecast
    result = run_scenario(scenario)
    m = result.methods["pjtm"].metrics
    assert not m["diverged"] and m["position_error_mm"]["mean"] < 20.0  # perfect: 5.6 mm
    assert result.methods["pjtm"].settings["forecaster"] == "online"
