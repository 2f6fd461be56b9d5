"""Chapter 6: EJTM, WLN with external forces, the external wrench in the torque plant (the
wrench itself and its joint torque: ``test_robots_wrench.py``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from control_scenes import kkt, tick
from swell.control.acceleration import pd_acceleration
from swell.control.ejtm import EJTM, _wrench_terms, ejtm_cost, ejtm_gradient, torque_weighting
from swell.control.pjtm import mass_matrix_derivative
from swell.control.redundancy import WeightedPseudoinverse, resolve_acceleration
from swell.control.wln_external import WLNExternal
from swell.errors import InvalidArgumentError, RobotModelError
from swell.robots import BaseState, ExternalWrench, forward_dynamics, torque_split
from swell.robots.wrench import wrench_joint_torque
from swell.sim.scenario import ScenarioError, parse_scenario
from swell.sim.torque_plant import BaseSamples, TorquePlant

R_BASE = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
NOZZLE = ExternalWrench(np.array([0.0, 0.0, 25.0, 0.0, 0.0, 0.0]), "nozzle", "local")
REF_ACCELERATION = np.array([0.1, 0.0, -0.2, 0.0, 0.05, 0.0])
OFFSET = (0.01, -0.01, 0.005)


def _state(robot, seed=0):
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng, 0.2)
    dq = 0.3 * rng.normal(size=robot.nv)
    return q, dq


def _tick(robot, q, dq, R=None):
    return tick(robot, q, dq, R, OFFSET, REF_ACCELERATION)


# ---------------------------------------------------------------- wrench torque and gradient
@pytest.mark.parametrize("which", ["sawyer", "blasting"])
def test_gradient_matches_finite_differences(which, sawyer, blasting):
    robot, wrench = (
        (sawyer, ExternalWrench.payload(5.0)) if which == "sawyer" else (blasting, NOZZLE)
    )
    q, _ = _state(robot, 3)
    weight = torque_weighting(robot.effort_limit)
    grad = ejtm_gradient(robot, q, wrench, weight, R_BASE)
    fd = np.empty(robot.nv)
    for j in range(robot.nv):
        e = np.zeros(robot.nv)
        e[j] = 1e-6
        fd[j] = (
            ejtm_cost(robot, q + e, wrench, weight, R_BASE)
            - ejtm_cost(robot, q - e, wrench, weight, R_BASE)
        ) / 2e-6
    assert np.max(np.abs(grad)) > 1e-6
    np.testing.assert_allclose(grad, fd, atol=1e-9 * max(1.0, np.max(np.abs(fd))) + 1e-11)


@pytest.mark.parametrize(
    "which, wrench",
    [
        ("sawyer", ExternalWrench.payload(3.0)),
        ("sawyer", ExternalWrench(np.array([1.0, -2.0, 3.0, 0.2, 0.1, -0.3]), None, "base")),
        ("sawyer", ExternalWrench(np.array([1.0, -2.0, 3.0, 0.2, 0.1, -0.3]), None, "local")),
        ("blasting", ExternalWrench(np.array([0, 0, 25.0, 0, 0.2, 0]), "nozzle", "local")),
    ],
)
def test_wrench_terms_match_the_jacobian_derivative_form(which, wrench, sawyer, blasting):
    """EJTM's fused wrench torque / cost / gradient equal the public functions (gradient from the
    Jacobian time variations) for world, base and local wrenches, virtual joints too."""
    robot = sawyer if which == "sawyer" else blasting
    rng = np.random.default_rng(3)
    weight = torque_weighting(robot.effort_limit)
    for _ in range(3):
        q = robot.random_configuration(rng)
        R = pin.exp3(0.3 * rng.standard_normal(3))
        ext, cost, grad = _wrench_terms(robot, q, wrench, weight, R)
        np.testing.assert_allclose(ext, wrench_joint_torque(robot, q, wrench, R), atol=1e-12)
        assert cost == pytest.approx(ejtm_cost(robot, q, wrench, weight, R), rel=1e-12)
        expected = ejtm_gradient(robot, q, wrench, weight, R)
        np.testing.assert_allclose(grad, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_projected_gradient_step_reduces_cost(sawyer):
    q, _ = _state(sawyer, 5)
    weight = torque_weighting(sawyer.effort_limit)
    wrench = ExternalWrench.payload(5.0)
    grad = ejtm_gradient(sawyer, q, wrench, weight)
    a = np.linalg.inv(pin.crba(sawyer.model, sawyer.data, q))
    jac = sawyer.jacobian(q)
    pinv = a @ jac.T @ np.linalg.inv(jac @ a @ jac.T)
    step = (np.eye(7) - pinv @ jac) @ (-a @ grad)
    c0 = ejtm_cost(sawyer, q, wrench, weight)
    assert ejtm_cost(sawyer, q + 1e-3 * step / np.linalg.norm(step), wrench, weight) < c0
    # the end-effector does not move to first order
    assert np.linalg.norm(jac @ step) < 1e-10 * np.linalg.norm(step)


# ---------------------------------------------------------------- resolution
def test_resolution_is_the_constrained_least_squares_solution(sawyer):
    rng = np.random.default_rng(7)
    q, dq = _state(sawyer, 7)
    jac, jac_dot = sawyer.jacobian_and_dot(q, dq)
    mass = pin.crba(sawyer.model, sawyer.data, q)
    weight = mass + np.diag([0.0, 0.0, 2.0, 0.0, 0.5, 0.0, 0.0])
    a = np.linalg.inv(weight)
    w_dot = mass_matrix_derivative(sawyer, q, dq) + np.diag(rng.normal(size=7) * 0.1)
    a_dot = -a @ w_dot @ a
    xdd, dq_r, ddq_r = rng.normal(size=6), rng.normal(size=7) * 0.1, rng.normal(size=7)
    res = WeightedPseudoinverse(jac, a)
    task = xdd - jac_dot @ dq
    ddq = resolve_acceleration(res, task, jac_dot, a, dq, dq_r, ddq_r, weight_inv_dot=a_dot)
    np.testing.assert_allclose(jac @ ddq + jac_dot @ dq, xdd, atol=1e-9)

    def pinv_at(h):
        ah, jh = a + h * a_dot, jac + h * jac_dot
        return ah @ jh.T @ np.linalg.inv(jh @ ah @ jh.T)

    h = 1e-6
    pinv_dot = (pinv_at(h) - pinv_at(-h)) / (2 * h)  # d/dt J_W^+, independently
    target = ddq_r + pinv_dot @ jac @ (dq - dq_r)
    expected = kkt(weight, jac, xdd - jac_dot @ dq, target)
    np.testing.assert_allclose(ddq, expected, atol=1e-6 * np.max(np.abs(expected)))


@pytest.mark.parametrize("which", ["sawyer", "blasting"])
def test_ejtm_step_tracks_the_task_exactly(which, sawyer, blasting):
    robot, wrench = (
        (sawyer, ExternalWrench.payload(5.0)) if which == "sawyer" else (blasting, NOZZLE)
    )
    q, dq = _state(robot, 11)
    if which == "blasting":
        dq[robot.virtual] = 0.0
    ctrl = EJTM(robot, 0.01, wrench, alpha=10.0, beta=1.0, gamma=0.1)
    arm, base, ref = _tick(robot, q, dq, R_BASE)
    cmd = ctrl.step(arm, base, None, ref)
    terms = ctrl.last_terms
    a_des, _ = pd_acceleration(terms, ref, ctrl.gains)
    np.testing.assert_allclose(
        terms.world_acceleration(ctrl.diagnostics.joint_acceleration), a_des, atol=1e-8
    )
    ext = wrench_joint_torque(robot, q, wrench, R_BASE)
    expected = terms.mass @ ctrl.diagnostics.joint_acceleration + terms.bias + terms.gravity + ext
    np.testing.assert_allclose(ctrl.diagnostics.torque_demand, expected, atol=1e-9)
    assert np.all(np.isfinite(cmd.joint_torque))
    if which == "blasting":  # massless virtual joints take part in the null-space motion
        assert np.max(np.abs(ctrl.diagnostics.joint_acceleration[robot.virtual])) > 1e-6
        assert np.all(cmd.joint_torque[robot.virtual] == 0.0)


def test_wln_external_is_the_weighted_torque_minimiser(sawyer):
    q, dq = _state(sawyer, 13)
    wrench = ExternalWrench.payload(5.0)
    gamma = 0.4
    ctrl = WLNExternal(sawyer, 0.01, wrench, gamma=gamma)
    arm, base, ref = _tick(sawyer, q, dq)
    ctrl.step(arm, base, None, ref)
    t = ctrl.last_terms
    _, xdd = pd_acceleration(t, ref, ctrl.gains)
    ext = wrench_joint_torque(sawyer, q, wrench)
    # min 1/2 tau'^T M^-1 tau', tau' = M qdd + h, h = tau_c + J^T w + gamma M qd  <=>
    # min 1/2 (qdd + M^-1 h)^T M (qdd + M^-1 h)
    h = t.bias + ext + gamma * t.mass @ dq
    expected = kkt(t.mass, t.jacobian, xdd - t.jacobian_dot @ dq, -t.mass_inv @ h)
    np.testing.assert_allclose(ctrl.diagnostics.joint_acceleration, expected, atol=1e-8)


def test_wln_on_massless_virtual_joints_keeps_them_still(blasting):
    q, dq = _state(blasting, 17)
    dq[blasting.virtual] = 0.0
    ctrl = WLNExternal(blasting, 0.01, NOZZLE, gamma=0.2)
    arm, base, ref = _tick(blasting, q, dq)
    ctrl.step(arm, base, None, ref)
    np.testing.assert_allclose(
        ctrl.diagnostics.joint_acceleration[blasting.virtual], 0.0, atol=1e-9
    )
    m_inv = ctrl.last_terms.mass_inv  # Eq. 6.23
    assert np.all(m_inv[blasting.virtual] == 0.0)


def test_joint_limit_weighting_slows_a_joint_heading_for_its_limit(sawyer):
    ctrl = EJTM(sawyer, 0.01, ExternalWrench.payload(5.0))
    q = sawyer.home.copy()
    q[2] = sawyer.upper[2] - 0.1
    toward = np.zeros(7)
    toward[2] = 0.5
    penalty, _ = ctrl.limit_penalty(q, toward)
    assert penalty[2] > 1.0 and np.all(np.delete(penalty, 2) == 0.0)
    away, _ = ctrl.limit_penalty(q, -toward)
    assert np.all(away == 0.0)
    no_limits = EJTM(sawyer, 0.01, ExternalWrench.payload(5.0), joint_limits=False)
    assert np.all(no_limits.limit_penalty(q, toward)[0] == 0.0)


# ---------------------------------------------------------------- bad input
def test_bad_input_names_the_argument(sawyer, blasting):
    w = ExternalWrench.payload(5.0)
    for bad, name in ((dict(alpha=-0.8), "alpha"), (dict(beta=float("nan")), "beta")):
        with pytest.raises(InvalidArgumentError, match=name) as err:
            EJTM(sawyer, 0.01, w, **bad)
        assert err.value.name == name
    with pytest.raises(InvalidArgumentError, match="gamma"):
        EJTM(sawyer, 0.01, w, gamma=-1.0)
    with pytest.raises(InvalidArgumentError, match="null_space_anchor"):
        EJTM(sawyer, 0.01, w, null_space_anchor="later")
    with pytest.raises(InvalidArgumentError, match="wrench must be an ExternalWrench"):
        EJTM(sawyer, 0.01, np.zeros(6))
    with pytest.raises(RobotModelError, match="no_such_frame"):
        EJTM(sawyer, 0.01, ExternalWrench(np.zeros(6), "no_such_frame"))
    with pytest.raises(RobotModelError, match="virtual joints"):
        WLNExternal(blasting, 0.01, ExternalWrench(np.ones(6), "virtual_ee", "local"))
    with pytest.raises(ValueError, match="virtual_acceleration"):
        TorquePlant(sawyer, 0.01, sawyer.home).step(np.zeros(7), BaseSamples.still(21), np.zeros(3))


# ---------------------------------------------------------------- plant
@pytest.mark.parametrize("which", ["sawyer", "blasting"])
def test_plant_wrench_matches_rnea_forward_dynamics(which, sawyer, blasting):
    robot, wrench = (
        (sawyer, ExternalWrench(np.array([1.0, 2.0, 30.0, 0.3, 0.0, -0.2]), None, "world"))
        if which == "sawyer"
        else (blasting, ExternalWrench(np.array([0, 0, 25.0, 0, 0.2, 0]), "nozzle", "local"))
    )
    q, dq = _state(robot, 19)
    rng = np.random.default_rng(19)
    tau = rng.normal(size=robot.nv)
    plant = TorquePlant(robot, 0.01, q, wrench=wrench)
    n_v = int(robot.virtual.sum())
    va = rng.normal(size=n_v)
    plant._virtual_acc = va
    ours = plant.acceleration(q, dq, tau, pin.Quaternion(R_BASE).coeffs(), np.zeros(6), np.zeros(6))
    ref = forward_dynamics(
        robot,
        q,
        dq,
        tau,
        BaseState(R_BASE),
        wrench=wrench,
        virtual_acceleration=va if n_v else None,
    )
    np.testing.assert_allclose(ours, ref, atol=1e-9)


def test_plant_holds_still_under_payload_with_matching_torque(sawyer):
    wrench = ExternalWrench.payload(5.0)
    q = sawyer.home.copy()
    plant = TorquePlant(sawyer, 0.01, q, wrench=wrench)
    split = torque_split(sawyer, q, np.zeros(7), np.zeros(7))
    tau = split.gravity + wrench_joint_torque(sawyer, q, wrench)
    plant.step(tau, BaseSamples.still(plant.samples_per_tick))
    assert np.max(np.abs(plant.dq)) < 1e-9
    plant2 = TorquePlant(sawyer, 0.01, q, wrench=wrench)
    plant2.step(split.gravity, BaseSamples.still(plant2.samples_per_tick))  # payload not held
    assert np.max(np.abs(plant2.dq)) > 1e-3


# ---------------------------------------------------------------- scenarios
def test_scenario_checks_wrench_and_methods():
    base = {
        "name": "x",
        "robot": "sawyer",
        "rate": 100.0,
        "duration": 1.0,
        "base": {"kind": "still"},
        "reference": {"kind": "fixed", "position": [0.6, 0.0, 0.3]},
    }
    with pytest.raises(ScenarioError, match="needs a \\[wrench\\] table"):
        parse_scenario({**base, "methods": [{"name": "e", "controller": "ejtm"}]})
    with pytest.raises(ScenarioError, match="PJTM does not model"):
        parse_scenario(
            {
                **base,
                "wrench": {"payload_mass": 1.0},
                "methods": [{"name": "p", "controller": "pjtm"}],
            }
        )
    with pytest.raises(ScenarioError, match="ejtm.*alpha|alpha"):
        parse_scenario(
            {
                **base,
                "wrench": {"payload_mass": 1.0},
                "methods": [{"name": "e", "controller": "ejtm", "alpha": -1.0}],
            }
        )
    with pytest.raises(ScenarioError, match="expressed_in"):
        parse_scenario(
            {
                **base,
                "wrench": {"force": [0, 0, 1.0], "expressed_in": "tool"},
                "methods": [{"name": "e", "controller": "ejtm"}],
            }
        )


@pytest.mark.slow
def test_ejtm_reconfigures_to_hold_a_payload_with_less_torque(sawyer):
    """Section 6.4.1 (and the real-Sawyer test of Figs. 6.6-6.7): holding a fixed end-effector
    pose under a 5 kg payload, EJTM reconfigures the arm and needs less joint torque, where WLN
    (gamma 0.5) stays put; the pose is held and no limit is reached.

    alpha is 10^4, not the thesis's 0.8: at home the projected gradient step -alpha N_W W^-1
    grad c is about 1e-5 rad/s per unit alpha (G = diag(tau_max^-2) and a unit wrench make c
    small), so alpha 0.8 moves the arm by 1e-4 rad in 4 s (86.411 -> 86.402 N m from a bent
    pose). This test used to pass at alpha 0.8 only because the joint-limit switch chattered
    (swell.control.ejtm): the flips kicked the arm along its self-motion, with the same
    end torque (52.02 N m) for alpha 0.8 and 100."""
    from swell.sim.loop import LoopConfig, run_closed_loop
    from swell.sim.reference import FixedPose
    from swell.sim.setup import pad_still
    from swell.sim.torque_plant import TorquePlantConfig

    wrench = ExternalWrench.payload(5.0)
    T = sawyer.fk(sawyer.home)
    reference = FixedPose(T.translation, T.rotation)
    base = pad_still(None, 6.0, 100.0)
    config = LoopConfig(duration=4.0, warmup=0.0, plant=TorquePlantConfig(wrench=wrench))
    out = {}
    for name, ctrl in (
        ("wln", WLNExternal(sawyer, 0.01, wrench, gamma=0.5)),
        ("ejtm", EJTM(sawyer, 0.01, wrench, alpha=1e4, beta=0.1, gamma=0.0)),
    ):
        log = run_closed_loop(sawyer, ctrl, base, reference, config, q0=sawyer.home)
        total = np.abs(log.tau_applied[: log.n]).sum(axis=1)
        out[name] = (total[:10].mean(), total[-50:].mean(), log)
    wln_start, wln_end, _ = out["wln"]
    ejtm_start, ejtm_end, log = out["ejtm"]
    assert abs(ejtm_start - wln_start) < 0.01 * wln_start  # same start
    assert ejtm_end < 0.95 * wln_end
    assert np.max(log.position_error_norm[: log.n]) < 2e-3
    assert log.position_limit_hits == 0 and log.plant_torque_clips == 0
