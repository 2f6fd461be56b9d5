"""Time the PEEC control step for Sawyer with L = 10, as a real control loop runs it.

    python benchmarks/control_step.py [--json FILE] [--ticks N]

Per tick, timed together: the 6-DOF base-pose forecast update (ARMA(5,0), 100-sample window,
Kalman correction) and its 10-step forecast, then the PEEC step (kinematics, errors over the
horizon, first action, QP if a limit is active, joint velocities). The ticks replay a closed-loop
run on `antarctic_auv` motion at 100 Hz, so the QP is active as often as it is in use:

- ``peec_constrained``: the ch4_constrained setting (joint speeds capped at 10 RPM, Q = 0.1,
  the rougher sea with hs 0.64 m, where the cap binds and the QP runs on many ticks);
- ``peec_unconstrained``: closed form (Eq. 4.33) with direction-keeping scaling, Q = 1e-3.

Also, in the same run: the same constrained QP posed through cvxpy (a generic modelling layer,
full 6L-variable form of Eqs. 4.28-4.29 with parameters, solved by DAQP) against swell's structured
step on the same ticks, as a ratio; and the wall time of a 60 s Sawyer run at 100 Hz (PEEC L = 10)
against its simulated time (after a 0.5 s run that loads the compiled kernels, a one-off per
process). Targets: p50 under 200 us constrained; at least 50x real time.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from swell.control import PEEC, ArmState, BaseMeasurement, JointResolver, Reference  # noqa: E402
from swell.control.peec import horizon_errors, horizon_matrices  # noqa: E402
from swell.forecast.pose import PoseForecaster  # noqa: E402
from swell.motion import PRESETS, generate  # noqa: E402
from swell.robots import load  # noqa: E402
from swell.sim import LoopConfig, run_closed_loop, straight_line  # noqa: E402
from swell.sim.kinematic_plant import KinematicPlant  # noqa: E402
from swell.sim.loop import sample_ticks  # noqa: E402
from timing import write_json  # noqa: E402

DT = 0.01
HORIZON = 10
RPM10 = 10 * 2 * np.pi / 60
DOWN = np.diag([1.0, -1.0, -1.0])


def _percentiles(samples: list[float]) -> dict[str, float]:
    arr = np.asarray(samples) * 1e6
    return {"p50_us": float(np.median(arr)), "p99_us": float(np.percentile(arr, 99))}


def replay(constrained: bool, ticks: int, cvx=None) -> dict:
    """Closed loop over ``ticks``; times forecast + PEEC per tick (and cvxpy if given)."""
    robot = load("sawyer")
    limit = np.full(7, RPM10) if constrained else None
    q_weight = 0.1 if constrained else 1e-3
    resolver = JointResolver(robot, DT, velocity_limit=limit)
    peec = PEEC(robot, resolver, HORIZON, 1.0, q_weight, constrained=constrained)
    forecaster = PoseForecaster("arma:5,0", window=100)
    warm = 150
    sea = PRESETS["antarctic_auv"]
    if constrained:  # ch4_constrained's rougher sea
        sea = replace(sea, spectrum=replace(sea.spectrum, hs=0.64))
    base = generate(sea, duration=(ticks + warm + HORIZON + 2) * DT, rate=100, seed=1)
    times = base.t[0] + np.arange(ticks + warm + HORIZON + 1) * DT
    ticks_base = sample_ticks(base, times)
    positions, rotations = ticks_base.position, ticks_base.rotation
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 0.5, ticks * DT)
    ref_pos, ref_rot, ref_twist = line.sample(np.arange(ticks + HORIZON + 1) * DT)
    for k in range(warm):
        forecaster.update(positions[k], pin.Quaternion(rotations[k]).coeffs())
    from swell.robots.ik import solve_ik

    T0 = pin.SE3(rotations[warm], positions[warm]).actInv(pin.SE3(ref_rot[0], ref_pos[0]))
    plant = KinematicPlant(robot, DT, solve_ik(robot, T0))
    step_times, cvx_times, swell_qp_times = [], [], []
    qp_active = 0
    for k in range(ticks):
        i = warm + k
        meas = pin.SE3(rotations[i], positions[i])
        quat = pin.Quaternion(rotations[i]).coeffs()
        ref = Reference(ref_pos[k : k + HORIZON + 1], ref_rot[k : k + HORIZON + 1], ref_twist[k])
        arm = ArmState(plant.q.copy(), plant.dq.copy())
        solves_before = peec.diagnostics.qp_solves
        start = time.perf_counter()
        forecaster.update(positions[i], quat)
        fc = forecaster.forecast(HORIZON)
        cmd = peec.step(arm, BaseMeasurement(meas, None), fc, ref)
        step_times.append(time.perf_counter() - start)
        if peec.diagnostics.qp_solves > solves_before:
            qp_active += 1
        if cvx is not None:
            cvx_times.append(cvx(robot, resolver, peec, arm, fc, ref))
            start = time.perf_counter()
            peec.step(arm, BaseMeasurement(meas, None), fc, ref)
            swell_qp_times.append(time.perf_counter() - start)
        plant.step(cmd.joint_velocity)
    out = _percentiles(step_times)
    out["ticks"] = ticks
    out["qp_active_fraction"] = qp_active / ticks
    out["qp_failures"] = peec.diagnostics.qp_failures
    if cvx is not None:
        out["cvxpy_full_qp"] = _percentiles(cvx_times)
        out["swell_step_same_ticks"] = _percentiles(swell_qp_times)
    return out


def make_cvxpy_solver():
    """The constrained PEEC QP posed in cvxpy (Eqs. 4.28-4.29 as written), or None."""
    try:
        import cvxpy as cp
    except ImportError:
        return None
    A, B = horizon_matrices(HORIZON, DT)
    n = 6 * HORIZON
    u = cp.Variable(n)
    e = cp.Parameter(n)
    u0 = cp.Parameter(n)
    pinv = cp.Parameter((7, 6))
    lo = cp.Parameter(7)
    hi = cp.Parameter(7)
    q_weight = np.sqrt(0.1)
    objective = cp.Minimize(cp.sum_squares(e - A @ u) + cp.sum_squares(q_weight * (u0 - B @ u)))
    problem = cp.Problem(objective, [pinv @ u[:6] <= hi, pinv @ u[:6] >= lo])
    solver = "DAQP" if "DAQP" in cp.installed_solvers() else "OSQP"

    def solve(robot, resolver, peec, arm, fc, ref) -> float:
        T = robot.fk(arm.q)
        jac = robot.jacobian(arm.q)
        start = time.perf_counter()
        e.value = horizon_errors(T, fc, ref, HORIZON).reshape(-1)
        u0.value = np.concatenate([jac @ arm.dq, np.zeros(n - 6)])
        pinv.value = resolver.pseudoinverse(arm.q, jac)
        lo.value, hi.value = resolver.bounds(arm.q)
        problem.solve(solver=solver)
        return time.perf_counter() - start

    solve.solver = solver
    return solve


def realtime_factor() -> dict:
    """Wall time of a 60 s Sawyer run at 100 Hz with PEEC L = 10 and the ARMA forecaster."""
    robot = load("sawyer")
    base = generate("antarctic_auv", duration=65, rate=100, seed=1)
    peec = PEEC(robot, JointResolver(robot, DT), HORIZON, 1.0, 1e-3)
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 1.0, 58.0)
    config = LoopConfig(dt=DT, duration=60.0, warmup=2.0)

    def factory() -> PoseForecaster:
        return PoseForecaster("arma:5,0", window=100)

    # load the compiled kernels first (a one-off per process, as at a controller's start-up)
    short = LoopConfig(dt=DT, duration=0.5, warmup=2.0)
    run_closed_loop(
        robot, PEEC(robot, JointResolver(robot, DT), HORIZON), base, line, short, factory
    )
    start = time.perf_counter()
    run_closed_loop(robot, peec, base, line, config, factory)
    wall = time.perf_counter() - start
    return {"simulated_s": 60.0, "wall_s": wall, "realtime_factor": 60.0 / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write results to this JSON file")
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    cvx = make_cvxpy_solver()
    constrained = replay(True, args.ticks)
    if cvx is not None:  # a separate pass, so cvxpy's work does not disturb the timing above
        constrained.update(
            {
                k: v
                for k, v in replay(True, args.ticks, cvx).items()
                if k.startswith(("cvx", "swell"))
            }
        )
    results = {
        "robot": "sawyer",
        "horizon": HORIZON,
        "forecaster": "arma:5,0 window 100, Kalman, 6 DOF",
        "peec_constrained": constrained,
        "peec_unconstrained": replay(False, args.ticks),
        "run_60s_100hz": realtime_factor(),
        "targets": {"peec_constrained_p50_us": 200.0, "realtime_factor_min": 50.0},
    }
    if cvx is not None:
        results["cvxpy"] = {
            "solver": cvx.solver,
            "p50_ratio_cvxpy_over_swell": constrained["cvxpy_full_qp"]["p50_us"]
            / constrained["swell_step_same_ticks"]["p50_us"],
        }
    else:
        results["cvxpy"] = "not installed (pip install cvxpy) - comparison skipped"
    write_json(results, args.json)


if __name__ == "__main__":
    main()
