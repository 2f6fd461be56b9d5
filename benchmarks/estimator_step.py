"""Time the base state estimator (swell.estimate.ImuFusion) beside the PEEC step it feeds.

    python benchmarks/estimator_step.py [--json FILE] [--ticks N]

A 100 Hz control loop on `antarctic_auv` motion (the ch4_constrained setting of
``benchmarks/control_step.py``: Sawyer, PEEC L = 10, joint speeds capped at 10 RPM, Q = 0.1,
hs 0.64 m, ARMA(5,0) forecaster). Per tick, in one process and interleaved: two IMU samples
(200 Hz, consumer MEMS noise) into the estimator, a pose fix every fifth tick (20 Hz) stamped
30 ms in the past (so each fix rewinds and replays about 6 samples), one ``estimate()``, then the
forecaster update and the PEEC step, fed with the estimated base pose. Each part is timed on its
own (``timing.Collector``: the parts run in turn on every tick, so they are interleaved), and so
is the kinematic floor (``floors.py``) on the arm's state of the tick; the ratios to the PEEC
step's p50, to the IMU sample's and to the floor's (all measured in the same run) are what to
compare across machines.

Targets (p50), as ratios to the kinematic floor timed in the same run (issue 15): an IMU sample
at most 10x, ``estimate()`` at most 8x, a fix 30 ms late at most 25x; and, absolute as they were
set with the estimator: per IMU sample under 30 us, ``estimate()`` under 25 us and a fix 30 ms
late under 60 us, i.e. a few IMU samples' worth each.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from floors import KINEMATIC_FLOOR, kinematic_floor
from swell.control import PEEC, ArmState, BaseMeasurement, JointResolver, Reference
from swell.estimate import ImuFusion, ImuFusionConfig
from swell.forecast.pose import PoseForecaster
from swell.motion import PRESETS, ImuNoise, generate, synthesize_imu
from swell.robots import load
from swell.robots.ik import solve_ik
from swell.sim import straight_line
from swell.sim.kinematic_plant import KinematicPlant
from timing import Collector, Report, arguments

DT = 0.01
HORIZON = 10
IMU_PER_TICK = 2
FIX_EVERY = 5
FIX_DELAY = 0.03
RPM10 = 10 * 2 * np.pi / 60
DOWN = np.diag([1.0, -1.0, -1.0])


def run(ticks: int) -> dict:
    robot = load("sawyer")
    resolver = JointResolver(robot, DT, velocity_limit=np.full(7, RPM10))
    peec = PEEC(robot, resolver, HORIZON, 1.0, 0.1, constrained=True)
    forecaster = PoseForecaster("arma:5,0", window=100)
    sea = PRESETS["antarctic_auv"]
    sea = replace(sea, spectrum=replace(sea.spectrum, hs=0.64))
    warm = 150
    n_ticks = ticks + warm + HORIZON + 2
    base = generate(sea, duration=n_ticks * DT, rate=IMU_PER_TICK / DT, seed=1)
    noise = ImuNoise.consumer_mems()
    imu = synthesize_imu(base, None, noise, seed=2)
    rng = np.random.default_rng(3)
    fix_pos = base.position + rng.normal(0, 1e-3, base.position.shape)
    fix_q = (
        Rotation.from_rotvec(rng.normal(0, np.radians(0.1), (len(base), 3)))
        * Rotation.from_matrix(base.rotation)
    ).as_quat()
    est = ImuFusion(
        ImuFusionConfig.from_imu_noise(
            noise,
            gyro_bias_random_walk=2e-4,
            fix_position_std=1e-3,
            fix_attitude_std=np.radians(0.1),
        )
    )
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 0.5, ticks * DT)
    ref_pos, ref_rot, ref_twist = line.sample(np.arange(ticks + HORIZON + 1) * DT)
    delay_samples = int(round(FIX_DELAY * IMU_PER_TICK / DT))
    times = Collector()
    floor = kinematic_floor(robot)
    plant = None
    for tick in range(warm + ticks):
        for s in range(IMU_PER_TICK):
            i = tick * IMU_PER_TICK + s
            start = time.perf_counter()
            est.add_imu(imu.t[i], imu.angular_velocity[i], imu.specific_force[i])
            times.add("imu_sample", time.perf_counter() - start)
        i = tick * IMU_PER_TICK + IMU_PER_TICK - 1 - delay_samples
        if tick % FIX_EVERY == 0 and i >= 0:
            start = time.perf_counter()
            est.add_fix(imu.t[i], fix_pos[i], fix_q[i])
            times.add("fix_late_30ms", time.perf_counter() - start)
        if not est.ready:
            continue
        start = time.perf_counter()
        e = est.estimate()
        times.add("estimate", time.perf_counter() - start)
        quat = e.quaternion
        if tick < warm:
            forecaster.update(e.position, quat)
            continue
        k = tick - warm
        meas = pin.SE3(e.rotation, e.position)
        if plant is None:
            T0 = meas.actInv(pin.SE3(ref_rot[0], ref_pos[0]))
            plant = KinematicPlant(robot, DT, solve_ik(robot, T0))
        ref = Reference(ref_pos[k : k + HORIZON + 1], ref_rot[k : k + HORIZON + 1], ref_twist[k])
        arm = ArmState(plant.q.copy(), plant.dq.copy())
        start = time.perf_counter()
        forecaster.update(e.position, quat)
        fc = forecaster.forecast(HORIZON)
        cmd = peec.step(arm, BaseMeasurement(meas, None), fc, ref)
        times.add("forecast+peec_step", time.perf_counter() - start)
        start = time.perf_counter()
        floor(arm.q)
        times.add("kinematic_floor", time.perf_counter() - start)
        plant.step(cmd.joint_velocity)
    # the first ticks load compiled kernels (a one-off per process): not reported
    skip = 50
    group = times.group(
        "forecast+peec_step",
        skip={
            "imu_sample": skip * IMU_PER_TICK,
            "fix_late_30ms": skip // FIX_EVERY,
            "estimate": skip,
            "forecast+peec_step": skip,
            "kinematic_floor": skip,
        },
    )
    per_tick = (
        IMU_PER_TICK * group.p50("imu_sample")
        + group.p50("fix_late_30ms") / FIX_EVERY
        + group.p50("estimate")
    )
    return group, per_tick, est.counters.__dict__


def main() -> None:
    args = arguments(__doc__, "estimator_step", ticks=2000)
    report = Report(
        "estimator_step",
        robot="sawyer",
        horizon=HORIZON,
        control_rate_hz=1 / DT,
        imu_rate_hz=IMU_PER_TICK / DT,
        fix_rate_hz=1 / (DT * FIX_EVERY),
        fix_delay_s=FIX_DELAY,
        kinematic_floor=KINEMATIC_FLOOR,
    )
    group, per_tick, counters = run(args.ticks)
    title = f"estimator parts and the PEEC step (forecast included), {args.ticks} ticks"
    report.add_group("estimator", group, title)
    imu = group.p50("imu_sample")
    report.figures["estimator_per_tick_p50_us"] = per_tick
    step = group.p50("forecast+peec_step")
    report.figures["estimator_per_tick_over_forecast_peec_step"] = per_tick / step
    report.figures["ratios_to_imu_sample_p50"] = {
        "fix_late_30ms": group.p50("fix_late_30ms") / imu,
        "estimate": group.p50("estimate") / imu,
    }
    report.figures["imu_sample_over_kinematic_floor"] = group.ratio(
        "imu_sample", over="kinematic_floor"
    )
    report.figures["counters"] = counters
    # issue 15: the estimator under a stated ratio to the kinematic floor timed in the same run
    # (the absolute targets below, as they were set with the estimator, divided by the 2.4-3 us
    # interleaved floor of the machine they were set on)
    floor = group.p50("kinematic_floor")
    report.target("IMU sample / kinematic floor", imu / floor, at_most=10.0)
    report.target("estimate() / kinematic floor", group.p50("estimate") / floor, at_most=8.0)
    report.target(
        "fix 30 ms late / kinematic floor", group.p50("fix_late_30ms") / floor, at_most=25.0
    )
    # the estimator's own targets, absolute, as they were set with it
    report.target("IMU sample p50, us", imu, at_most=30.0, unit=" us")
    report.target("estimate() p50, us", group.p50("estimate"), at_most=25.0, unit=" us")
    report.target("fix 30 ms late p50, us", group.p50("fix_late_30ms"), at_most=60.0, unit=" us")
    report.finish(args.json)


if __name__ == "__main__":
    main()
