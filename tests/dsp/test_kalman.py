"""The EKF of radarcli.dsp.kalman: Jacobian, missing radial velocity, consistency (NEES)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats

from radarcli.dsp import kalman

DT = 0.05
ACCEL = 2.0  # m/s^2, the TrackingConfig default
NOISE = np.array([0.3, math.radians(0.3), 0.2])  # the TrackingConfig defaults: m, rad, m/s
RUNS, STEPS = 200, 100


def test_jacobian_matches_finite_differences() -> None:
    x = np.array([[40.0, -7.0, -3.0, 1.5], [5.0, 12.0, 2.0, -4.0]])
    _, h = kalman.measure(x)
    eps = 1e-6
    for j in range(4):
        d = np.zeros(4)
        d[j] = eps
        num = (kalman.measure(x + d)[0] - kalman.measure(x - d)[0]) / (2 * eps)
        np.testing.assert_allclose(h[:, :, j], num, rtol=1e-6, atol=1e-9)


def test_measure_is_polar_and_range_rate() -> None:
    x = np.array([[30.0, 30.0, 1.0, 1.0], [10.0, 0.0, -2.0, 5.0]])
    z, _ = kalman.measure(x)
    np.testing.assert_allclose(z[:, 0], [30 * math.sqrt(2), 10.0])
    np.testing.assert_allclose(z[:, 1], [math.pi / 4, 0.0])
    np.testing.assert_allclose(z[:, 2], [math.sqrt(2), -2.0])  # > 0 receding
    r, az, vr = kalman.polar(x)
    np.testing.assert_allclose(np.stack([r, az, vr], 1), z)


def test_azimuth_innovation_is_wrapped() -> None:
    z = np.array([[10.0, math.pi - 0.01, np.nan]])
    z_pred = np.array([[10.0, -math.pi + 0.01, 0.0]])
    nu = kalman.innovations(z, z_pred)
    np.testing.assert_allclose(nu[0, 0], [0.0, -0.02, 0.0], atol=1e-12)


def test_missing_radial_velocity_is_a_range_azimuth_update() -> None:
    rng = np.random.default_rng(3)
    x = np.array([[40.0, 3.0, -2.0, 0.5]])
    a = rng.standard_normal((4, 4))
    p = (a @ a.T + 4 * np.eye(4))[None]
    z_pred, h = kalman.measure(x)
    z = np.array([[40.5, 0.08, np.nan]])
    xu, pu = kalman.update(x, p, z, z_pred, h, NOISE)
    # the 2-D EKF written out
    h2, r2 = h[0, :2], np.diag(NOISE[:2] ** 2)
    s2 = h2 @ p[0] @ h2.T + r2
    k = p[0] @ h2.T @ np.linalg.inv(s2)
    nu = z[0, :2] - z_pred[0, :2]
    np.testing.assert_allclose(xu[0], x[0] + k @ nu, rtol=1e-12)
    np.testing.assert_allclose(pu[0], (np.eye(4) - k @ h2) @ p[0], rtol=1e-9, atol=1e-12)
    # and the gate uses the 2-D block of S
    s = kalman.innovation_covariance(p, h, NOISE)
    d2 = kalman.gate_distances(z, z_pred, s)
    np.testing.assert_allclose(d2[0, 0], nu @ np.linalg.solve(s2, nu), rtol=1e-12)


def test_initial_state_covariance() -> None:
    z = np.array([[20.0, math.pi / 2, 1.5], [20.0, 0.0, np.nan]])
    x, p = kalman.initial_state(z, NOISE, 10.0)
    np.testing.assert_allclose(x, [[0.0, 20.0, 0.0, 1.5], [20.0, 0.0, 0.0, 0.0]], atol=1e-12)
    # at 90 deg the range is along y, the cross-range (20 m x 0.3 deg) along x
    np.testing.assert_allclose(
        np.diag(p[0]), [(20 * NOISE[1]) ** 2, 0.09, 100.0, 0.04], rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(np.diag(p[1]), [0.09, (20 * NOISE[1]) ** 2, 100.0, 100.0])


def _simulate(seed: int, use_vr: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RUNS independent CV targets (white acceleration ACCEL), filtered; truth, estimates, P.

    Truth starts at x0 ~ N(m0, P0) and the filter at (m0, P0): the textbook
    set-up in which the normalized estimation error squared is chi-square(4).
    """
    rng = np.random.default_rng(seed)
    m0 = np.array([40.0, 5.0, -3.0, 0.5])
    p0 = np.diag([1.0, 1.0, 4.0, 4.0])
    truth = m0 + rng.standard_normal((RUNS, 4)) @ np.linalg.cholesky(p0).T
    x, p = np.tile(m0, (RUNS, 1)), np.tile(p0, (RUNS, 1, 1))
    f = kalman.cv_transition(DT)
    est, cov, tru = [], [], []
    for _ in range(STEPS):
        a = ACCEL * rng.standard_normal((RUNS, 2))
        truth = truth @ f.T
        truth[:, :2] += 0.5 * a * DT**2
        truth[:, 2:] += a * DT
        x, p = kalman.predict(x, p, DT, ACCEL)
        zt, _ = kalman.measure(truth)
        z = zt + NOISE * rng.standard_normal((RUNS, 3))
        if not use_vr:
            z[:, 2] = np.nan
        z_pred, h = kalman.measure(x)
        x, p = kalman.update(x, p, z, z_pred, h, NOISE)
        est.append(x)
        cov.append(p)
        tru.append(truth.copy())
    return np.array(tru), np.array(est), np.array(cov)


def test_process_noise_is_the_held_acceleration() -> None:
    """Q equals the covariance of ``[a dt^2 / 2, a dt]`` per axis."""
    q = kalman.cv_process_noise(DT, ACCEL)
    g = np.array([[DT**2 / 2, 0], [0, DT**2 / 2], [DT, 0], [0, DT]])
    np.testing.assert_allclose(q, ACCEL**2 * g @ g.T, rtol=1e-12)


@pytest.mark.parametrize("use_vr", [True, False])
def test_ekf_is_consistent_nees(use_vr: bool) -> None:
    """Mean NEES over 200 seeded runs lies in the chi-square(4 x 200) / 200 95 % band."""
    truth, est, cov = _simulate(7, use_vr)
    err = est - truth
    nees = np.einsum("kri,krij,krj->kr", err, np.linalg.inv(cov), err)
    lo = scipy.stats.chi2.ppf(0.025, 4 * RUNS) / RUNS
    hi = scipy.stats.chi2.ppf(0.975, 4 * RUNS) / RUNS
    for k in (9, 49, 99):
        assert lo <= nees[k].mean() <= hi, (k, nees[k].mean(), lo, hi)
    # converged onto the truth: position error well below the raw measurement error
    pos_rms = math.sqrt(np.mean(err[-1, :, :2] ** 2))
    assert pos_rms < 0.2
    # and the filter's own covariance says so
    assert math.sqrt(np.mean(cov[-1, :, [0, 1], [0, 1]])) < 0.2


def test_radial_velocity_speeds_up_vx() -> None:
    """With the range rate measured, vx (the line-of-sight velocity here) is known within
    a few cycles; from range differences alone it takes many more."""
    t1, e1, _ = _simulate(11, True)
    t0, e0, _ = _simulate(11, False)
    rms_vr = np.sqrt(np.mean((e1[:, :, 2] - t1[:, :, 2]) ** 2, axis=1))
    rms_no = np.sqrt(np.mean((e0[:, :, 2] - t0[:, :, 2]) ** 2, axis=1))
    assert rms_vr[2] < 0.3  # ~ radial_velocity_std after 3 cycles
    assert rms_no[2] > 3 * rms_vr[2]
    # without it, vx needs > 10 cycles to reach what 3 cycles give with it
    assert np.all(rms_no[:10] > rms_vr[2])


def _spd(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    a = rng.standard_normal((n, k, k))
    return a @ np.swapaxes(a, 1, 2) + 0.1 * np.eye(k)


def test_inverse_sym3_is_the_inverse() -> None:
    rng = np.random.default_rng(3)
    s = _spd(rng, 500, 3) * rng.uniform(1e-4, 1e4, size=(500, 1, 1))  # scales as S's (m, rad)
    inv = kalman.inverse_sym3(s)
    ref = np.linalg.inv(s)
    scale = np.abs(ref).max(axis=(1, 2), keepdims=True)
    assert np.abs(inv - ref).max(axis=(1, 2)).max() / scale.min() < 1e-10
    np.testing.assert_allclose(s @ inv, np.broadcast_to(np.eye(3), s.shape), atol=1e-9)


def test_stacked_prediction_equals_predict() -> None:
    rng = np.random.default_rng(4)
    x, p = rng.standard_normal((9, 4)) * 30, _spd(rng, 9, 4)
    s = kalman.stack(x, p)
    assert s.shape == (9, kalman.STACKED)
    xs, ps = kalman.unstack(s)
    assert np.array_equal(xs, x) and np.array_equal(ps, p)
    for dt in (DT, 0.3):
        xp, pp = kalman.predict(x, p, dt, ACCEL)
        xq, pq = kalman.unstack(kalman.predict_stacked(s, dt, ACCEL))
        np.testing.assert_allclose(xq, xp, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(pq, pp, rtol=1e-12, atol=1e-12)


def test_stacked_update_is_the_kalman_update() -> None:
    # against the textbook form x + K nu, P - K S K^T with K = P H^T S^-1
    rng = np.random.default_rng(5)
    x, p = rng.standard_normal((6, 4)) * 30, _spd(rng, 6, 4)
    nu, pht, s_inv = rng.standard_normal((6, 3)), rng.standard_normal((6, 4, 3)), _spd(rng, 6, 3)
    xs, ps = kalman.unstack(kalman.update_stacked(kalman.stack(x, p), nu, pht, s_inv))
    k = pht @ s_inv
    s = np.linalg.inv(s_inv)
    np.testing.assert_allclose(xs, x + np.einsum("nij,nj->ni", k, nu), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ps, p - k @ s @ np.swapaxes(k, 1, 2), rtol=1e-9, atol=1e-9)
    assert np.array_equal(ps, np.swapaxes(ps, 1, 2))
    xu, pu = kalman.update_pairs(x, p, nu, pht, s_inv)
    assert np.array_equal(xu, xs) and np.array_equal(pu, ps)
