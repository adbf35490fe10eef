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
from typing import NamedTuple

import numpy as np
import scipy.special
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


#: Columns of a stacked track: the state ``[x, y, vx, vy]``, then its covariance row-major.
STACKED = 20


def stack(x: F64, P: F64) -> F64:
    """``(T, 20)``: states ``(T, 4)`` and covariances ``(T, 4, 4)`` side by side."""
    return np.concatenate([x.reshape(-1, 4), P.reshape(-1, 16)], axis=1)


def unstack(s: F64) -> tuple[F64, F64]:
    """Views of the states ``(T, 4)`` and covariances ``(T, 4, 4)`` of stacked tracks."""
    return s[:, :4], s[:, 4:].reshape(-1, 4, 4)


@functools.lru_cache(maxsize=64)
def _stacked_motion(dt: float, accel_std_mps2: float) -> tuple[F64, F64]:
    """``M`` (20, 20) and ``c`` (20,) with ``s M + c`` the stacked tracks ``dt`` later."""
    f, ft, q = _motion(dt, accel_std_mps2)
    m = np.zeros((STACKED, STACKED))
    m[:4, :4] = ft
    m[4:, 4:] = np.kron(f, f).T  # row-major vec(F P F^T) = (F kron F) vec(P)
    c = np.zeros(STACKED)
    c[4:] = q.ravel()
    m.flags.writeable = c.flags.writeable = False
    return m, c


def predict_stacked(s: F64, dt: float, accel_std_mps2: float) -> F64:
    """Stacked tracks ``(T, 20)`` (:func:`stack`) ``dt`` seconds later, as :func:`predict`.

    One matrix product for every state and covariance: per track the 4 + 16
    numbers go through one fixed (20, 20) map, ``x F^T`` and ``F P F^T + Q`` (the
    Kronecker form of the covariance's congruence), where :func:`predict` takes
    three batched products of 4 x 4 matrices. It is the same arithmetic up to the
    order of the additions (rounding: last bits).
    """
    m, c = _stacked_motion(float(dt), float(accel_std_mps2))
    out: F64 = s @ m
    out += c
    return out


_ONES2 = np.ones(2)
_PERP = np.array([-1.0, 1.0])


def measure(x: F64) -> tuple[F64, F64]:
    """Predicted measurement ``h(x)`` ``(T, 3)`` and its Jacobian ``H`` ``(T, 3, 4)``.

    ``h = [r, atan2(y, x), (x vx + y vy) / r]``. At ``r = 0`` the Jacobian is
    undefined; ``r`` is floored at 1 mm.
    """
    p, v = x[:, :2], x[:, 2:]
    z = np.empty((x.shape[0], 3))
    r = np.hypot(p[:, 0], p[:, 1], out=z[:, 0])
    np.maximum(r, 1e-3, out=r)
    rc = r[:, None]
    np.arctan2(p[:, 1], p[:, 0], out=z[:, 1])
    u = p / rc  # line-of-sight unit vector (ux, uy)
    vr = np.matmul(u * v, _ONES2, out=z[:, 2])
    h = np.zeros((x.shape[0], 3, 4))
    h[:, 0, :2] = h[:, 2, 2:] = u
    np.multiply(u[:, ::-1], _PERP / rc, out=h[:, 1, :2])  # (-uy, ux) / r
    np.divide(v - vr[:, None] * u, rc, out=h[:, 2, :2])
    return z, h


def polar(x: F64) -> tuple[F64, F64, F64]:
    """Range (m), azimuth (rad) and radial velocity (m/s, > 0 receding) of states ``(T, 4)``."""
    px, py = x[:, 0], x[:, 1]
    r = np.hypot(px, py)
    vr = (px * x[:, 2] + py * x[:, 3]) / np.maximum(r, 1e-3)
    return r, np.arctan2(py, px), vr


def innovation_covariance(P: F64, H: F64, noise_std: F64) -> F64:
    """``S = H P H^T + R``, ``(T, 3, 3)``; ``noise_std``: (3,) standard deviations."""
    s: F64 = H @ P @ H.transpose(0, 2, 1)
    return s + np.diag(np.asarray(noise_std, dtype=np.float64) ** 2)


def innovations(z: F64, z_pred: F64, has_vr: NDArray[np.bool_] | None = None) -> F64:
    """``(T, D, 3)`` innovations ``z_d - h_t``, azimuth wrapped, NaN radial velocity as 0
    (``has_vr`` (D,): ``isfinite(z[:, 2])`` when already known). A view of
    :func:`_innovations_by_component`."""
    return np.swapaxes(_innovations_by_component(z, z_pred, has_vr), 1, 2)


def _innovations_by_component(z: F64, z_pred: F64, has_vr: NDArray[np.bool_] | None = None) -> F64:
    """``(T, 3, D)``: the innovations of :func:`innovations`, component before measurement.

    This layout makes every step a loop over the D measurements (the other,
    ``(T, D, 3)``, loops over 3 components T x D times, which costs NumPy more
    than the arithmetic: the tracker calls this every cycle).
    """
    nu = z.T[None, :, :] - z_pred[:, :, None]
    az = nu[:, 1]  # wrapped in place, as wrap_angle
    az += np.pi
    np.remainder(az, 2.0 * np.pi, out=az)
    az -= np.pi
    if has_vr is None:
        has_vr = np.isfinite(z[:, 2])
    if np.count_nonzero(has_vr) < has_vr.size:
        nu[:, 2, ~has_vr] = 0.0
    return nu


def gate_threshold(probability: float, dof: int) -> float:
    """The squared Mahalanobis distance that a measurement with ``dof`` components falls
    within with ``probability``: the chi-square quantile, ``scipy.stats.chi2.ppf``'s float,
    from ``scipy.special`` (``scipy.stats`` takes 0.25 s to import, for every ``process``)."""
    return float(2.0 * scipy.special.gammaincinv(dof / 2, probability))


class Gating(NamedTuple):
    """What :func:`gate` found for tracks ``(T,)`` and measurements ``(D,)``.

    ``d2`` (T, D): squared Mahalanobis distances (2 degrees of freedom for a
    measurement without radial velocity, else 3); ``nu`` (T, 3, D): the
    innovations (:func:`innovations`, component before measurement: see
    :meth:`pair_innovations`); ``pht`` (T, 4, 3): ``P H^T``;
    ``s_inv`` (T, 3, 3): ``S^-1``; ``s_inv_2d`` (T, 3, 3): the inverse of the
    range-azimuth block of ``S``, zero-padded (None when every measurement has
    a radial velocity); ``has_vr`` (D,): which measurements have one.
    """

    d2: F64
    nu: F64
    pht: F64
    s_inv: F64
    s_inv_2d: F64 | None
    has_vr: NDArray[np.bool_]

    def pair_innovations(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> F64:
        """``(n, 3)``: the innovation of each track-measurement pair."""
        nu: F64 = self.nu[rows, :, cols]
        return nu

    def pair_inverse(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> F64:
        """``(n, 3, 3)``: the inverse that applies to each track-measurement pair."""
        s = self.s_inv.take(rows, axis=0)
        if self.s_inv_2d is None:
            return s
        return np.where(self.has_vr[cols][:, None, None], s, self.s_inv_2d[rows])


#: Entries of a symmetric 3 x 3 matrix (flat, row-major) whose products give its cofactors:
#: cofactor k is ``s[_CO[0, k]] s[_CO[1, k]] - s[_CO[2, k]] s[_CO[3, k]]``.
_CO = np.array(
    [
        [4, 2, 1, 5, 0, 2, 3, 1, 0],
        [8, 7, 5, 6, 8, 3, 7, 6, 4],
        [5, 1, 2, 3, 2, 0, 4, 0, 1],
        [7, 8, 4, 8, 6, 5, 6, 7, 3],
    ],
    dtype=np.intp,
)
_CO_FLAT = _CO.ravel()
_ONES3 = np.ones(3)


def inverse_sym3(S: F64) -> F64:
    """``(T, 3, 3)`` inverses of symmetric positive definite ``S`` ``(T, 3, 3)``.

    The adjugate over the determinant, in closed form: a few whole-array
    products for all ``T`` matrices at once, where ``numpy.linalg.inv`` spends
    most of its time per call (about 20 us) on the LAPACK set-up of matrices
    this small. For the well-conditioned innovation covariances of the tracker
    (condition numbers below 1e8) the result agrees with LAPACK's to a few
    units in the last place.
    """
    s = S.reshape(-1, 9)
    f = s.take(_CO_FLAT, axis=1).reshape(-1, 4, 9)  # the four factors of each cofactor
    adj = f[:, 0] * f[:, 1]
    adj -= f[:, 2] * f[:, 3]
    det = (s[:, :3] * adj[:, ::3]) @ _ONES3  # first row of S times first column of adj
    adj /= det[:, None]
    out: F64 = adj.reshape(-1, 3, 3)
    return out


def _inverse_2d(S: F64) -> F64:
    """``(T, 3, 3)``: the inverse of the range-azimuth block of ``S`` in closed form, zero-padded.

    Used for a measurement without radial velocity: its innovation's third
    component is 0, and with this inverse so is the third column of the gain.
    """
    a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    det = a * c - b * b
    out = np.zeros_like(S)
    out[:, 0, 0], out[:, 1, 1] = c / det, a / det
    out[:, 0, 1] = out[:, 1, 0] = -b / det
    return out


def _distances(nu: F64, s_inv: F64, s_inv_2d: F64 | None, has_vr: NDArray[np.bool_]) -> F64:
    """``(T, D)`` ``nu^T S^-1 nu`` of innovations ``(T, 3, D)`` with each measurement's
    inverse (see :class:`Gating`)."""
    w = s_inv @ nu  # (T, 3, D)
    w *= nu
    d3: F64 = _ONES3 @ w  # the sum over the components (a reduction costs twice this)
    if s_inv_2d is None:
        return d3
    w2 = s_inv_2d @ nu
    w2 *= nu
    return np.asarray(np.where(has_vr[None, :], d3, _ONES3 @ w2), dtype=np.float64)


def gate(
    z: F64,
    z_pred: F64,
    P: F64,
    H: F64,
    noise_std: F64,
    has_vr: NDArray[np.bool_] | None = None,
    noise_cov: F64 | None = None,
) -> Gating:
    """Distances, innovations and the terms of the update for every track and measurement.

    ``z`` (D, 3), ``z_pred`` (T, 3) and ``H`` (T, 3, 4) at the predicted ``P``
    (T, 4, 4); ``noise_std`` (3,); ``has_vr`` (D,): ``isfinite(z[:, 2])`` when
    already known; ``noise_cov`` (3, 3): ``R = diag(noise_std^2)`` when already
    made. ``S = H P H^T + R`` once (inverted in closed form,
    :func:`inverse_sym3`), and ``P H^T`` is the transpose of its first product
    (``P`` is symmetric).
    """
    hp = H @ P
    S = hp @ H.transpose(0, 2, 1)
    S += np.diag(np.asarray(noise_std, dtype=np.float64) ** 2) if noise_cov is None else noise_cov
    s_inv = inverse_sym3(S)
    has_vr = np.isfinite(z[:, 2]) if has_vr is None else has_vr
    s_inv_2d = None if np.count_nonzero(has_vr) == has_vr.size else _inverse_2d(S)
    nu = _innovations_by_component(z, z_pred, has_vr)
    d2 = _distances(nu, s_inv, s_inv_2d, has_vr)
    return Gating(d2, nu, hp.transpose(0, 2, 1), s_inv, s_inv_2d, has_vr)


def gate_distances(z: F64, z_pred: F64, S: F64, S_inv: F64 | None = None) -> F64:
    """``(T, D)`` squared Mahalanobis distances of measurements ``z`` (D, 3) to tracks.

    Measurements with a NaN radial velocity use the range-azimuth block of
    ``S`` (2 degrees of freedom, its inverse in closed form), the others all
    three components. ``S_inv``: ``inv(S)`` when already computed.
    """
    has_vr = np.isfinite(z[:, 2])
    s_inv: F64 = np.asarray(np.linalg.inv(S) if S_inv is None else S_inv, dtype=np.float64)
    s_inv_2d = None if has_vr.all() else _inverse_2d(S)
    return _distances(_innovations_by_component(z, z_pred, has_vr), s_inv, s_inv_2d, has_vr)


def update_pairs(x: F64, P: F64, nu: F64, pht: F64, s_inv: F64) -> tuple[F64, F64]:
    """EKF update of ``n`` track-measurement pairs from their innovations.

    ``x`` (n, 4), ``P`` (n, 4, 4), ``nu`` (n, 3) innovations (unknown radial
    velocity 0), ``pht`` (n, 4, 3) ``P H^T``, ``s_inv`` (n, 3, 3) the inverse
    that applies (:meth:`Gating.pair_inverse`). Returns the updated ``x`` and
    ``P`` (``P - K S K^T`` with the optimal gain ``K = P H^T S^-1``, symmetrised).
    """
    return unstack(update_stacked(stack(x, P), nu, pht, s_inv))


def update_stacked(s: F64, nu: F64, pht: F64, s_inv: F64) -> F64:
    """:func:`update_pairs` of stacked tracks ``(n, 20)`` (:func:`stack`), written into
    one new stacked array (the tracker's form: no stacking per cycle)."""
    x, P = unstack(s)
    k = pht @ s_inv  # (n, 4, 3)
    out = np.empty_like(s)
    xo, po = unstack(out)
    np.add(x, (k @ nu[:, :, None])[:, :, 0], out=xo)
    pn = P - k @ pht.transpose(0, 2, 1)
    np.add(pn, pn.transpose(0, 2, 1), out=po)
    po *= 0.5
    return out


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
    these tracks when already computed, ``S_inv`` its inverse, likewise.
    Returns the updated ``x`` and ``P`` (see :func:`update_pairs`).
    """
    has_vr = np.isfinite(z[:, 2])
    nu = z - z_pred
    nu[:, 1] = wrap_angle(nu[:, 1])
    nu[~has_vr, 2] = 0.0
    S = innovation_covariance(P, H, noise_std) if S is None else S
    s_inv: F64 = np.asarray(np.linalg.inv(S) if S_inv is None else S_inv, dtype=np.float64)
    if not has_vr.all():
        s_inv = np.where(has_vr[:, None, None], s_inv, _inverse_2d(S))
    return update_pairs(x, P, nu, P @ H.transpose(0, 2, 1), s_inv)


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
    sr, sa, sv = np.asarray(noise_std, dtype=np.float64).tolist()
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
    vel_var = velocity_std_mps**2
    for lo, u, w in (
        (0, sr * sr, (rng * sa) ** 2),
        (2, np.where(has_vr, sv * sv, vel_var), vel_var),
    ):
        p[:, lo, lo] = cc * u + ss * w
        p[:, lo + 1, lo + 1] = ss * u + cc * w
        p[:, lo, lo + 1] = p[:, lo + 1, lo] = cs * (u - w)
    return x, p
