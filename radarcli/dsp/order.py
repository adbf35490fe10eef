"""Number of arriving waves from covariance eigenvalues: MDL and AIC (Wax & Kailath 1985).

Rank-aware (only the eigenvalues the snapshots support), in the complex or the real
(unitary) form, with an optional floor for array model errors (coloured noise).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, get_args

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp._validate import as_array
from radarcli.errors import DspError
from radarcli.options import OrderRule


def estimate_num_sources(
    eigenvalues: Any,
    snapshots_effective: Any,
    rule: OrderRule = "mdl",
    *,
    real: bool = False,
    model_error_db: float | None = None,
) -> NDArray[np.int64]:
    """Estimate the number of waves L in every bin.

    With ``n >= K`` effective snapshots, for each candidate ``k = 0..K-1`` the
    criterion compares the geometric and arithmetic means ``g_k``, ``a_k`` of
    the ``m = K - k`` smallest eigenvalues,

        complex data:  MDL(k) = -n m log(g_k / a_k) + nu(k) log(n) / 2,
                       AIC(k) = -2 n m log(g_k / a_k) + 2 nu(k),  nu = k (2K - k)
        real data:     a real Gaussian's likelihood has half the weight (n / 2
                       instead of n) and nu = k (2K - k + 1) / 2 free parameters

    (Wax & Kailath 1985; the real form for ``Re{Q^H R Q}``, a real Wishart
    matrix of ``2N`` degrees of freedom for N complex snapshots: with the
    complex form AIC over-counts there) and returns the minimiser.

    Rank-aware: ``n < K`` snapshots support only ``p = floor(n)`` eigenvalues
    (the others are zero, or for a time average early in its warm-up the
    small weight of the first cycle), where MDL and AIC, built for ``n >> K``,
    count the spread of the noise eigenvalues as waves (``L = K - 1``). There
    the rule is the sample-eigenvalue estimator of Nadakuditi & Edelman (IEEE
    Trans. SP 56(7), 2008), made for few snapshots from the moments of the
    Marchenko-Pastur law,

        t_k = K [(K - k) S2_k / S1_k^2 - (1 + K / n)] - (2 / beta - 1) K / n,
        L = argmin_{k < p} beta / 4 (n / K)^2 t_k^2 + 2 (k + 1),

    ``S1_k``, ``S2_k`` the sums of the ``K - k`` smallest eigenvalues and of
    their squares, ``beta`` = 2 (complex) or 1 (real).

    Coloured noise: with ``model_error_db`` a wave's eigenvalue must also exceed
    ``10^(model_error_db / 10)`` times the sum of the larger ones. Array model
    errors (calibration, coupling) leak about that fraction of every wave's
    power into the other eigenvalues, noise that grows with the signal and
    that MDL with many snapshots counts as waves.

    Parameters
    ----------
    eigenvalues : array_like, shape (bins, K) or (K,)
        Covariance eigenvalues of each bin, any order, real.
    snapshots_effective : float or array_like, shape (bins,)
        Effective number of snapshots n > 0 (see :func:`effective_snapshots`):
        complex snapshots, or for ``real`` the real ones (2N for the unitary
        covariance of N); one for all bins or one per bin.
    rule : {"mdl", "aic"}
    real : bool
        The eigenvalues are of a real covariance (the unitary domain).
    model_error_db : float, optional
        Relative power of the array model error (dB, e.g. -10); None: no floor.

    Returns
    -------
    num_sources : ndarray, shape (bins,) or (), int64
        ``0 <= L <= min(K, floor(n)) - 1``.
    """
    ev, n_eff = _checked_inputs(eigenvalues, snapshots_effective, rule, model_error_db)
    scalar = ev.ndim == 1
    lam = np.sort(np.atleast_2d(ev).astype(np.float64), axis=1)
    if lam.shape[1] < 2:
        raise DspError(f"eigenvalues: K = {lam.shape[1]}, need K >= 2")
    L = order_of_ascending(lam, n_eff, rule, real, model_error_db)
    return L[0] if scalar else L


def order_of_ascending(
    ascending: NDArray[np.float64],
    n_eff: float | NDArray[np.float64],
    rule: str,
    real: bool,
    model_error_db: float | None,
) -> NDArray[np.int64]:
    """:func:`estimate_num_sources` without the argument checks, for checked callers.

    ``ascending``: float64 eigenvalues ``(bins, K)``, K >= 2, increasing along
    each row (as :func:`numpy.linalg.eigh` returns them); ``n_eff``: a float, or
    a ``(bins, 1)`` column of values > 0; ``rule`` and ``model_error_db`` valid.
    """
    K = ascending.shape[1]
    top = np.maximum(ascending[:, -1:], np.finfo(np.float64).tiny)
    low = np.maximum(ascending, K * np.finfo(np.float64).eps * top)  # finite logarithms
    lam = low[:, ::-1]  # decreasing
    log_suffix = np.cumsum(np.log(low), axis=1)[:, ::-1]
    lin_suffix = np.cumsum(low, axis=1)[:, ::-1]
    L = _minimise(log_suffix, lin_suffix, K, n_eff, rule, real)
    L = _rank_aware(L, lam, n_eff, real)
    if model_error_db is not None:
        L = np.minimum(L, _model_error_cap(lam, model_error_db))
    return L


def _checked_inputs(
    eigenvalues: Any, snapshots_effective: Any, rule: str, model_error_db: float | None
) -> tuple[NDArray[Any], float | NDArray[np.float64]]:
    """The eigenvalue array (1-D or 2-D, real) and the checked snapshot count(s)."""
    if rule not in get_args(OrderRule):
        raise DspError(f"rule = {rule!r}: must be one of {get_args(OrderRule)}")
    ev = as_array("eigenvalues", eigenvalues, ndim=(1, 2))
    if np.iscomplexobj(ev):
        raise DspError(f"eigenvalues: expected real values, got dtype {ev.dtype}")
    if model_error_db is not None and not np.isfinite(model_error_db):
        raise DspError(f"model_error_db = {model_error_db!r}: must be finite (dB) or None")
    n_eff = _check_snapshots(snapshots_effective, 1 if ev.ndim == 1 else ev.shape[0])
    return ev, n_eff


def _rank_aware(
    L: NDArray[np.int64], lam: NDArray[np.float64], n_eff: float | NDArray[np.float64], real: bool
) -> NDArray[np.int64]:
    """``L`` with the bins of fewer than K snapshots estimated by :func:`_few_snapshots`."""
    B, K = lam.shape
    if isinstance(n_eff, float):
        if n_eff < K:
            L = _few_snapshots(lam, np.full((B, 1), n_eff), real)
    else:
        few = n_eff[:, 0] < K
        if np.any(few):
            L[few] = _few_snapshots(lam[few], n_eff[few], real)
    return L


def _model_error_cap(lam: NDArray[np.float64], model_error_db: float) -> NDArray[np.int64]:
    """Per bin, the first k >= 1 whose eigenvalue does not exceed the model-error leak of
    the larger ones (K if none): the most waves the coloured-noise floor allows."""
    B, K = lam.shape
    before = np.concatenate((np.zeros((B, 1)), np.cumsum(lam, axis=1)[:, :-1]), axis=1)
    leak = 10.0 ** (model_error_db / 10.0) * before  # (B, K): the waves larger than k
    fails = (lam <= leak) & (np.arange(K) >= 1)
    return np.where(fails.any(axis=1), np.argmax(fails, axis=1), K)


def _few_snapshots(
    lam: NDArray[np.float64], n: NDArray[np.float64], real: bool
) -> NDArray[np.int64]:
    """Nadakuditi & Edelman's L for ``n < K``: ``lam`` (bins, K) decreasing, ``n`` (bins, 1)."""
    K = lam.shape[1]
    beta = 1.0 if real else 2.0
    zeroed = np.where(np.arange(K) < np.floor(n + 1e-9), lam, 0.0)  # unsupported: 0
    s1 = np.cumsum(zeroed[:, ::-1], axis=1)[:, ::-1]
    s2 = np.cumsum((zeroed**2)[:, ::-1], axis=1)[:, ::-1]
    k = np.arange(K)[None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = K * ((K - k) * s2 / s1**2 - (1 + K / n)) - (2 / beta - 1) * K / n
    crit = beta / 4 * (n / K) ** 2 * t**2 + 2 * (k + 1)
    crit = np.where((k < np.floor(n + 1e-9)) & np.isfinite(crit), crit, np.inf)
    return np.argmin(crit, axis=1).astype(np.int64)


def estimate_num_sources_partial(
    top_values: Any,
    trace: Any,
    logdet: Any,
    num_channels: int,
    snapshots_effective: Any,
    rule: OrderRule = "mdl",
    *,
    real: bool = False,
) -> NDArray[np.int64]:
    """MDL/AIC from the r largest eigenvalues plus ``trace`` and ``log det`` (subspace tracking).

    The sums and log-products of the ``K - k`` smallest eigenvalues are
    ``trace - sum_{i<=k} lambda_i`` and ``logdet - sum_{i<=k} log lambda_i``, so
    candidates ``k = 0..r`` are exact without the full spectrum; the estimate is
    clamped to ``0..r``.

    Parameters
    ----------
    top_values : array_like, shape (bins, r)
        The r largest eigenvalues (or Rayleigh quotients), decreasing, > 0.
    trace : array_like, shape (bins,)
        ``trace(R)``.
    logdet : array_like, shape (bins,)
        ``log det(R)`` (finite: R positive definite).
    num_channels : int
        K (> r).
    snapshots_effective : float or array_like, shape (bins,)
    rule : {"mdl", "aic"}
    real : bool
        Real covariance (criterion for real data, see :func:`estimate_num_sources`).

    Notes
    -----
    Not rank-aware (all K eigenvalues are in ``trace`` and ``log det``).

    Returns
    -------
    num_sources : ndarray, shape (bins,), int64
    """
    if rule not in get_args(OrderRule):
        raise DspError(f"rule = {rule!r}: must be one of {get_args(OrderRule)}")
    top = as_array("top_values", top_values, ndim=2).astype(np.float64)
    tr = as_array("trace", trace, ndim=1).astype(np.float64)
    ld = as_array("logdet", logdet, ndim=1).astype(np.float64)
    n_eff = _check_snapshots(snapshots_effective, top.shape[0])
    B, r = top.shape
    K = int(num_channels)
    if not K > r or tr.shape != (B,) or ld.shape != (B,):
        raise DspError(
            f"top_values {top.shape}, trace {tr.shape}, logdet {ld.shape}: need (bins, r), "
            f"(bins,), (bins,) with r < num_channels = {num_channels}"
        )
    lam = np.maximum(top, np.finfo(np.float64).tiny)
    zero = np.zeros((B, 1))
    cum_lin = np.concatenate((zero, np.cumsum(lam, axis=1)), axis=1)  # (B, r+1)
    cum_log = np.concatenate((zero, np.cumsum(np.log(lam), axis=1)), axis=1)
    lin_suffix = np.maximum(tr[:, None] - cum_lin, np.finfo(np.float64).tiny)
    log_suffix = ld[:, None] - cum_log
    return _minimise(log_suffix, lin_suffix, K, n_eff, rule, real)


def _check_snapshots(snapshots_effective: Any, bins: int) -> float | NDArray[np.float64]:
    """N_eff as a float, or as a (bins, 1) column for per-bin values."""
    n = np.asarray(snapshots_effective, dtype=np.float64)
    if n.ndim == 0:
        n_eff = float(n)
        if not (n_eff > 0 and np.isfinite(n_eff)):
            raise DspError(f"snapshots_effective = {snapshots_effective!r}: must be finite and > 0")
        return n_eff
    if n.shape != (bins,):
        raise DspError(f"snapshots_effective: shape {n.shape} does not match {bins} bins")
    if not np.all((n > 0) & np.isfinite(n)):
        raise DspError("snapshots_effective: values must be finite and > 0")
    return n[:, None]


def _minimise(
    log_suffix: NDArray[np.float64],
    lin_suffix: NDArray[np.float64],
    K: int,
    n_eff: float | NDArray[np.float64],
    rule: str,
    real: bool,
) -> NDArray[np.int64]:
    """argmin over candidates ``k = 0..C-1`` of MDL/AIC given the noise-tail sums.

    ``n_eff``: a float, or a (bins, 1) column of per-bin values.
    """
    C = log_suffix.shape[1]
    m, params = _candidate_terms(C, K, real)
    log_ratio = np.minimum(log_suffix / m - np.log(lin_suffix / m), 0.0)  # log(g/a) <= 0
    if isinstance(n_eff, float):  # one count for all bins: the per-candidate terms cached
        weight, penalty = _scalar_terms(C, K, real, rule, n_eff)
        crit = weight * log_ratio
        if rule == "mdl":
            crit += penalty
        else:
            crit *= 2.0
            crit += penalty
        return np.argmin(crit, axis=1).astype(np.int64, copy=False)
    data = (-0.5 if real else -1.0) * n_eff * m * log_ratio
    if rule == "mdl":
        crit = data + 0.5 * params * np.log(n_eff)
    else:
        crit = 2.0 * data + 2.0 * params
    return np.argmin(crit, axis=1).astype(np.int64, copy=False)


@lru_cache(maxsize=256)
def _scalar_terms(
    C: int, K: int, real: bool, rule: str, n: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """For one snapshot count n: the data term's weight ``-n m`` (``-n m / 2`` real) and
    the penalty (``nu log(n) / 2`` MDL, ``2 nu`` AIC) of candidates ``k = 0..C-1``."""
    m, params = _candidate_terms(C, K, real)
    weight = (-0.5 if real else -1.0) * n * m
    penalty = 0.5 * params * np.log(n) if rule == "mdl" else 2.0 * params
    weight.setflags(write=False)
    penalty.setflags(write=False)
    return weight, penalty


@lru_cache(maxsize=64)
def _candidate_terms(C: int, K: int, real: bool) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``m = K - k`` (noise eigenvalues) and ``nu(k)`` (free parameters) of candidates
    ``k = 0..C-1``, float64 (see :func:`estimate_num_sources`)."""
    kf = np.arange(C, dtype=np.float64)
    m = K - kf
    params = 0.5 * kf * (2 * K - kf + 1) if real else kf * (2 * K - kf)
    m.setflags(write=False)
    params.setflags(write=False)
    return m, params
