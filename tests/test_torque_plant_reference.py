"""The torque plant against integrations that share none of its code (Chapter 5 dynamics).

The base moves by a smooth analytic law (sinusoidal surge, sway, heave, roll, pitch and yaw with
known first and second derivatives), strong enough that the base-induced torques matter (heave
acceleration ~ 6 m/s^2, roll acceleration ~ 8 rad/s^2). Two references compute the forward
dynamics qdd = M(q)^-1 (tau - h) without the plant's code:

- the *Euler chain*: the arm appended to six ordinary joints (prismatic x, y, z, then revolute
  z, y, x: p_world_base and R_world_base = Rz(yaw) Ry(pitch) Rx(roll)) whose positions,
  velocities and accelerations are the motion's coordinates and their time derivatives; no
  twist, no frame conversion, nothing to get wrong about Pinocchio's free-flyer convention;
- ``ReferenceDynamics`` of ``scripts/torque_plant_accuracy.py``: its own free-flyer model and its
  own conversion of the world twist and acceleration to the free-flyer state. The two agree to
  rounding (``test_the_two_references_agree``), which checks that conversion.

What is checked: the plant's q, dq after 1 s against ``solve_ivp`` (DOP853, rtol 1e-11) of the
Euler chain; the energy balance d/dt (T + V) = tau . dq + f_b . nu_b along a plant trajectory
(the base's power through the root joint included); RK4's fourth order by halving the substep;
and that these checks fail on a plant fed wrong base accelerations.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import simpson, solve_ivp

from swell.sim.torque_plant import BaseSamples, TorquePlant

ROOT = Path(__file__).resolve().parents[1]
DT = 0.01
G = np.array([0.0, 0.0, -9.80665])


def _script():
    spec = importlib.util.spec_from_file_location(
        "torque_plant_accuracy", ROOT / "scripts/torque_plant_accuracy.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


accuracy = _script()


# ---------------------------------------------------------------------------- analytic motion
# coordinates c = (x, y, z, yaw, pitch, roll): amplitude (m, rad), angular frequency (rad/s), phase
AMPLITUDE = np.array([0.15, 0.10, 0.25, 0.25, 0.15, 0.20])
OMEGA = 2 * np.pi * np.array([0.6, 0.45, 0.8, 0.3, 0.9, 1.0])
PHASE = np.array([0.3, 1.1, 0.0, 2.0, 0.7, 1.6])


def coordinates(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """c(t), dc/dt, d^2c/dt^2 of (x, y, z, yaw, pitch, roll)."""
    arg = OMEGA * t + PHASE
    return (
        AMPLITUDE * np.sin(arg),
        AMPLITUDE * OMEGA * np.cos(arg),
        -AMPLITUDE * OMEGA**2 * np.sin(arg),
    )


def _rot(axis: int, angle: float) -> np.ndarray:
    v = np.zeros(3)
    v[axis] = angle
    return pin.exp3(v)


def analytic_base(t: float):
    """The motion at t as the script's ``WorldBase`` (world frame, classical derivatives).

    R = Rz(yaw) Ry(pitch) Rx(roll). omega = yaw' e_z + pitch' Rz e_y + roll' Rz Ry e_x, and its
    derivative term by term, with d/dt(Rz e_y) = (yaw' e_z) x Rz e_y and
    d/dt(Rz Ry e_x) = omega_zy x Rz Ry e_x, omega_zy = yaw' e_z + pitch' Rz e_y.
    """
    c, dc, ddc = coordinates(t)
    ex, ey, ez = np.eye(3)
    Rz, Ry, Rx = _rot(2, c[3]), _rot(1, c[4]), _rot(0, c[5])
    a_y, a_x = Rz @ ey, Rz @ Ry @ ex
    omega_zy = dc[3] * ez + dc[4] * a_y
    omega = omega_zy + dc[5] * a_x
    alpha = (
        ddc[3] * ez
        + ddc[4] * a_y
        + dc[4] * np.cross(dc[3] * ez, a_y)
        + ddc[5] * a_x
        + dc[5] * np.cross(omega_zy, a_x)
    )
    return accuracy.WorldBase(c[:3], Rz @ Ry @ Rx, dc[:3], omega, ddc[:3], alpha)


def samples_for_tick(t0: float, dt: float, substeps: int, motion=analytic_base) -> BaseSamples:
    """What the plant asks for: the base at 2 * substeps + 1 instants, half a substep apart."""
    states = [motion(t) for t in t0 + np.arange(2 * substeps + 1) * dt / (2 * substeps)]
    return BaseSamples(
        np.array([s.rotation for s in states]),
        np.array([np.concatenate((s.velocity, s.omega)) for s in states]),
        np.array([np.concatenate((s.acceleration, s.alpha)) for s in states]),
    )


class EulerChain:
    """Forward dynamics with the base as six ordinary joints driven by ``coordinates``."""

    def __init__(self, robot, gravity=G):
        root = pin.Model()
        parent = 0
        joints = (pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ)
        joints += (pin.JointModelRZ, pin.JointModelRY, pin.JointModelRX)
        for i, joint in enumerate(joints):
            parent = root.addJoint(parent, joint(), pin.SE3.Identity(), f"base_{i}")
        root.addFrame(pin.Frame("mount", parent, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        self.model = pin.appendModel(
            root, robot.model, root.getFrameId("mount"), pin.SE3.Identity()
        )
        self.model.gravity.linear = gravity
        self.data = self.model.createData()
        self.arm, self.arm_data = robot.model, robot.model.createData()
        self.nv = robot.nv

    def qdd(self, t, q, dq, tau):
        c, dc, ddc = coordinates(t)
        a = np.concatenate((ddc, np.zeros(self.nv)))
        h = pin.rnea(self.model, self.data, np.concatenate((c, q)), np.concatenate((dc, dq)), a)
        mass = pin.crba(self.arm, self.arm_data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        return np.linalg.solve(mass, tau - h[6:])

    def integrate(self, t0, t1, q, dq, tau, rtol=1e-11, atol=1e-12):
        n = self.nv

        def rhs(t, x):
            return np.concatenate((x[n:], self.qdd(t, x[:n], x[n:], tau)))

        sol = solve_ivp(rhs, (t0, t1), np.concatenate((q, dq)), "DOP853", rtol=rtol, atol=atol)
        assert sol.success, sol.message
        return sol.y[:n, -1], sol.y[n:, -1]


@pytest.fixture(scope="module")
def chain(sawyer):
    return EulerChain(sawyer)


@pytest.fixture(scope="module")
def start(sawyer, chain):
    """q0 near home, dq0 moving, and the torque law: the torque that holds the arm at rest at
    t = 0 plus a PD toward a joint sinusoid, gains scaled by the diagonal of M(q0) (about
    4.5 rad/s, lightly damped). The law is evaluated on each integration's own state at the start
    of each tick and held over the tick; it does not cancel the dynamics, it only keeps the arm
    inside its joint range while the base shakes it."""
    rng = np.random.default_rng(4)
    n = sawyer.nv
    q0 = sawyer.home + 0.1 * rng.standard_normal(n)
    dq0 = 0.3 * rng.standard_normal(n)
    mass = pin.crba(chain.arm, chain.arm_data, q0)
    tau0 = -mass @ chain.qdd(0.0, q0, np.zeros(n), np.zeros(n))  # h(q0, 0, base(0))
    scale = np.diag(mass).copy()

    def law(t, q, dq):
        q_r = q0 + 0.3 * np.sin(np.pi * t + np.arange(n))
        return tau0 + scale * (20.0 * (q_r - q) - 2.0 * dq)

    return q0, dq0, law


def plant_run(robot, q0, dq0, law, ticks, substeps=10, dt=DT, perturb=None, limits=True):
    """The plant over ``ticks`` ticks of the analytic motion: states (ticks + 1, 2 nv)."""
    plant = TorquePlant(robot, dt, q0, dq0, substeps=substeps, gravity_world=G)
    states = [np.concatenate((plant.q, plant.dq))]
    for k in range(ticks):
        samples = samples_for_tick(k * dt, dt, substeps)
        if perturb is not None:
            samples = perturb(samples)
        plant.step(law(k * dt, plant.q, plant.dq), samples)
        states.append(np.concatenate((plant.q, plant.dq)))
    assert plant.torque_clips == 0
    assert plant.limit_hits == 0 or not limits
    return np.array(states)


def reference_run(dynamics, q0, dq0, law, ticks, dt=DT):
    q, dq = q0.copy(), dq0.copy()
    states = [np.concatenate((q, dq))]
    for k in range(ticks):
        q, dq = dynamics.integrate(k * dt, (k + 1) * dt, q, dq, law(k * dt, q, dq))
        states.append(np.concatenate((q, dq)))
    return np.array(states)


@pytest.fixture(scope="module")
def reference_1s(sawyer, chain, start):
    return reference_run(chain, *start, ticks=100)


@pytest.fixture(scope="module")
def plant_1s(sawyer, start):
    return plant_run(sawyer, *start, ticks=100)


def _max_errors(states, reference, n=7):
    d = np.abs(states - reference)
    return d[:, :n].max(), d[:, n:].max()


# ---------------------------------------------------------------------------- the references
def test_analytic_motion_derivatives_are_consistent():
    """omega and alpha of ``analytic_base`` against central differences of R and omega."""
    eps = 1e-5
    for t in (0.0, 0.37, 1.3):
        b, b_plus, b_minus = analytic_base(t), analytic_base(t + eps), analytic_base(t - eps)
        dR = (b_plus.rotation - b_minus.rotation) / (2 * eps)
        np.testing.assert_allclose(pin.unSkew(dR @ b.rotation.T), b.omega, atol=1e-8)
        np.testing.assert_allclose((b_plus.omega - b_minus.omega) / (2 * eps), b.alpha, atol=1e-7)
        np.testing.assert_allclose(
            (b_plus.velocity - b_minus.velocity) / (2 * eps), b.acceleration, atol=1e-7
        )
    assert np.abs(analytic_base(0.2).alpha).max() > 3.0  # a base that matters


def test_the_two_references_agree(sawyer, chain):
    """The Euler chain and the script's free-flyer reference (its own twist conversion) give
    the same qdd at random states and times."""
    ff = accuracy.ReferenceDynamics(sawyer, analytic_base, G)
    rng = np.random.default_rng(7)
    for _ in range(10):
        t = rng.uniform(0, 3)
        q = sawyer.random_configuration(rng)
        dq, tau = rng.standard_normal(7), 10 * rng.standard_normal(7)
        a, b = chain.qdd(t, q, dq, tau), ff.qdd(t, q, dq, tau)
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * np.abs(a).max())


# ---------------------------------------------------------------------------- 1. trajectories
def test_plant_trajectory_matches_independent_integration(plant_1s, reference_1s):
    """1 s (100 ticks, dt 0.01, the default 10 substeps) on the strong analytic base motion:
    the plant's q and dq agree with the Euler-chain solve_ivp to 3.9e-10 rad and 3.2e-9 rad/s
    (max over the run), while the arm swings by up to 2.2 rad at up to 7 rad/s. The wrong-base
    variants below miss by 8e-4 rad or more."""
    err_q, err_dq = _max_errors(plant_1s, reference_1s)
    assert np.abs(reference_1s[:, :7] - reference_1s[0, :7]).max() > 1.0  # it moved
    assert err_q < 5e-9 and err_dq < 3e-8, (err_q, err_dq)


def _flip_linear(s: BaseSamples) -> BaseSamples:
    acc = s.accelerations.copy()
    acc[:, :3] *= -1
    return BaseSamples(s.rotations, s.twists, acc)


def _flip_angular(s: BaseSamples) -> BaseSamples:
    acc = s.accelerations.copy()
    acc[:, 3:] *= -1
    return BaseSamples(s.rotations, s.twists, acc)


def _classical_as_spatial(s: BaseSamples) -> BaseSamples:
    """World accelerations that make the plant's conversion cancel the -w_B x v_B term, i.e. a
    plant that takes the classical acceleration for Pinocchio's spatial one."""
    acc = s.accelerations.copy()
    acc[:, :3] += np.cross(s.twists[:, 3:], s.twists[:, :3])
    return BaseSamples(s.rotations, s.twists, acc)


def _stages_late(s: BaseSamples) -> BaseSamples:
    """Every sample moved one half-substep late (the stage times off by h/2)."""
    idx = np.minimum(np.arange(s.rotations.shape[0]) + 1, s.rotations.shape[0] - 1)
    return BaseSamples(s.rotations[idx], s.twists[idx], s.accelerations[idx])


@pytest.mark.parametrize(
    "perturb", [_flip_linear, _flip_angular, _classical_as_spatial, _stages_late]
)
def test_the_comparison_catches_wrong_base_terms(sawyer, start, reference_1s, perturb):
    """The same check on a plant fed deliberately wrong base samples fails by orders of
    magnitude more than the tolerance above (0.3 s is enough). Measured q errors: linear
    acceleration sign 0.55 rad, angular 0.58 rad, classical taken for spatial acceleration
    0.079 rad, stage instants half a substep late 7.7e-4 rad."""
    ticks = 30
    states = plant_run(sawyer, *start, ticks=ticks, perturb=perturb, limits=False)
    err_q, err_dq = _max_errors(states, reference_1s[: ticks + 1])
    assert err_q > 1e-7 or err_dq > 1e-6, (err_q, err_dq)


# ---------------------------------------------------------------------------- 2. energy
def _energy_run(robot, q0, dq0, law, ticks, substeps=10, perturb=None):
    """The plant under ``law`` with the energy balance's terms, integrated along it.

    To see the state at every RK4 substep, the plant runs at ticks of one substep
    (dt / substeps, ``substeps=1``) with the torque held over ``substeps`` of them: the same
    arithmetic as one tick of ``substeps`` substeps (the returned tick states are compared with
    that run by the caller). Over each control tick the torque is constant, so its work is
    exactly tau . (q(end) - q(start)), and the base's power f_b . nu_b
    (``ReferenceDynamics.base_power``, at the qdd of that tick's torque) is smooth and
    integrated by Simpson's rule on the substep grid. The arm's energy E = T + V in the world
    is that of the free-flyer model at the base's actual pose (``ReferenceDynamics.energy``).
    Returns (E(T) - E(0), torque work, base work, states at the control ticks).
    """
    ref = accuracy.ReferenceDynamics(robot, analytic_base, G)
    h = DT / substeps
    plant = TorquePlant(robot, h, q0, dq0, substeps=1, gravity_world=G)
    e0 = ref.energy(0.0, q0, dq0)
    torque_work = base_work = 0.0
    ticks_states = [np.concatenate((q0, dq0))]
    for k in range(ticks):
        tau = law(k * DT, plant.q, plant.dq)
        times = k * DT + np.arange(substeps + 1) * h
        path = [(plant.q, plant.dq)]
        for t in times[:-1]:
            samples = samples_for_tick(t, h, 1)
            plant.step(tau, samples if perturb is None else perturb(samples))
            path.append((plant.q, plant.dq))
        power = [
            ref.base_power(t, q, dq, ref.qdd(t, q, dq, tau))
            for t, (q, dq) in zip(times, path, strict=True)
        ]
        base_work += simpson(power, x=times)
        torque_work += tau @ (path[-1][0] - path[0][0])
        ticks_states.append(np.concatenate(path[-1]))
    d_energy = ref.energy(ticks * DT, plant.q, plant.dq) - e0
    return d_energy, torque_work, base_work, np.array(ticks_states)


def test_energy_balance_with_the_power_of_the_moving_base(sawyer, start, plant_1s):
    """d/dt (T + V) = tau . dq + f_b . nu_b along 1 s of the plant (gravity, the strong analytic
    base, the PD torque law).

    Derivation: take the arm with its base link as one system. The forces on it are gravity
    (in V), the joint torques (internal: the motors' power on the links is tau . dq) and the
    wrench f_b the base applies through the root joint, whose power is f_b . nu_b with f_b and
    the base twist nu_b in the same frame at the same point (the pairing is frame-invariant;
    Pinocchio's free-flyer RNEA gives f_b in the base frame at its origin, and nu_b is the
    free-flyer velocity). Nothing else does work, so dE/dt = tau . dq + f_b . nu_b.

    Measured over 0.5 s: base work 21.4 J, torque work 6.6 J, energy change 28.0 J, residual
    6e-11 J (3e-12 of the base work; 1.8e-9 J over 1 s). Without the base's power the balance
    would miss it whole; a plant with the sign of the base's linear acceleration flipped misses
    by 2 J in 0.2 s."""
    q0, dq0, law = start
    d_energy, torque_work, base_work, states = _energy_run(sawyer, q0, dq0, law, 50)
    np.testing.assert_allclose(states, plant_1s[:51], rtol=0, atol=1e-12)  # the same plant run
    residual = d_energy - torque_work - base_work
    assert abs(base_work) > 1.0 and abs(d_energy) > 0.1  # the base does work that matters
    assert abs(residual) < 1e-8 * abs(base_work), (residual, base_work, d_energy, torque_work)

    # the same balance on a plant fed a wrong base acceleration does not close
    d_e, w_tau, w_base, _ = _energy_run(sawyer, q0, dq0, law, 20, perturb=_flip_linear)
    assert abs(d_e - w_tau - w_base) > 1e-2 * abs(w_base)


# ---------------------------------------------------------------------------- 3. order
def test_rk4_error_falls_sixteenfold_per_halving(sawyer, start, reference_1s):
    """Substeps 1, 2, 4, 8, 16 at the 10 ms tick over 0.5 s against the Euler-chain solve_ivp
    (error: max over the run of |q| and |dq| differences): the observed order
    log2(e(n) / e(2n)) is 4 (measured 4.0002-4.0008; e(1) = 7.4e-6, e(16) = 1.1e-10)."""
    ticks = 50
    errors = []
    for substeps in (1, 2, 4, 8, 16):
        states = plant_run(sawyer, *start, ticks=ticks, substeps=substeps)
        errors.append(np.abs(states - reference_1s[: ticks + 1]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] > 1e-11  # well above the reference's own error (~1e-13)
    assert np.all(np.abs(orders - 4) < 0.2), (errors, orders)


# ---------------------------------------------------------------------------- 4. the script
def test_script_measures_sea_state_runs():
    """The accuracy script on 0.3 s of SPIR motion: the reference sees the same
    BaseTrajectory as the plant, its self-error is tiny, and the errors fall with substeps."""
    out = accuracy.measure("spir", 0.3, [1, 5])
    assert out["reference"]["self_error"]["q_max_rad"] < 1e-12
    one, five = out["substeps"]["1"], out["substeps"]["5"]
    assert five["q_max_rad"] < one["q_max_rad"] / 100
    assert one["q_max_rad"] < 1e-6 and one["torque_clips"] == 0 and one["limits"] == 0
    rec = accuracy.recommend([out], {"1": 1.0, "5": 2.0}, 1e-6, 1e-5, margin=1.0)
    assert rec["recommended_substeps"] == 1
    rec = accuracy.recommend([out], {"1": 1.0, "5": 2.0}, 1e-10, 1e-9, margin=1.0)
    assert rec["recommended_substeps"] in (5, None)
