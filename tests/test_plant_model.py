"""The true arm differing from the controller's model (``swell.sim.plant_model.PlantModel``):
scaled links, a mismatched payload carried as a rigid body, joint friction in the plant."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.errors import InvalidArgumentError, RobotModelError
from swell.gravity import GRAVITY_ACCELERATION
from swell.motion import PRESETS, generate
from swell.robots import STANDARD_GRAVITY, ExternalWrench, add_payload, scale_link_inertias
from swell.robots.dynamics import gravity_torque, mass_matrix
from swell.robots.variants import with_model
from swell.robots.wrench import wrench_joint_torque
from swell.sim.plant import PlantSetup
from swell.sim.plant_model import JointFriction, PlantModel, split_payload
from swell.sim.torque_plant import BaseSamples, TorquePlant, TorquePlantConfig

DT = 0.01
G = np.array(STANDARD_GRAVITY)
PAYLOAD = 5.0  # kg, as ch6_heavy_lifting tells the controller


@pytest.fixture(scope="module")
def sea():
    return generate(PRESETS["spir"], duration=1.0, rate=100.0, seed=3)


@pytest.fixture(scope="module")
def still():
    from swell.sim.setup import pad_still

    return pad_still(None, 1.0, 100.0)


def _build(robot, base, steps, q0=None, **config) -> TorquePlant:
    q0 = robot.home if q0 is None else q0
    return TorquePlantConfig(**config).build(PlantSetup(robot, DT, q0, base, 0.0, steps))


def _inertias(robot) -> list[tuple]:
    return [(y.mass, y.lever.copy(), y.inertia.copy()) for y in robot.model.inertias]


def _run(plant: TorquePlant, tau: np.ndarray, ticks: int) -> np.ndarray:
    """Apply ``tau`` (held) over ``ticks`` ticks of the plant's own base; (ticks + 1, 2 nv)."""
    from swell.control.base import Command

    states = [np.concatenate((plant.q, plant.dq))]
    for k in range(ticks):
        plant.apply(Command(np.zeros(plant.robot.nv), joint_torque=tau), k)
        states.append(np.concatenate((plant.q, plant.dq)))
    return np.array(states)


# ---------------------------------------------------------------------------- exact default
def test_exact_model_shares_the_robot_and_is_bit_identical_on_a_moving_base(sawyer, sea):
    wrench = ExternalWrench.payload(PAYLOAD)
    tau = np.array([1.0, 30.0, -2.0, 10.0, 0.5, 1.0, 0.1])
    today = _build(sawyer, sea, 5, wrench=wrench)
    exact = _build(sawyer, sea, 5, wrench=wrench, model=PlantModel(link_mass_scale=1.0))
    assert PlantModel().exact and exact.robot is sawyer and exact.friction is None
    assert exact.wrench is wrench
    np.testing.assert_array_equal(_run(today, tau, 5), _run(exact, tau, 5))
    # a copy of the model (own pin.Model, Data, free-flyer) integrates bit for bit alike
    copy = TorquePlant(with_model(sawyer, sawyer.model.copy()), DT, sawyer.home, wrench=wrench)
    copy.base_motion, copy.actuator = today.base_motion, None
    fresh = _build(sawyer, sea, 5, wrench=wrench)
    fresh.actuator = None
    np.testing.assert_array_equal(_run(fresh, tau, 5), _run(copy, tau, 5))


def test_building_the_plant_leaves_the_controller_robot_untouched(sawyer, still):
    sawyer.free_flyer()  # the controller's free-flyer model exists before the plant is built
    before, ff_before = _inertias(sawyer), [y.mass for y in sawyer.free_flyer()[0].inertias]
    data, ff = sawyer.data, sawyer.free_flyer()
    model = PlantModel(1.2, (0.02, 0.0, 0.01), 0.05, link_mass_scale=1.3, viscous_friction=0.05)
    plant = _build(sawyer, still, 3, wrench=ExternalWrench.payload(PAYLOAD), model=model)
    _run(plant, np.zeros(7), 3)
    assert plant.robot is not sawyer and plant.robot.data is not data
    assert plant.robot.free_flyer()[0] is not ff[0] and plant.robot.free_flyer()[1] is not ff[1]
    assert sawyer.data is data and sawyer.free_flyer() is ff
    for (m0, c0, i0), (m1, c1, i1) in zip(before, _inertias(sawyer), strict=True):
        assert m0 == m1 and np.array_equal(c0, c1) and np.array_equal(i0, i1)
    assert [y.mass for y in sawyer.free_flyer()[0].inertias] == ff_before
    assert plant.robot.moving_mass > 1.29 * sawyer.moving_mass


# ---------------------------------------------------------------------------- links
def test_scaled_links_scale_mass_matrix_and_gravity_by_the_factor(sawyer):
    rng = np.random.default_rng(4)
    heavy = scale_link_inertias(sawyer, 1.3)
    for _ in range(3):
        q = sawyer.random_configuration(rng)
        np.testing.assert_allclose(mass_matrix(heavy, q), 1.3 * mass_matrix(sawyer, q), 1e-12)
        g_heavy, g = gravity_torque(heavy, q, G), gravity_torque(sawyer, q, G)
        np.testing.assert_allclose(g_heavy, 1.3 * g, rtol=1e-12, atol=1e-12)
        assert np.abs(g).max() > 1.0
    per_joint = np.array([1.0, 1.1, 0.9, 1.2, 1.05, 0.8, 2.0])
    mixed = scale_link_inertias(sawyer, per_joint)
    for j, s in enumerate(per_joint, start=1):
        a, b = sawyer.model.inertias[j], mixed.model.inertias[j]
        assert b.mass == pytest.approx(s * a.mass, rel=1e-15)
        np.testing.assert_array_equal(b.lever, a.lever)  # centre of mass unchanged
        np.testing.assert_allclose(b.inertia, s * a.inertia, rtol=1e-15, atol=1e-18)
    with pytest.raises(InvalidArgumentError, match="link_mass_scale"):
        scale_link_inertias(sawyer, [1.0, 2.0])


# ---------------------------------------------------------------------------- payload
def _holding_torque(robot, q, wrench) -> np.ndarray:
    """The controller's gravity compensation for the told payload: g(q) + J^T w."""
    return gravity_torque(robot, q, G) + wrench_joint_torque(robot, q, wrench)


def _true_payload_wrench(robot, q, mass, offset) -> np.ndarray:
    """[-m g; r_world x (-m g)] of a payload whose centre is ``offset`` in the ee frame."""
    force = -mass * G
    r_world = robot.fk(q).rotation @ np.asarray(offset)
    return np.concatenate((force, np.cross(r_world, force)))


def test_payload_body_gives_the_true_payload_wrench_statically(sawyer):
    """The attached body's gravity torque is the controller's g(q) plus J^T of the true
    payload's static wrench (its weight and the moment of the offset weight)."""
    offset = (0.02, -0.01, 0.03)
    model = PlantModel(payload_mass_scale=1.2, payload_com_offset=offset, payload_radius=0.05)
    true_robot, rest = model.plant_robot(sawyer, ExternalWrench.payload(PAYLOAD), G)
    assert rest is None  # the payload is the body now, no wrench left
    rng = np.random.default_rng(5)
    for q in (sawyer.home, sawyer.random_configuration(rng)):
        w_true = ExternalWrench(_true_payload_wrench(sawyer, q, 1.2 * PAYLOAD, offset))
        expected = gravity_torque(sawyer, q, G) + wrench_joint_torque(sawyer, q, w_true)
        np.testing.assert_allclose(gravity_torque(true_robot, q, G), expected, atol=1e-10)


def test_a_heavier_payload_than_told_makes_the_arm_sag(sawyer, still):
    """Held with the gravity compensation for the told 5 kg, the arm carrying 6 kg starts with
    qdd = M_true^-1 J^T [0.2 m g; 0] (M_true = M + m_true J_v^T J_v for a point mass at the
    end-effector), so the end-effector accelerates straight down, and falls that far."""
    q = sawyer.home
    told = ExternalWrench.payload(PAYLOAD)
    tau = _holding_torque(sawyer, q, told)
    exact = _build(sawyer, still, 1, wrench=told)
    heavy = _build(sawyer, still, 1, wrench=told, model=PlantModel(payload_mass_scale=1.2))
    rest = (np.array([0, 0, 0, 1.0]), np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(exact.acceleration(q, np.zeros(7), tau, *rest), 0, atol=1e-9)
    jac = sawyer.jacobian(q)
    m_true = mass_matrix(sawyer, q) + 1.2 * PAYLOAD * jac[:3].T @ jac[:3]
    deficit = np.concatenate((0.2 * PAYLOAD * G, np.zeros(3)))  # what the arm fails to hold
    expected = np.linalg.solve(m_true, jac.T @ deficit)
    qdd = heavy.acceleration(q, np.zeros(7), tau, *rest)
    np.testing.assert_allclose(qdd, expected, rtol=1e-9, atol=1e-12)
    a_ee = jac @ qdd
    assert a_ee[2] < -0.5 and np.linalg.norm(a_ee[:2]) < 0.5 * abs(a_ee[2])
    heavy.actuator = None
    _run(heavy, tau, 1)
    drop = sawyer.fk(heavy.q).translation - sawyer.fk(q).translation
    assert drop[2] == pytest.approx(0.5 * a_ee[2] * DT**2, rel=0.05)


def test_payload_com_offset_adds_its_moment_on_the_wrist(sawyer):
    """Told 5 kg at the end-effector origin, carried 2 cm along the ee's x axis: the arm needs
    J^T [0; r_world x (-m g)] more, a 0.98 N m moment (horizontal with the tool pointing down),
    felt mostly by the wrist joints."""
    q = sawyer.home
    model = PlantModel(payload_com_offset=(0.02, 0.0, 0.0))
    true_robot, _ = model.plant_robot(sawyer, ExternalWrench.payload(PAYLOAD), G)
    extra = gravity_torque(true_robot, q, G) - _holding_torque(
        sawyer, q, ExternalWrench.payload(PAYLOAD)
    )
    moment = _true_payload_wrench(sawyer, q, PAYLOAD, (0.02, 0, 0))[3:]
    arm = np.linalg.norm(sawyer.fk(q).rotation[:2, 0])  # horizontal part of the 2 cm offset
    expected = 0.02 * PAYLOAD * GRAVITY_ACCELERATION * arm
    assert np.linalg.norm(moment) == pytest.approx(expected, rel=1e-12)
    jac = sawyer.jacobian(q)
    np.testing.assert_allclose(extra, jac[3:].T @ moment, atol=1e-10)
    assert np.abs(extra[4:]).max() > 0.3  # the wrist joints feel it


def test_payload_body_feels_the_base_acceleration_the_static_wrench_does_not(sawyer):
    """The told payload as a body (``payload_inertia``), base accelerating up at 2 m/s^2 with the
    arm at rest: the body's torque is the controller's h plus J^T [-m (g - a); 0], the static
    wrench's only J^T [-m g; 0]. Its mass matrix is M + m J_v^T J_v (a point mass at the ee)."""
    q = sawyer.home
    body, rest = PlantModel(payload_inertia=True).plant_robot(
        sawyer, ExternalWrench.payload(PAYLOAD), G
    )
    assert rest is None
    jac = sawyer.jacobian(q)
    np.testing.assert_allclose(
        mass_matrix(body, q), mass_matrix(sawyer, q) + PAYLOAD * jac[:3].T @ jac[:3], atol=1e-12
    )
    up = np.array([0.0, 0.0, 2.0])
    qff = np.concatenate((np.zeros(3), [0, 0, 0, 1.0], q))
    aff = np.concatenate((up, np.zeros(3), np.zeros(7)))
    torques = []
    for robot in (body, sawyer):
        ff_model, ff_data = robot.free_flyer()
        ff_model.gravity.linear = G
        torques.append(pin.rnea(ff_model, ff_data, qff, np.zeros(13), aff)[6:].copy())
    force = -PAYLOAD * (G - up)
    np.testing.assert_allclose(torques[0] - torques[1], jac[:3].T @ force, atol=1e-10)
    static = wrench_joint_torque(sawyer, q, ExternalWrench.payload(PAYLOAD))
    assert np.abs(torques[0] - torques[1] - static).max() > 0.1  # what the wrench misses


def test_a_payload_model_needs_a_told_payload(sawyer):
    model = PlantModel(payload_mass_scale=1.1)
    with pytest.raises(InvalidArgumentError, match="carries none"):
        model.plant_robot(sawyer, None, G)
    local = ExternalWrench(np.array([0, 0, 25.0, 0, 0, 0]), expressed_in="local")
    with pytest.raises(InvalidArgumentError, match="carries none"):
        model.plant_robot(sawyer, local, G)
    told = ExternalWrench(np.array([0, 0, 49.0, 0.5, 0, 0]))  # a payload plus a moment
    mass, rest = split_payload(told, G)
    assert mass == pytest.approx(49.0 / GRAVITY_ACCELERATION, rel=1e-15)
    np.testing.assert_allclose(rest.wrench, [0, 0, 0, 0.5, 0, 0], atol=1e-12)
    assert model.plant_robot(sawyer, told, G)[1].wrench[3] == 0.5


def test_a_payload_is_not_carried_by_a_virtual_joint(blasting):
    with pytest.raises(RobotModelError, match="real link"):
        add_payload(blasting, 1.0)
    carried = add_payload(blasting, 1.0, frame="nozzle")
    assert carried.moving_mass == pytest.approx(blasting.moving_mass + 1.0)


# ---------------------------------------------------------------------------- friction
def _free_plant(robot, dq0, friction, dt=DT, substeps=10) -> TorquePlant:
    return TorquePlant(robot, dt, robot.home, dq0, substeps, np.zeros(3), friction=friction)


def test_viscous_friction_dissipates_qd_D_qd(sawyer):
    """No gravity, still base, zero torque: dE/dt = -qd^T D qd. Integrated with Simpson's rule
    over 1 ms samples for 0.2 s, the energy lost matches to 1e-5."""
    rng = np.random.default_rng(6)
    viscous = np.array([0.8, 0.8, 0.5, 0.5, 0.1, 0.1, 0.05])
    friction = JointFriction(viscous, np.zeros(7), np.ones(7))
    plant = _free_plant(sawyer, 0.8 * rng.standard_normal(7), friction, dt=0.001, substeps=1)
    still = BaseSamples.still(plant.samples_per_tick)
    energies, power = [plant.energy()], [plant.dq @ (viscous * plant.dq)]
    for _ in range(200):
        plant.step(np.zeros(7), still)
        energies.append(plant.energy())
        power.append(plant.dq @ (viscous * plant.dq))
    power = np.array(power)
    weights = np.tile([4.0, 2.0], 100)[:-1]  # Simpson: 1, 4, 2, 4, ..., 4, 1
    dissipated = 0.001 / 3 * (power[0] + power[-1] + weights @ power[1:-1])
    lost = energies[0] - energies[-1]
    assert lost > 0.1 * energies[0]
    assert lost == pytest.approx(dissipated, rel=1e-5)
    assert np.all(np.diff(energies) < 0)


def test_coulomb_friction_stops_a_slowly_sliding_joint(sawyer):
    """Joint 1 sliding at 0.2 rad/s against 2 N m of Coulomb friction stops in about
    M_11 qd0 / tau_c (0.1 s) after about M_11 qd0^2 / (2 tau_c) (0.01 rad); without friction it
    keeps sliding."""
    model = PlantModel(coulomb_friction=2.0)
    friction = model.friction(sawyer, DT / 10, sawyer.home)
    dq0 = np.array([0.2, 0, 0, 0, 0, 0, 0])
    plant = _free_plant(sawyer, dq0, friction)
    free = _free_plant(sawyer, dq0, None)
    still = BaseSamples.still(plant.samples_per_tick)
    for _ in range(40):
        plant.step(np.zeros(7), still)
        free.step(np.zeros(7), still)
    m11 = mass_matrix(sawyer, sawyer.home)[0, 0]
    assert np.abs(plant.dq).max() < 1e-3
    assert plant.q[0] - sawyer.home[0] == pytest.approx(m11 * 0.2**2 / 4.0, rel=0.15)
    assert free.dq[0] > 0.15


def test_coulomb_smoothing_is_widened_where_rk4_needs_it(sawyer):
    """0.3 N m on the Sawyer's hand joint (M_77 = 4e-4 kg m^2) smoothed over 0.02 rad/s is a
    damper h lambda ~ 37 at the 1 ms substep: RK4 chatters. The plant widens that joint's band so
    h tau_c / v_eps (M^-1)_77 <= 1, and the joint then comes to rest smoothly."""
    model = PlantModel(coulomb_friction=0.3, coulomb_velocity=0.02)
    friction = model.friction(sawyer, DT / 10, sawyer.home)
    assert friction.velocity[0] == 0.02 and friction.velocity[6] > 0.3
    dq0 = np.array([0, 0, 0, 0, 0, 0, 0.05])
    narrow = JointFriction(np.zeros(7), friction.coulomb, np.full(7, 0.02))
    for f, settles in ((friction, True), (narrow, False)):
        plant = _free_plant(sawyer, dq0, f)
        still = BaseSamples.still(plant.samples_per_tick)
        speeds = []
        for _ in range(30):
            plant.step(np.zeros(7), still)
            speeds.append(abs(plant.dq[6]))
        if settles:
            assert max(speeds) <= 0.05 and speeds[-1] < 1e-4
        else:
            assert min(speeds[10:]) > 0.05  # chattering, never at rest


@pytest.mark.parametrize("arm", ["sawyer", "ur3", "blasting"])
def test_widened_coulomb_bands_keep_rk4_stable_over_the_workspace(arm, request):
    """The stability argument: near rest the friction is the damper d = D_v + tau_c / v_eps;
    with the widened bands h lambda_max(M^-1 diag(d)) stays inside RK4's real-axis limit 2.785
    over 200 configurations other than the ones the bands were sized on."""
    robot = request.getfixturevalue(arm)
    h = DT / 10
    friction = PlantModel(viscous_friction=0.05, coulomb_friction=0.3).friction(
        robot, h, robot.home
    )
    real = ~robot.virtual
    damping = (friction.viscous + friction.coulomb / friction.velocity)[real]
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(200):
        mass = mass_matrix(robot, robot.random_configuration(rng, margin=0.0))[np.ix_(real, real)]
        rates = np.linalg.eigvals(np.linalg.solve(mass, np.diag(damping))).real
        worst = max(worst, h * rates.max())
    assert 0.5 < worst < 2.785


def test_plant_model_rejects_bad_values(sawyer):
    for kwargs in (
        {"payload_mass_scale": -1.0},
        {"payload_com_offset": (0.0, 0.1)},
        {"link_mass_scale": 0.0},
        {"viscous_friction": -0.1},
        {"coulomb_friction": (0.1, np.nan)},
        {"coulomb_velocity": 0.0},
    ):
        with pytest.raises(InvalidArgumentError):
            PlantModel(**kwargs)
    with pytest.raises(InvalidArgumentError, match="one number or 7"):
        PlantModel(viscous_friction=(0.1, 0.2)).friction(sawyer, 1e-3, sawyer.home)
    with pytest.raises(InvalidArgumentError, match="too stiff"):
        PlantModel(viscous_friction=5.0).friction(sawyer, 1e-3, sawyer.home)
    assert PlantModel(viscous_friction=0.05).friction(sawyer, 1e-3, sawyer.home) is not None
    assert not PlantModel(coulomb_friction=(0, 0, 0, 0, 0, 0, 0.1)).exact


@pytest.mark.slow
def test_heavy_lifting_holds_worse_with_a_heavier_payload_than_told():
    """ch6_heavy_lifting's first second (holding the start pose), WLN gamma 0.5: on the exact
    plant it holds within 1 mm; carrying 10% more than told, it sags by centimetres (the
    thesis's PD gains are accelerations, so the arm's stiffness against a model error is only
    Lambda kp)."""
    from dataclasses import replace

    from swell.sim.controllers import make_controller
    from swell.sim.loop import run_closed_loop
    from swell.sim.metrics import run_metrics
    from swell.sim.scenario import load_scenario
    from swell.sim.study import ScenarioRunner

    scenario = load_scenario("ch6_heavy_lifting")
    runner = ScenarioRunner(scenario)
    method = next(m for m in scenario.methods if m.name == "wln_g05")
    errors = []
    for model in (PlantModel(), PlantModel(payload_mass_scale=1.1)):
        config = runner.loop_config(method, 1.0)
        config = replace(config, plant=replace(config.plant, model=model))
        controller = make_controller(runner.robot, scenario, method, None)
        log = run_closed_loop(
            runner.robot, controller, runner.base, runner.reference, config, forecaster="perfect"
        )
        errors.append(run_metrics(log, skip=0.5)["position_error_mm"]["mean"])
    assert errors[0] < 1.0 and errors[1] > 10.0
