"""The PEEC step for Sawyer (L = 10) against the kinematic floor and pink, interleaved in one run.

    python benchmarks/control_step.py [--json FILE] [--ticks N]

The states are those of a closed-loop run on `antarctic_auv` motion at 100 Hz, recorded first
and then replayed, so every callable sees the same ticks and the QP is active as often as it is
in use:

- ``constrained``: the ch4_constrained setting (joint speeds capped at 10 RPM, Q = 0.1, the
  rougher sea with hs 0.64 m, where the cap binds and the QP runs on many ticks);
- ``unconstrained``: closed form (Eq. 4.33) with direction-keeping scaling, Q = 1e-3.

Timed round-robin on each recorded tick (``timing.interleave``):

- ``kinematic_floor``: what Pinocchio must compute for a velocity-level step, the end-effector
  pose and Jacobian from one pass (``floors.py``), and ``fk_jacobian_floor``, the two-call form;
- ``peec_step``: ``PEEC.step`` on the recorded arm state, base measurement, forecast and
  reference (kinematics, errors over the horizon, first action, QP when a limit binds);
- ``forecast``: the 6-DOF ARMA(5,0) pose forecaster's update and 10-step forecast (window 100,
  Kalman), fed the recorded base poses; ``peec_step+forecast`` is their sum tick by tick;
- ``pink_ik`` (if pink, ``pin-pink``, is installed): pink's one-step differential IK on the same
  state: ``Configuration.update(q)`` (its kinematics), a ``FrameTask`` on the end-effector aimed
  at the next reference pose in the base frame (from the measured base pose), configuration and
  velocity limits (10 RPM in the constrained setting), solved by DAQP through qpsolvers;
- ``cvxpy_qp`` (if cvxpy is installed; constrained only): the same constrained PEEC QP posed in
  cvxpy (full 6L-variable form of Eqs. 4.28-4.29 with parameters, DAQP), the parameters' values
  and the solve timed, their inputs computed beforehand.

Also the wall time of a 60 s Sawyer run at 100 Hz (PEEC L = 10, ARMA forecaster) against its
simulated time, three runs after a 0.5 s one that loads the compiled kernels, and the same runs
against the CPU time the process got (on a shared machine the wall time also counts the time
spent waiting for a core; the CPU-time factor is what a machine to itself would give).

Targets (issue 15, ratios in one run): PEEC L = 10 constrained at most 4x the kinematic floor and
at least 5x faster than pink's one-step IK; the 60 s run at least 100x faster than real time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from floors import FK_JACOBIAN_FLOOR, KINEMATIC_FLOOR, fk_jacobian_floor, kinematic_floor
from swell.control import PEEC, ArmState, BaseMeasurement, JointResolver, Reference
from swell.control.peec import horizon_errors, horizon_matrices
from swell.forecast.pose import PoseForecaster
from swell.motion import PRESETS, generate
from swell.robots import load
from swell.robots.ik import solve_ik
from swell.sim import LoopConfig, run_closed_loop, straight_line
from swell.sim.kinematic_plant import KinematicPlant
from swell.sim.loop import sample_ticks
from timing import Group, Report, arguments, interleave

DT = 0.01
HORIZON = 10
RPM10 = 10 * 2 * np.pi / 60
DOWN = np.diag([1.0, -1.0, -1.0])
WARMUP = 50  # replayed ticks not timed: first calls load caches and compiled kernels
FORECASTER = "arma:5,0"
WINDOW = 100


@dataclass
class Setting:
    """One PEEC configuration: its joint-speed cap (None: the model's), Q, and the sea."""

    constrained: bool
    q_weight: float
    limit: np.ndarray | None
    hs: float | None  # significant wave height override (None: the preset's)

    def peec(self, robot):
        resolver = JointResolver(robot, DT, velocity_limit=self.limit)
        peec = PEEC(robot, resolver, HORIZON, 1.0, self.q_weight, constrained=self.constrained)
        return peec, resolver


CONSTRAINED = Setting(True, 0.1, np.full(7, RPM10), 0.64)
UNCONSTRAINED = Setting(False, 1e-3, None, None)


@dataclass
class Recording:
    """The inputs of each tick of a closed-loop run, and the forecaster's warm-up samples."""

    warm_positions: np.ndarray
    warm_quaternions: np.ndarray
    positions: list = field(default_factory=list)  # base position fed to the forecaster
    quaternions: list = field(default_factory=list)
    arms: list = field(default_factory=list)
    measurements: list = field(default_factory=list)
    forecasts: list = field(default_factory=list)
    references: list = field(default_factory=list)
    qp_ticks: int = 0
    qp_failures: int = 0

    def __len__(self) -> int:
        return len(self.arms)

    def forecaster(self) -> PoseForecaster:
        """A forecaster in the state the recorded one had before the first tick."""
        f = PoseForecaster(FORECASTER, window=WINDOW)
        for p, q in zip(self.warm_positions, self.warm_quaternions, strict=True):
            f.update(p, q)
        return f


def record(setting: Setting, ticks: int) -> Recording:
    """Run the closed loop for ``ticks`` ticks and keep every tick's inputs to the step."""
    robot = load("sawyer")
    peec, _ = setting.peec(robot)
    sea = PRESETS["antarctic_auv"]
    if setting.hs is not None:  # ch4_constrained's rougher sea
        sea = replace(sea, spectrum=replace(sea.spectrum, hs=setting.hs))
    warm = 150
    base = generate(sea, duration=(ticks + warm + HORIZON + 2) * DT, rate=100, seed=1)
    times = base.t[0] + np.arange(ticks + warm + HORIZON + 1) * DT
    samples = sample_ticks(base, times)
    positions, rotations = samples.position, samples.rotation
    quats = np.array([pin.Quaternion(r).coeffs() for r in rotations])
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 0.5, ticks * DT)
    ref_pos, ref_rot, ref_twist = line.sample(np.arange(ticks + HORIZON + 1) * DT)
    rec = Recording(positions[:warm].copy(), quats[:warm].copy())
    forecaster = rec.forecaster()
    T0 = pin.SE3(rotations[warm], positions[warm]).actInv(pin.SE3(ref_rot[0], ref_pos[0]))
    plant = KinematicPlant(robot, DT, solve_ik(robot, T0))
    for k in range(ticks):
        i = warm + k
        meas = BaseMeasurement(pin.SE3(rotations[i], positions[i]), None)
        ref = Reference(ref_pos[k : k + HORIZON + 1], ref_rot[k : k + HORIZON + 1], ref_twist[k])
        arm = ArmState(plant.q.copy(), plant.dq.copy())
        forecaster.update(positions[i], quats[i])
        fc = forecaster.forecast(HORIZON)
        solves = peec.diagnostics.qp_solves
        cmd = peec.step(arm, meas, fc, ref)
        rec.qp_ticks += peec.diagnostics.qp_solves > solves
        rec.positions.append(positions[i])
        rec.quaternions.append(quats[i])
        rec.arms.append(arm)
        rec.measurements.append(meas)
        rec.forecasts.append(fc)
        rec.references.append(ref)
        plant.step(cmd.joint_velocity)
    rec.qp_failures = peec.diagnostics.qp_failures
    return rec


def pink_ik(setting: Setting, rec: Recording, report: Report):
    """``pink(i)``: pink's one-step IK on tick i's state, or None (with a note) without pink."""
    try:
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask
    except ImportError:
        report.note(
            "pink (pin-pink) is not installed: the pink comparison is skipped "
            '(pip install -e ".[bench]")'
        )
        return None
    robot = load("sawyer")  # pink keeps its own attributes on the model: not swell's robot
    model = robot.model
    config = pink.Configuration(model, model.createData(), rec.arms[0].q)
    task = FrameTask(robot.ee_frame, position_cost=1.0, orientation_cost=1.0)
    velocity = robot.velocity_limit if setting.limit is None else setting.limit
    limits = [ConfigurationLimit(model), VelocityLimit(model, velocity)]
    targets = [
        m.T_world_base.actInv(pin.SE3(r.rotations[1], r.positions[1]))
        for m, r in zip(rec.measurements, rec.references, strict=True)
    ]
    qs = [a.q for a in rec.arms]
    report.about["pink"] = (
        f"pink {pink.__version__}: FrameTask({robot.ee_frame!r}, costs 1/1) at the next "
        "reference pose, ConfigurationLimit + VelocityLimit, daqp"
    )

    def step(i: int) -> None:
        config.update(qs[i])
        task.set_target(targets[i])
        pink.solve_ik(config, [task], DT, solver="daqp", limits=limits)

    return step


def cvxpy_qp(setting: Setting, rec: Recording, report: Report):
    """``qp(i)``: the constrained PEEC QP of tick i posed in cvxpy, or None (with a note)."""
    try:
        import cvxpy as cp
    except ImportError:
        report.note(
            'cvxpy is not installed: the cvxpy comparison is skipped (pip install -e ".[bench]")'
        )
        return None
    robot = load("sawyer")
    _, resolver = setting.peec(robot)
    A, B = horizon_matrices(HORIZON, DT)
    n = 6 * HORIZON
    u = cp.Variable(n)
    e, u0 = cp.Parameter(n), cp.Parameter(n)
    pinv, lo, hi = cp.Parameter((7, 6)), cp.Parameter(7), cp.Parameter(7)
    q_weight = np.sqrt(setting.q_weight)
    objective = cp.Minimize(cp.sum_squares(e - A @ u) + cp.sum_squares(q_weight * (u0 - B @ u)))
    problem = cp.Problem(objective, [pinv @ u[:6] <= hi, pinv @ u[:6] >= lo])
    solver = "DAQP" if "DAQP" in cp.installed_solvers() else "OSQP"
    inputs = []
    for arm, fc, ref in zip(rec.arms, rec.forecasts, rec.references, strict=True):
        T, jac = robot.pose_and_jacobian(arm.q)
        inputs.append(
            (
                horizon_errors(T, fc, ref, HORIZON).reshape(-1),
                np.concatenate([jac @ arm.dq, np.zeros(n - 6)]),
                resolver.pseudoinverse(arm.q, jac),
                *resolver.bounds(arm.q),
            )
        )
    report.about["cvxpy"] = f"cvxpy {cp.__version__}, {solver}, 6L-variable form, parameters"

    def qp(i: int) -> None:
        e.value, u0.value, pinv.value, lo.value, hi.value = inputs[i]
        problem.solve(solver=solver)

    return qp


def replay(setting: Setting, ticks: int, report: Report, peers: bool):
    """Record a run, then time the floors, the step, the forecaster and the peers on its ticks.

    Two groups: the floors, the step, the forecaster and pink (all of a size), then the step and
    cvxpy on their own, because a callable that runs right after milliseconds of other work finds
    the caches cold: interleaved with cvxpy's 3 ms the 1-2 us floor takes 5-20 us.
    """
    rec = record(setting, WARMUP + ticks)
    robot = load("sawyer")
    peec, _ = setting.peec(robot)
    forecaster = rec.forecaster()
    floor, fk_floor = kinematic_floor(robot), fk_jacobian_floor(robot)
    arms, meas, fcs, refs = rec.arms, rec.measurements, rec.forecasts, rec.references
    pos, quat = rec.positions, rec.quaternions

    calls = {
        "kinematic_floor": lambda i: floor(arms[i].q),
        "fk_jacobian_floor": lambda i: fk_floor(arms[i].q),
        "peec_step": lambda i: peec.step(arms[i], meas[i], fcs[i], refs[i]),
        "forecast": lambda i: (forecaster.update(pos[i], quat[i]), forecaster.forecast(HORIZON)),
    }
    pink_step = pink_ik(setting, rec, report) if peers else None
    if pink_step is not None:
        calls["pink_ik"] = pink_step
    group = interleave(calls, ticks, reference="kinematic_floor", warmup=WARMUP)
    group.add_sum("peec_step+forecast", ["peec_step", "forecast"])
    qp = cvxpy_qp(setting, rec, report) if peers else None
    cvx = None
    if qp is not None:
        peec2, _ = setting.peec(load("sawyer"))
        cvx = interleave(
            {"peec_step": lambda i: peec2.step(arms[i], meas[i], fcs[i], refs[i]), "cvxpy_qp": qp},
            ticks,
            reference="peec_step",
            warmup=WARMUP,
        )
    return group, cvx, rec


def hot_floor(ticks: int) -> Group:
    """The kinematic floor alone, call after call on one state: its time with hot caches (for
    reading the interleaved figure, which is what a step's own Pinocchio call meets)."""
    robot = load("sawyer")
    floor, q = kinematic_floor(robot), robot.home
    return interleave({"kinematic_floor_alone": lambda i: floor(q)}, ticks, warmup=WARMUP)


def realtime_factor(runs: int = 3) -> dict:
    """Wall time of 60 s Sawyer runs at 100 Hz with PEEC L = 10 and the ARMA forecaster."""
    robot = load("sawyer")
    base = generate("antarctic_auv", duration=65, rate=100, seed=1)
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 1.0, 58.0)
    config = LoopConfig(dt=DT, duration=60.0, warmup=2.0)

    def factory() -> PoseForecaster:
        return PoseForecaster(FORECASTER, window=WINDOW)

    # load the compiled kernels first (a one-off per process, as at a controller's start-up)
    short = LoopConfig(dt=DT, duration=0.5, warmup=2.0)
    first = PEEC(robot, JointResolver(robot, DT), HORIZON)
    run_closed_loop(robot, first, base, line, short, factory)
    factors, cpu_factors, breakdowns = [], [], []
    for _ in range(runs):
        peec = PEEC(robot, JointResolver(robot, DT), HORIZON, 1.0, 1e-3)
        start, cpu = time.perf_counter(), time.process_time()
        log = run_closed_loop(robot, peec, base, line, config, factory)
        wall = time.perf_counter() - start
        factors.append(60.0 / wall)
        cpu_factors.append(60.0 / (time.process_time() - cpu))
        step = float(log.step_time[: log.n].sum())
        breakdowns.append(
            {
                "controller_step_us": step / log.n * 1e6,
                "rest_of_loop_us": (wall - step) / log.n * 1e6,  # forecaster, sensor, plant, log
            }
        )
    return {
        "simulated_s": 60.0,
        "realtime_factors": factors,
        "realtime_factor_median": float(np.median(factors)),
        # the same runs against the CPU time this process got: on a machine shared with other
        # work the wall time also counts the time the process waited for a core
        "cpu_realtime_factors": cpu_factors,
        "cpu_realtime_factor_median": float(np.median(cpu_factors)),
        "median_run_per_tick": breakdowns[int(np.argsort(factors)[len(factors) // 2])],
    }


def main() -> None:
    args = arguments(__doc__, "control_step", ticks=2000)
    report = Report(
        "control_step",
        robot="sawyer",
        horizon=HORIZON,
        forecaster=f"{FORECASTER} window {WINDOW}, Kalman, 6 DOF",
        kinematic_floor=KINEMATIC_FLOOR,
        fk_jacobian_floor=FK_JACOBIAN_FLOOR,
    )
    group, cvx, rec = replay(CONSTRAINED, args.ticks, report, peers=True)
    report.add_group(
        "constrained",
        group,
        f"PEEC L={HORIZON} constrained (10 RPM, Q=0.1, hs 0.64 m), {args.ticks} ticks",
    )
    report.figures["constrained_qp_active_fraction"] = rec.qp_ticks / len(rec)
    report.figures["constrained_qp_failures"] = rec.qp_failures
    report.target("PEEC constrained / kinematic floor", group.ratio("peec_step"), at_most=4.0)
    if "pink_ik" in group.samples:
        report.target(
            "pink one-step IK / PEEC constrained",
            group.ratio("pink_ik", over="peec_step"),
            at_least=5.0,
        )
    if cvx is not None:
        report.add_group("cvxpy", cvx, "the same constrained ticks: PEEC step and the QP in cvxpy")
        report.figures["cvxpy_qp_over_peec_step"] = cvx.ratio("cvxpy_qp")

    free, _, rec_free = replay(UNCONSTRAINED, args.ticks, report, peers=False)
    report.add_group(
        "unconstrained", free, f"PEEC L={HORIZON} unconstrained (Q=1e-3), {args.ticks} ticks"
    )
    report.figures["unconstrained_qp_active_fraction"] = rec_free.qp_ticks / len(rec_free)
    hot = hot_floor(args.ticks)
    report.add_group("hot_floor", hot, "the kinematic floor alone, back to back (hot caches)")
    rt = realtime_factor()
    report.figures["run_60s_100hz"] = rt
    report.target(
        "60 s kinematic run (PEEC L=10 + ARMA), x real time",
        rt["realtime_factor_median"],
        at_least=100.0,
    )
    report.target(
        "60 s kinematic run, x real time in CPU time (what a machine to itself gives)",
        rt["cpu_realtime_factor_median"],
        at_least=100.0,
    )
    report.finish(args.json)


if __name__ == "__main__":
    main()
