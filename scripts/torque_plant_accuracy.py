"""How accurate is the torque plant's RK4, and how many substeps does it need? Prints JSON.

The torque plant (``swell.sim.torque_plant.TorquePlant``) integrates the arm with its base motion
prescribed by classical RK4, ``substeps`` steps per control tick, the torque held over the tick.
This script measures its error against an *independent* reference and the wall time per tick,
for a choice of substeps, on the shipped sea-state presets, and proposes the cheapest setting
that keeps the error under a stated bound.

The reference (``ReferenceDynamics``) shares no code with the plant: it builds its own Pinocchio
free-flyer model of the arm, converts the base's world-frame twist and acceleration to
Pinocchio's free-flyer state itself (derivation in ``free_flyer_state``), computes

    qdd = M(q)^-1 (tau - h),  h = RNEA_free-flyer(q, dq, base velocity, base acceleration, qdd=0)

with M from CRBA on the fixed-base model, and integrates tick by tick (the torque is held over a
tick, so the right-hand side is smooth only inside one) with ``scipy.integrate.solve_ivp``
(DOP853, rtol 1e-11, atol 1e-12 by default). Its own accuracy is reported too: the same run at
tolerances 100x tighter (``reference_self_error``).

Both integrations see the same base: the plant gets the samples ``TorquePlantConfig.build``
takes, at half-substep spacing, from the ``BaseTrajectory`` (100 Hz sea-state data, Hermite/SLERP
interpolation), and the reference the same interpolation at whatever t its integrator asks.

The torque is realistic and closed-loop: each tick, the computed torque of the moving-base
inverse dynamics (``swell.robots.dynamics.torque_split``, Eq. 5.8) for the PD acceleration

    qdd* = qdd_r + Kv (dq_r - dq) + Kp (q_r - q),   q_r(t) = q_home + A sin(2 pi f t + phase),

evaluated on each integrator's *own* state, as a controller would. Replaying a logged torque
history open-loop (e.g. the ``tau_applied`` of a WLN run) is not a usable measure: the arm under
an open-loop torque is an unstable chain of pendulums, so any difference (the log's own state,
a restart) grows until the arm tumbles into its limits, whatever the integrator; tried on
``ch5_pjtm`` for 5 s, every setting left the logged path and ran into the end stops.

Usage (from the repository root):

    PYTHONPATH=src python scripts/torque_plant_accuracy.py                # 10 s, both presets
    PYTHONPATH=src python scripts/torque_plant_accuracy.py --duration 2 --substeps 1 2 5
    PYTHONPATH=src python scripts/torque_plant_accuracy.py --scenario  # + ch5_pjtm closed loop

Findings (Sawyer, dt 0.01 s, 10 s runs, seed 1; max over the run of |q|, |dq| differences):

    substeps                      1        2        3        5        10
    PD law, spir       q rad   5.2e-7   3.1e-8   6.0e-9   7.7e-10  4.8e-11
    PD law, antarctic  q rad   5.0e-7   3.0e-8   5.8e-9   7.4e-10  4.6e-11
    PD kp 400, spir    q rad   1.5e-7   9.5e-9   1.9e-9   2.4e-10  1.5e-11
    ch5 WLN / PJTM L10 q rad   5.3e-6   3.3e-7   6.6e-8   8.6e-9   5.0e-10  (vs 20 substeps)
    ch5 worst          dq rad/s 1.3e-5  8.1e-7   1.6e-7   2.1e-8   1.3e-9
    ch5 worst     tau_applied Nm 3.3e-5 2.1e-6   4.1e-7   5.3e-8   3.1e-9
    cost per step (uncontended)  96 us   134 us   163 us   238 us   413 us

The reference's own error (rtol 1e-11 against 1e-13) is below 1e-14 rad. Bound: joint position
error < 1e-6 rad (1 um at Sawyer's 1 m reach, three orders below the tracking errors the
scenarios report) and velocity < 1e-5 rad/s over 10 s, with a factor 10 to spare for longer runs,
other arms and livelier controllers. The cheapest setting that meets it everywhere is 3 substeps
(the closed-loop Chapter 5 controllers, ``--scenario``, are the demanding case: 2 substeps give
3.3e-7 rad there; on the PD runs alone the script picks 2), 2.5x cheaper per tick than the
default 10 and 1.5x cheaper than 5.

The tests in ``tests/test_torque_plant_reference.py`` import ``ReferenceDynamics`` from here and
check it against a second, Euler-angle-chain reference on an analytic base motion.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

GRAVITY_WORLD = np.array([0.0, 0.0, -9.80665])


@dataclass(frozen=True)
class WorldBase:
    """The base's motion at one instant, world frame, classical (not spatial) quantities.

    position: p_world_base (m); rotation: R_world_base; velocity: dp/dt; omega: angular
    velocity; acceleration: d^2p/dt^2; alpha: d omega/dt (all expressed in world).
    """

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    acceleration: np.ndarray
    alpha: np.ndarray


BaseMotion = Callable[[float], WorldBase]


def free_flyer_state(base: WorldBase) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pinocchio free-flyer configuration (7,), velocity (6,) and acceleration (6,).

    Pinocchio's free-flyer velocity is the base's body twist: nu = (R^T dp/dt, R^T omega), and its
    acceleration is the plain time derivative of that vector (the joint's motion subspace is the
    identity, so the joint acceleration *is* d nu/dt). With dR/dt = [omega]x R, so that
    d(R^T)/dt = -R^T [omega]x = -[w_B]x R^T (w_B = R^T omega):

        d/dt (R^T dp/dt)  = R^T d^2p/dt^2 - w_B x (R^T dp/dt),
        d/dt (R^T omega)  = R^T d omega/dt - w_B x w_B = R^T d omega/dt.

    The quaternion (x, y, z, w) comes from scipy's ``Rotation`` (not Pinocchio's).
    """
    R = base.rotation
    v_b, w_b = R.T @ base.velocity, R.T @ base.omega
    dv_b = R.T @ base.acceleration - np.cross(w_b, v_b)
    dw_b = R.T @ base.alpha
    q = np.concatenate((base.position, Rotation.from_matrix(R).as_quat()))
    return q, np.concatenate((v_b, w_b)), np.concatenate((dv_b, dw_b))


def sample_one(trajectory, t: float) -> tuple[np.ndarray, ...]:
    """Position, quaternion, world twist and world acceleration of ``trajectory`` at one t
    (clipped to the data), by the interpolation ``BaseTrajectory.sample`` uses (``sample``
    itself wants at least two instants, and wraps the same arrays in a validated trajectory)."""
    t = min(max(float(t), float(trajectory.t[0])), float(trajectory.t[-1]))
    pos, quat, tw, acc = trajectory._interpolate(np.array([t]))
    return pos[0], quat[0], tw[0], acc[0]


def trajectory_motion(trajectory) -> BaseMotion:
    """``BaseTrajectory`` interpolated at one instant as a ``WorldBase``."""

    def motion(t: float) -> WorldBase:
        pos, quat, tw, ac = sample_one(trajectory, t)
        R = Rotation.from_quat(quat).as_matrix()
        return WorldBase(pos, R, tw[:3], tw[3:], ac[:3], ac[3:])

    return motion


class ReferenceDynamics:
    """Forward dynamics of the arm on a prescribed moving base, built without the plant's code.

    Args:
        robot: the arm (``swell.robots.Robot``); only its fixed-base Pinocchio model is used.
        motion: the base motion, t -> ``WorldBase``.
        gravity_world: gravity in the world frame (m/s^2).
    """

    def __init__(self, robot, motion: BaseMotion, gravity_world=GRAVITY_WORLD) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        root = pin.Model()
        joint = root.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "reference_base")
        root.addFrame(
            pin.Frame("reference_base", joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
        )
        self.ff_model = pin.appendModel(
            root, robot.model, root.getFrameId("reference_base"), pin.SE3.Identity()
        )
        self.ff_model.gravity.linear = np.asarray(gravity_world, dtype=float)
        self.ff_data = self.ff_model.createData()
        self.motion = motion
        self.nv = robot.nv
        self.evaluations = 0

    def _ff(self, t: float, q: np.ndarray, dq: np.ndarray):
        qb, vb, ab = free_flyer_state(self.motion(t))
        return np.concatenate((qb, q)), np.concatenate((vb, dq)), ab

    def qdd(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """M(q)^-1 (tau - h(q, dq, base(t)))."""
        self.evaluations += 1
        qff, vff, ab = self._ff(t, q, dq)
        aff = np.concatenate((ab, np.zeros(self.nv)))
        h = pin.rnea(self.ff_model, self.ff_data, qff, vff, aff)[6:]
        mass = pin.crba(self.model, self.data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T  # CRBA's upper triangle is what it guarantees
        return np.linalg.solve(mass, tau - h)

    def base_power(self, t: float, q: np.ndarray, dq: np.ndarray, qdd: np.ndarray) -> float:
        """Power the base delivers to the arm through the root joint, f_b . nu_b (W).

        f_b (the first six entries of the free-flyer RNEA at the actual qdd) is the wrench the
        base exerts on the arm, expressed in the base frame at the base origin, and nu_b the
        base's twist in the same frame: their product is the power (frame-invariant pairing).
        """
        qff, vff, ab = self._ff(t, q, dq)
        f_b = pin.rnea(self.ff_model, self.ff_data, qff, vff, np.concatenate((ab, qdd)))[:6]
        return float(f_b @ vff[:6])

    def energy(self, t: float, q: np.ndarray, dq: np.ndarray) -> float:
        """Kinetic + potential energy (J) of the arm (its base link included) in the world."""
        qff, vff, _ = self._ff(t, q, dq)
        kinetic = pin.computeKineticEnergy(self.ff_model, self.ff_data, qff, vff)
        potential = pin.computePotentialEnergy(self.ff_model, self.ff_data, qff)
        return float(kinetic + potential)

    def integrate(
        self,
        t0: float,
        t1: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau: np.ndarray,
        method: str = "DOP853",
        rtol: float = 1e-11,
        atol: float = 1e-12,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) at t1 from (q, dq) at t0 under the constant torque ``tau``."""
        n = self.nv

        def rhs(t, x):
            return np.concatenate((x[n:], self.qdd(t, x[:n], x[n:], tau)))

        sol = solve_ivp(rhs, (t0, t1), np.concatenate((q, dq)), method=method, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{t0}, {t1}]: {sol.message}")
        x = sol.y[:, -1]
        return x[:n].copy(), x[n:].copy()


# ---------------------------------------------------------------------------- the torque laws
@dataclass(frozen=True)
class PDTracking:
    """Computed torque on the moving base for a PD-tracked joint sinusoid (see module doc)."""

    q_home: np.ndarray
    amplitude: np.ndarray
    frequency: float = 0.25
    kp: float = 25.0
    kv: float = 10.0

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2 * np.pi * self.frequency
        phase = np.arange(self.q_home.size)
        s, c = np.sin(w * t + phase), np.cos(w * t + phase)
        a = self.amplitude
        return self.q_home + a * s, a * w * c, -a * w * w * s

    def __call__(self, robot, t: float, q: np.ndarray, dq: np.ndarray, base) -> np.ndarray:
        from swell.robots.dynamics import torque_split

        q_r, dq_r, ddq_r = self.reference(t)
        ddq = ddq_r + self.kv * (dq_r - dq) + self.kp * (q_r - q)
        return torque_split(robot, q, dq, ddq, base).total


# ---------------------------------------------------------------------------- the comparison
def _base_state(trajectory, t: float):
    from swell.robots.dynamics import BaseState

    _, quat, tw, acc = sample_one(trajectory, t)
    return BaseState(Rotation.from_quat(quat).as_matrix(), tw, acc)


def run_plant(robot, trajectory, q0, substeps, dt, steps, t_start, torque):
    """The plant's run: states (steps + 1, 2 nv) and wall seconds per ``step`` (steps,).

    The base is sampled as ``TorquePlantConfig.build`` samples it (every half substep over the
    run, by ``BaseTrajectory.sample``) and handed to ``TorquePlant.step`` tick by tick: the
    integrator itself, without the actuator model or the end-stop options a configured plant
    may add in ``apply``. ``torque`` is either an array (steps, nv) replayed open-loop or a law
    ``(robot, t, q, dq, BaseState) -> tau`` evaluated on the plant's own state."""
    from swell.sim.torque_plant import BaseSamples, TorquePlant

    span = 2 * substeps
    fine_times = t_start + np.arange(steps * span + 1) * (dt / span)
    fine = trajectory.sample(np.clip(fine_times, trajectory.t[0], trajectory.t[-1]))
    plant = TorquePlant(robot, dt, q0, substeps=substeps, gravity_world=GRAVITY_WORLD)
    states = [np.concatenate((plant.q, plant.dq))]
    wall = np.empty(steps)
    for k in range(steps):
        t = t_start + k * dt
        if callable(torque):
            tau = torque(robot, t, plant.q, plant.dq, _base_state(trajectory, t))
        else:
            tau = torque[k]
        tick = slice(k * span, k * span + span + 1)
        samples = BaseSamples(
            fine.rotation[tick],
            fine.twist_world[tick],
            fine.acceleration_world[tick],
            fine.quaternion[tick],
        )
        start = time.perf_counter()
        plant.step(tau, samples)
        wall[k] = time.perf_counter() - start
        states.append(np.concatenate((plant.q, plant.dq)))
    return np.array(states), wall, {"torque_clips": plant.torque_clips, "limits": plant.limit_hits}


def run_reference(robot, trajectory, q0, dt, steps, t_start, torque, rtol=1e-11, atol=1e-12):
    """The reference run: states (steps + 1, 2 nv)."""
    ref = ReferenceDynamics(robot, trajectory_motion(trajectory))
    q, dq = np.asarray(q0, dtype=float).copy(), np.zeros(robot.nv)
    states = [np.concatenate((q, dq))]
    for k in range(steps):
        t = t_start + k * dt
        if callable(torque):
            tau = torque(robot, t, q, dq, _base_state(trajectory, t))
        else:
            tau = torque[k]
        q, dq = ref.integrate(t, t + dt, q, dq, np.asarray(tau), rtol=rtol, atol=atol)
        states.append(np.concatenate((q, dq)))
    return np.array(states), ref.evaluations


def _errors(states: np.ndarray, reference: np.ndarray, nv: int) -> dict:
    d = np.abs(states - reference)
    return {
        "q_max_rad": float(d[:, :nv].max()),
        "dq_max_rad_s": float(d[:, nv:].max()),
        "q_final_rad": float(d[-1, :nv].max()),
        "dq_final_rad_s": float(d[-1, nv:].max()),
    }


def measure(preset, duration, substeps_list, seed=1, dt=0.01, kp=25.0, kv=10.0):
    """Errors of each substeps setting against the reference on one preset; JSON-able dict."""
    from swell.motion import generate
    from swell.robots import load

    robot = load("sawyer")
    steps = int(round(duration / dt))
    t_start = 1.0
    trajectory = generate(preset, duration=duration + t_start + 1.0, rate=1 / dt, seed=seed)
    amplitude = np.array([0.4, 0.3, 0.4, 0.3, 0.5, 0.5, 0.5])
    torque = PDTracking(robot.home.copy(), amplitude, kp=kp, kv=kv)
    q0 = torque.reference(t_start)[0]

    start = time.perf_counter()
    reference, evaluations = run_reference(robot, trajectory, q0, dt, steps, t_start, torque)
    ref_seconds = time.perf_counter() - start
    tight, _ = run_reference(
        robot, trajectory, q0, dt, steps, t_start, torque, rtol=1e-13, atol=1e-14
    )
    out = {
        "preset": preset,
        "torque": f"computed-torque PD tracking of a joint sinusoid (kp {kp:g}, kv {kv:g})",
        "duration_s": steps * dt,
        "dt_s": dt,
        "reference": {
            "method": "DOP853 per tick, rtol 1e-11, atol 1e-12",
            "rhs_evaluations": evaluations,
            "wall_s": ref_seconds,
            "self_error": _errors(reference, tight, robot.nv),
        },
        "joint_range_rad": float(np.ptp(reference[:, : robot.nv], axis=0).max()),
        "joint_speed_max_rad_s": float(np.abs(reference[:, robot.nv :]).max()),
        "substeps": {},
    }
    for sub in substeps_list:
        states, wall, counts = run_plant(robot, trajectory, q0, sub, dt, steps, t_start, torque)
        out["substeps"][str(sub)] = {
            **_errors(states, reference, robot.nv),
            "tick_wall_median_us": float(np.median(wall) * 1e6),
            **counts,
        }
    return out


def tick_cost(substeps_list, duration: float = 1.0, repeats: int = 5, dt: float = 0.01) -> dict:
    """Wall time per ``TorquePlant.step`` (us) for each substeps setting, on SPIR motion under
    the PD law (only ``step`` is timed): the settings are timed in turn, ``repeats`` rounds of
    ``duration`` seconds each, and the fastest round's mean is kept (the machines here are
    shared: the minimum is the cost, the rest is other people's load)."""
    from swell.motion import generate
    from swell.robots import load

    robot = load("sawyer")
    steps = int(round(duration / dt))
    trajectory = generate("spir", duration=duration + 2.0, rate=1 / dt, seed=1)
    law = PDTracking(robot.home.copy(), np.full(robot.nv, 0.3))
    q0 = law.reference(0.0)[0]
    best = {s: np.inf for s in substeps_list}
    for _ in range(repeats):
        for sub in substeps_list:
            _, wall, counts = run_plant(robot, trajectory, q0, sub, dt, steps, 0.0, law)
            if counts["limits"] or counts["torque_clips"]:
                raise RuntimeError("the timing run reached a limit: its cost is not the plain one")
            best[sub] = min(best[sub], float(wall.mean()))
    return {str(s): best[s] * 1e6 for s in substeps_list}


def recommend(
    results: list[dict], cost_us: dict, bound_q: float, bound_dq: float, margin: float
) -> dict:
    """The fewest substeps whose q and dq errors are under bound / margin on every run (the
    margin covers longer runs, other robots and livelier controllers than measured here).
    A run is a dict with ``substeps`` -> {setting: {"q_max_rad", "dq_max_rad_s"}}."""
    settings = sorted({int(s) for r in results for s in r["substeps"]})

    def worst(s: int, key: str) -> float:
        return max(r["substeps"][str(s)][key] for r in results)

    ok = [
        s
        for s in settings
        if worst(s, "q_max_rad") < bound_q / margin and worst(s, "dq_max_rad_s") < bound_dq / margin
    ]
    choice = min(ok) if ok else None
    return {
        "bound": {"q_max_rad": bound_q, "dq_max_rad_s": bound_dq, "margin": margin},
        "worst_error": {
            str(s): {"q_max_rad": worst(s, "q_max_rad"), "dq_max_rad_s": worst(s, "dq_max_rad_s")}
            for s in settings
        },
        "substeps_meeting_bound_with_margin": ok,
        "recommended_substeps": choice,
        "tick_cost_us": cost_us,
        "tick_cost_relative_to_recommended": (
            {s: c / cost_us[str(choice)] for s, c in cost_us.items()} if choice else {}
        ),
    }


def scenario_check(substeps_list, duration: float = 10.0, finest: int = 20) -> dict:
    """The Chapter 5 scenario (``ch5_pjtm``, WLN and PJTM L = 10, closed loop) run with each
    substeps setting against the same run at ``finest`` substeps (RK4 converges at fourth order,
    so that run is ~(10/finest)^4 closer to the exact one than the default): the largest joint
    position and applied-torque differences over the run and the change of the Table 5.2
    metrics. The controllers here are the real ones, stiffer than the PD law above."""
    from dataclasses import replace

    from swell.sim.scenario import load_scenario
    from swell.sim.study import run_scenario

    base = load_scenario("ch5_pjtm").shortened(duration, tuning_duration=1.0)
    base.methods = [m for m in base.methods if m.name in ("wln", "pjtm_L10")]
    base.mismatch = None  # the exact plant: this measures the integrator, not a model error
    runs = {}
    for sub in sorted({*substeps_list, finest}):
        result = run_scenario(replace(base, plant_substeps=sub))
        runs[sub] = {
            name: (
                m.log.q[: m.log.n].copy(),
                m.log.dq[: m.log.n].copy(),
                m.log.tau_applied[: m.log.n].copy(),
                m.metrics["position_error_mm"]["mean"],
                m.metrics["sum_abs_torque_Nm"]["mean"],
                m.metrics["plant_torque_clips"],
            )
            for name, m in result.methods.items()
        }
    out = {"scenario": "ch5_pjtm", "duration_s": duration, "against_substeps": finest}
    for sub in substeps_list:
        out[str(sub)] = {}
        for name, (q, dq, tau, pos, torque, clips) in runs[sub].items():
            q_f, dq_f, tau_f, pos_f, torque_f, _ = runs[finest][name]
            out[str(sub)][name] = {
                "q_max_rad": float(np.abs(q - q_f).max()),
                "dq_max_rad_s": float(np.abs(dq - dq_f).max()),
                "tau_max_Nm": float(np.abs(tau - tau_f).max()),
                "position_error_mm_mean_change": float(pos - pos_f),
                "sum_abs_torque_Nm_mean_change": float(torque - torque_f),
                "torque_clips": int(clips),
            }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["spir", "antarctic_auv"])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of control")
    parser.add_argument("--substeps", nargs="+", type=int, default=[1, 2, 3, 5, 10])
    parser.add_argument("--bound-q", type=float, default=1e-6, help="rad, max over the run")
    parser.add_argument("--bound-dq", type=float, default=1e-5, help="rad/s, max over the run")
    parser.add_argument("--margin", type=float, default=10.0, help="error < bound / margin")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--kp", type=float, default=25.0, help="PD law, 1/s^2")
    parser.add_argument("--kv", type=float, default=10.0, help="PD law, 1/s")
    parser.add_argument(
        "--scenario",
        action="store_true",
        help="also run ch5_pjtm (WLN, PJTM L=10) at each setting against 20 substeps",
    )
    args = parser.parse_args(argv)
    results = [
        measure(p, args.duration, args.substeps, args.seed, kp=args.kp, kv=args.kv)
        for p in args.presets
    ]
    report = {"runs": results}
    judged = list(results)
    if args.scenario:
        report["scenario"] = scenario = scenario_check(args.substeps, args.duration)
        for name in scenario[str(args.substeps[0])]:
            judged.append({"substeps": {str(s): scenario[str(s)][name] for s in args.substeps}})
    cost = tick_cost(args.substeps)
    report["recommendation"] = recommend(judged, cost, args.bound_q, args.bound_dq, args.margin)
    json.dump(report, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
