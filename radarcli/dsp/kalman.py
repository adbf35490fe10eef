"""Extended Kalman filter for a constant-velocity target seen in range, azimuth and range rate.

Pure functions on batches of tracks; the tracker stage (:mod:`radarcli.tracker`)
builds on them.

Conventions (one array contract):

- State ``x``: ``(T, 4)`` float64 ``[x, y, vx, vy]`` in m and m/s, radar frame
  (x forward, y left, ROS REP 103); covariance ``P``: ``(T, 4, 4)``.
- Measurement ``z``: ``(D, 3)`` float64 ``[range_m, azimuth_rad, radial_velocity_mps]``;
  azimuth is in **radians** here (positive to the left, ``atan2(y, x)``), the
  radial velocity is the range rate ``(x vx + y vy) / r`` (> 0 receding) and
  may be NaN (unknown): such a measurement updates range and azimuth only.
- Measurement noise ``R``: ``(3,)`` standard deviations ``[m, rad, m/s]``
  (independent components).

Motion: constant velocity with piecewise-constant white acceleration, i.e. an
acceleration ``a ~ N(0, accel_std^2)`` per axis held over each step ``dt``:
``Q = accel_std^2 [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]`` per axis
(Bar-Shalom, Li, Kirubarajan 2001, section 6.3.2).

A missing radial velocity is handled exactly, not by a large variance: its row
of ``H`` and its innovation are zero and its variance 1, so ``S`` is block
diagonal, the gain's third column is zero and ``nu^T S^-1 nu`` is the 2-D
Mahalanobis distance of range and azimuth.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


def wrap_angle(a: F64) -> F64:
    """Angle(s) in radians wrapped to ``[-pi, pi)``."""
    out: F64 = (np.asarray(a, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi
    return out


def cv_transition(dt: float) -> F64:
    """(4, 4) constant-velocity transition ``F`` over ``dt`` seconds."""
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt
    return f


def cv_process_noise(dt: float, accel_std_mps2: float) -> F64:
    """(4, 4) process noise ``Q`` of a white acceleration held over each step (m, m/s)."""
    q = accel_std_mps2**2
    a, b, c = q * dt**4 / 4.0, q * dt**3 / 2.0, q * dt**2
    return np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]], dtype=np.float64)


@functools.lru_cache(maxsize=64)
def _motion(dt: float, accel_std_mps2: float) -> tuple[F64, F64, F64]:
    """``F``, ``F^T`` and ``Q`` of one step (cached: ``dt`` is the cycle period, the same
    nearly every cycle)."""
    f, q = cv_transition(dt), cv_process_noise(dt, accel_std_mps2)
    f.flags.writeable = q.flags.writeable = False
    return f, f.T, q


def predict(x: F64, P: F64, dt: float, accel_std_mps2: float) -> tuple[F64, F64]:
    """States ``(T, 4)`` and covariances ``(T, 4, 4)`` ``dt`` seconds later."""
    f, ft, q = _motion(float(dt), float(accel_std_mps2))
    xp: F64 = x @ ft
    pp: F64 = f @ P @ ft + q
    return xp, pp


def measure(x: F64) -> tuple[F64, F64]:
    """Predicted measurement ``h(x)`` ``(T, 3)`` and its Jacobian ``H`` ``(T, 3, 4)``.

    ``h = [r, atan2(y, x), (x vx + y vy) / r]``. At ``r = 0`` the Jacobian is
    undefined; ``r`` is floored at 1 mm.
    """
    px, py, vx, vy = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    r = np.maximum(np.hypot(px, py), 1e-3)
    ux, uy = px / r, py / r
    vr = ux * vx + uy * vy
    z = np.empty((x.shape[0], 3))
    z[:, 0], z[:, 1], z[:, 2] = r, np.arctan2(py, px), vr
    h = np.zeros((x.shape[0], 3, 4))
    h[:, 0, 0], h[:, 0, 1] = ux, uy
    h[:, 1, 0], h[:, 1, 1] = -uy / r, ux / r
    h[:, 2, 0], h[:, 2, 1] = (vx - vr * ux) / r, (vy - vr * uy) / r
    h[:, 2, 2], h[:, 2, 3] = ux, uy
    return z, h


def polar(x: F64) -> tuple[F64, F64, F64]:
    """Range (m), azimuth (rad) and radial velocity (m/s, > 0 receding) of states ``(T, 4)``."""
    px, py = x[:, 0], x[:, 1]
    r = np.hypot(px, py)
    vr = (px * x[:, 2] + py * x[:, 3]) / np.maximum(r, 1e-3)
    return r, np.arctan2(py, px), vr


def innovation_covariance(P: F64, H: F64, noise_std: F64) -> F64:
    """``S = H P H^T + R``, ``(T, 3, 3)``; ``noise_std``: (3,) standard deviations."""
    s: F64 = H @ P @ np.swapaxes(H, -1, -2)
    return s + np.diag(np.asarray(noise_std, dtype=np.float64) ** 2)


def innovations(z: F64, z_pred: F64) -> F64:
    """``(T, D, 3)`` innovations ``z_d - h_t``, azimuth wrapped, NaN radial velocity as 0."""
    nu = z[None, :, :] - z_pred[:, None, :]
    nu[..., 1] = wrap_angle(nu[..., 1])
    vr = nu[..., 2]
    vr[np.isnan(vr)] = 0.0
    return nu


def gate_distances(z: F64, z_pred: F64, S: F64, S_inv: F64 | None = None) -> F64:
    """``(T, D)`` squared Mahalanobis distances of measurements ``z`` (D, 3) to tracks.

    Measurements with a NaN radial velocity use the range-azimuth block of
    ``S`` (2 degrees of freedom, its inverse in closed form), the others all
    three components. ``S_inv``: ``inv(S)`` when already computed.
    """
    nu = innovations(z, z_pred)
    s_inv = np.linalg.inv(S) if S_inv is None else S_inv
    d3 = np.einsum("tdi,tij,tdj->td", nu, s_inv, nu)
    has_vr = np.isfinite(z[:, 2])
    if has_vr.all():
        return np.asarray(d3, dtype=np.float64)
    a, b, c = S[:, 0, 0, None], S[:, 0, 1, None], S[:, 1, 1, None]
    n0, n1 = nu[..., 0], nu[..., 1]
    d2 = (c * n0 * n0 - 2.0 * b * n0 * n1 + a * n1 * n1) / (a * c - b * b)
    return np.asarray(np.where(has_vr[None, :], d3, d2), dtype=np.float64)


def update(
    x: F64,
    P: F64,
    z: F64,
    z_pred: F64,
    H: F64,
    noise_std: F64,
    S: F64 | None = None,
    S_inv: F64 | None = None,
) -> tuple[F64, F64]:
    """EKF update of ``n`` track-measurement pairs.

    ``x`` (n, 4), ``P`` (n, 4, 4), ``z`` (n, 3) (radial velocity may be NaN),
    ``z_pred`` (n, 3) and ``H`` (n, 3, 4) at the predicted state,
    ``noise_std`` (3,); ``S`` (n, 3, 3): :func:`innovation_covariance` of
    these tracks when already computed (it is recomputed for pairs without
    radial velocity), ``S_inv`` its inverse, likewise. Returns the updated ``x`` and ``P``
    (``P - K S K^T``, symmetrised; the gain is the optimal one).
    """
    has_vr = np.isfinite(z[:, 2])
    nu = z - z_pred
    nu[:, 1] = wrap_angle(nu[:, 1])
    pht = P @ np.swapaxes(H, -1, -2)
    if not has_vr.all():
        miss = ~has_vr
        pht[miss, :, 2] = 0.0
        nu[miss, 2] = 0.0
        S = innovation_covariance(P, H, noise_std) if S is None else S.copy()
        S[miss, 2, :] = 0.0
        S[miss, :, 2] = 0.0
        S[miss, 2, 2] = 1.0
        S_inv = None
    elif S is None:
        S = innovation_covariance(P, H, noise_std)
    k = pht @ (np.linalg.inv(S) if S_inv is None else S_inv)  # (n, 4, 3)
    xn: F64 = x + (k @ nu[:, :, None])[:, :, 0]
    pn: F64 = P - k @ np.swapaxes(pht, -1, -2)
    pn = 0.5 * (pn + np.swapaxes(pn, -1, -2))
    return xn, pn


def initial_state(z: F64, noise_std: F64, velocity_std_mps: float) -> tuple[F64, F64]:
    """States ``(D, 4)`` and covariances ``(D, 4, 4)`` from single measurements ``(D, 3)``.

    Position: the measured range and azimuth, covariance ``J R J^T`` (``J`` the
    Jacobian of polar to Cartesian). Velocity: along the line of sight the
    measured radial velocity (variance ``sigma_vr^2``), across it 0 with
    standard deviation ``velocity_std_mps``; with a NaN radial velocity 0 with
    ``velocity_std_mps`` in both directions.
    """
    rng, az, vr = z[:, 0], z[:, 1], z[:, 2]
    c, s = np.cos(az), np.sin(az)
    sr, sa, sv = (float(v) for v in noise_std)
    has_vr = np.isfinite(vr)
    n = z.shape[0]
    x = np.empty((n, 4))
    x[:, 0], x[:, 1] = rng * c, rng * s
    v = np.where(has_vr, vr, 0.0)
    x[:, 2], x[:, 3] = v * c, v * s
    # A diagonal (radial, tangential) covariance diag(u, w) rotated to (x, y) by the
    # azimuth: [[c^2 u + s^2 w, c s (u - w)], [c s (u - w), s^2 u + c^2 w]].
    p = np.zeros((n, 4, 4))
    cc, ss, cs = c * c, s * s, c * s
    for lo, u, w in (
        (0, np.full(n, sr * sr), (rng * sa) ** 2),
        (2, np.where(has_vr, sv * sv, velocity_std_mps**2), np.full(n, velocity_std_mps**2)),
    ):
        p[:, lo, lo] = cc * u + ss * w
        p[:, lo + 1, lo + 1] = ss * u + cc * w
        p[:, lo, lo + 1] = p[:, lo + 1, lo] = cs * (u - w)
    return x, p
