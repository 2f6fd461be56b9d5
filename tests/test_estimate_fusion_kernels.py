"""ImuFusion's compiled kernels against their numpy forms (``swell.estimate._fusion_reference``):
each kernel on random states, and a recorded sequence of estimates of the whole filter against
the filter written plainly with the numpy forms (late, swapped, position-only and outlier fixes).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from fusion_sea import sea_run
from swell.estimate import _fusion_kernels as kernels
from swell.estimate import _fusion_outputs as output_kernel
from swell.estimate import _fusion_reference as reference
from swell.estimate.imu_fusion import ImuFusion, ImuFusionConfig
from swell.gravity import STANDARD_GRAVITY


def _random_state(rng):
    x = np.zeros(16)
    x[0:6] = rng.normal(0, 1, 6)
    x[6:10] = Rotation.random(random_state=rng.integers(1 << 30)).as_quat()
    x[10:16] = rng.normal(0, 0.05, 6)
    A = rng.normal(0, 0.1, (15, 15))
    return x, A @ A.T + 1e-4 * np.eye(15)


def test_compiled_kernels_agree_with_their_numpy_forms():
    rng = np.random.default_rng(7)
    # the densities, then an outage longer than 0.05 s adds unmeasured motion (4 and 0.25)
    noise = np.array([1e-6, 1e-4, 1e-8, 1e-6, 0.05, 4.0, 0.25])
    for k in range(20):
        x0, P0 = _random_state(rng)
        w0, w1 = rng.normal(0, 1, 3), rng.normal(0, 1, 3)
        f0, f1 = rng.normal(0, 5, 3), rng.normal(0, 5, 3)
        dt = rng.uniform(0.001, 0.02) if k % 2 else rng.uniform(0.06, 0.5)
        x1, P1 = np.empty(16), np.empty((15, 15))
        kernels.propagate(x0, P0, w0, f0, w1, f1, dt, noise, STANDARD_GRAVITY, x1, P1)
        x1n, P1n = reference.propagate_numpy(x0, P0, w0, f0, w1, f1, dt, noise, STANDARD_GRAVITY)
        np.testing.assert_allclose(x1, x1n, rtol=0, atol=1e-12)
        np.testing.assert_allclose(P1, P1n, rtol=1e-10, atol=1e-14)
        for with_attitude in (True, False):
            x, P = _random_state(rng)
            z_p = x[:3] + rng.normal(0, 0.1, 3)
            q_z = Rotation.from_rotvec(rng.normal(0, 0.05, 3)) * Rotation.from_quat(x[6:10])
            m = 6 if with_attitude else 3
            V = np.diag(rng.uniform(1e-4, 1e-3, m))
            gate = float(chi2.ppf(0.99, m))
            xn, Pn, nis_n = reference.fix_update_numpy(
                x, P, z_p, q_z.as_quat() if with_attitude else None, V, gate
            )
            xk, Pk = x.copy(), P.copy()
            nis = kernels.fix_update(xk, Pk, z_p, q_z.as_quat(), V, with_attitude, gate)
            assert nis == pytest.approx(nis_n, rel=1e-10)
            np.testing.assert_allclose(xk, xn, rtol=0, atol=1e-12)
            np.testing.assert_allclose(Pk, Pn, rtol=1e-9, atol=1e-14)
    # a gated fix leaves the state alone in both forms
    x, P = _random_state(rng)
    xk, Pk = x.copy(), P.copy()
    nis = kernels.fix_update(xk, Pk, x[:3] + 100.0, x[6:10], np.eye(6) * 1e-6, True, 20.0)
    assert nis > 20.0
    np.testing.assert_array_equal(xk, x)
    np.testing.assert_array_equal(Pk, P)


# ---------------------------------------------------------------------------- the truth


# ---------------------------------------------------------------------------- recorded sequence
class _NumpyFilter:
    """The filter written plainly with the numpy forms (``propagate_numpy``, ``fix_update_numpy``,
    ``outputs_numpy``): every node after the earliest fix received since the last read is
    recomputed from its predecessor, with the fixes known so far applied at their stamps. It
    starts from the first fix received (which must have an attitude and lie within the IMU
    samples received)."""

    def __init__(self, config: ImuFusionConfig):
        c = self.config = config
        self.noise = np.array(
            [
                c.gyro_noise_density**2,
                c.accel_noise_density**2,
                c.gyro_bias_random_walk**2,
                c.accel_bias_random_walk**2,
                c.imu_gap,
                c.gap_acceleration_std**2,
                c.gap_rate_std**2,
            ]
        )
        self.gravity = np.array(c.gravity)
        self.t, self.w, self.f, self.nodes, self.fixes = [], [], [], [], []
        self.init = None
        self.dirty = 0

    def add_imu(self, t, w, f):
        self.t.append(t)
        self.w.append(np.asarray(w, float))
        self.f.append(np.asarray(f, float))
        self.nodes.append(None)

    def add_fix(self, t, p, q=None, V=None):
        c = self.config
        if V is None:
            V = (
                np.eye(3) * c.fix_position_std**2
                if q is None
                else np.diag([c.fix_position_std**2] * 3 + [c.fix_attitude_std**2] * 3)
            )
        fix = (t, len(self.fixes), np.asarray(p, float), q, V)
        if self.init is None:
            self.init = fix
            x0 = np.zeros(16)
            x0[0:3], x0[6:10] = p, q
            P0 = np.zeros((15, 15))
            ix = [0, 1, 2, 6, 7, 8]
            P0[np.ix_(ix, ix)] = V
            P0[3:6, 3:6] = np.eye(3) * c.initial_velocity_std**2
            P0[9:12, 9:12] = np.eye(3) * c.initial_accel_bias_std**2
            P0[12:15, 12:15] = np.eye(3) * c.initial_gyro_bias_std**2
            self.start = (x0, P0)
        else:
            self.fixes.append(fix)
        self.dirty = min(self.dirty, int(np.searchsorted(self.t, t)))

    def _readings(self, j, s):
        t0, t1 = self.t[j - 1], self.t[j]
        a = (s - t0) / (t1 - t0)
        return (
            self.w[j - 1] + a * (self.w[j] - self.w[j - 1]),
            self.f[j - 1] + a * (self.f[j] - self.f[j - 1]),
        )

    def _node(self, j):
        t_b = self.t[j]
        if self.nodes[j - 1] is not None:
            t_a, (x, P) = self.t[j - 1], self.nodes[j - 1]
        elif self.init[0] <= t_b:
            t_a, (x, P) = self.init[0], self.start
        else:
            return None
        w_a, f_a = self._readings(j, t_a)
        for t_s, _, p, q, V in sorted(self.fixes, key=lambda r: r[:2]):
            if t_a < t_s <= t_b:
                w_s, f_s = self._readings(j, t_s)
                x, P = reference.propagate_numpy(
                    x, P, w_a, f_a, w_s, f_s, t_s - t_a, self.noise, self.gravity
                )
                gate = float(chi2.ppf(self.config.gate_probability, 3 if q is None else 6))
                x, P, _ = reference.fix_update_numpy(x, P, p, q, V, gate)
                t_a, w_a, f_a = t_s, w_s, f_s
        if t_b > t_a:
            x, P = reference.propagate_numpy(
                x, P, w_a, f_a, self.w[j], self.f[j], t_b - t_a, self.noise, self.gravity
            )
        return x, P

    def estimate(self, t=None):
        for j in range(max(self.dirty, 1), len(self.t)):
            self.nodes[j] = self._node(j)
        self.dirty = len(self.t)
        k = len(self.t) - 1
        x, P = self.nodes[k]
        w, f = self.w[k], self.f[k]
        if t is not None:
            step = max(self.t[k] - self.t[k - 1], 1e-4)
            t_cur = self.t[k]
            while t_cur < t:
                h = min(step, t - t_cur)
                x, P = reference.propagate_numpy(x, P, w, f, w, f, h, self.noise, self.gravity)
                t_cur += h
        c = self.config
        return reference.outputs_numpy(
            x,
            P,
            w,
            f,
            np.array(self.t),
            np.array(self.w),
            c.angular_acceleration_window,
            c.gyro_noise_density,
            c.accel_noise_density,
            self.gravity,
        )


def test_a_recorded_sequence_of_estimates_matches_the_numpy_filter():
    """3 s of sea motion at 200 Hz with fixes at 20 Hz arriving 30 ms late, two of them swapped,
    every seventh one position-only and one an outlier; ``estimate()`` every second sample and
    a prediction 12 ms ahead every tenth: each equals the plain numpy filter's (recorded on the
    code before the compiled output and replay kernels) to 1e-9 (covariances to 1e-9 relative)."""
    traj, t, gyro, accel, fixes, config, _ = sea_run("spir", seed=21, duration=3.0)
    stamps, fix_p, fix_q = fixes
    n = stamps.size
    fix_p = fix_p.copy()
    fix_p[25] += [0.5, 0.0, 0.0]  # an outlier
    arrival = stamps + 0.03
    arrival[[12, 13]] = stamps[13] + [0.01, 0.005]  # 13 then 12, both after 13's stamp
    est, ref = ImuFusion(config), _NumpyFilter(config)
    order = np.argsort(arrival, kind="stable")
    j = 0
    checked = 0
    for k in range(t.size):
        while j < n and arrival[order[j]] < t[k]:
            i = order[j]
            q = None if i % 7 == 3 else fix_q[i]
            est.add_fix(stamps[i], fix_p[i], q)
            ref.add_fix(stamps[i], fix_p[i], q)
            j += 1
        est.add_imu(t[k], gyro[k], accel[k])
        ref.add_imu(t[k], gyro[k], accel[k])
        if k % 2 or not est.ready:
            continue
        ahead = None if k % 10 else t[k] + 0.012
        e = est.estimate(ahead)
        position, R, twist, acc, pose_cov, twist_cov, acc_cov = ref.estimate(ahead)
        assert e.t == (t[k] if ahead is None else ahead)
        for got, want in ((e.position, position), (e.rotation, R), (e.twist_world, twist)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        np.testing.assert_allclose(e.acceleration_world, acc, rtol=1e-9, atol=1e-9)
        for got, want in (
            (e.pose_covariance, pose_cov),
            (e.twist_covariance, twist_cov),
            (e.acceleration_covariance, acc_cov),
        ):
            scale = np.sqrt(np.outer(np.diag(want), np.diag(want)))
            scale[~np.isfinite(scale)] = 1.0
            np.testing.assert_allclose(got / scale, want / scale, rtol=0, atol=1e-9)
        assert e.observed == (True,) * 6
        checked += 1
    c = est.counters
    assert checked > 250 and c.fixes_late == n - 1 and c.fixes_outliers == 1
    assert c.fixes_out_of_order == 1 and c.fixes_applied == n - 1


def test_compiled_outputs_agree_with_their_numpy_form():
    """``outputs`` (estimate()'s kernel) against ``outputs_numpy``: random states, jittered
    clocks and gyro histories, windows that hold 1 to 30 samples, inside a ring buffer whose
    live part starts at ``lo``."""
    rng = np.random.default_rng(17)
    gravity = np.asarray(STANDARD_GRAVITY)
    for _ in range(40):
        x, P = _random_state(rng)
        x[6:10] *= rng.uniform(0.9, 1.1)  # the kernel normalises the quaternion
        n = int(rng.integers(1, 40))
        lo = int(rng.integers(0, 5))
        t = np.cumsum(rng.uniform(0.004, 0.006, lo + n + 3)) + 10.0
        w_buf = rng.normal(0, 1, (t.size, 3)) * 0.01 + np.sin(5 * t)[:, None] * [1, -2, 0.5]
        k = lo + n - 1
        w, f = rng.normal(0, 1, 3), rng.normal(0, 5, 3)
        window = float(rng.choice([0.02, 0.05, 0.15]))
        dens = (float(rng.choice([0.0, 1e-4])), 1e-3)
        out = np.empty(output_kernel.OUT_SIZE)
        output_kernel.outputs(x, P, w, f, t, w_buf, lo, k, window, *dens, gravity, out)
        want = reference.outputs_numpy(
            x, P, w, f, t[lo : k + 1], w_buf[lo : k + 1], window, *dens, gravity
        )
        got = [
            out[output_kernel.OUT_POSITION],
            out[output_kernel.OUT_ROTATION].reshape(3, 3),
            out[output_kernel.OUT_TWIST],
            out[output_kernel.OUT_ACCELERATION],
        ]
        for g, v in zip(got, want[:4], strict=True):
            np.testing.assert_allclose(g, v, rtol=0, atol=1e-12 * max(1.0, np.abs(v).max()))
        for g, v in zip(
            (
                out[output_kernel.OUT_POSE_COV],
                out[output_kernel.OUT_TWIST_COV],
                out[output_kernel.OUT_ACCELERATION_COV],
            ),
            want[4:],
            strict=True,
        ):
            v = v.ravel()
            finite = np.isfinite(v)
            assert np.array_equal(np.isfinite(g), finite)
            np.testing.assert_allclose(g[finite], v[finite], rtol=1e-10, atol=1e-14)
