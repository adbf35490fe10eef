"""Number of arriving waves from covariance eigenvalues: MDL and AIC (Wax & Kailath 1985)."""

from __future__ import annotations

from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp._validate import as_array
from radarcli.errors import DspError

OrderRule = Literal["mdl", "aic"]


def estimate_num_sources(
    eigenvalues: Any, snapshots_effective: Any, rule: OrderRule = "mdl"
) -> NDArray[np.int64]:
    """Estimate the number of waves L in every bin.

    For each candidate ``k = 0..K-1`` the criterion compares the geometric and
    arithmetic means of the ``K - k`` smallest eigenvalues,

        MDL(k) = -N_eff (K-k) log(g_k / a_k) + k (2K - k) log(N_eff) / 2
        AIC(k) = -2 N_eff (K-k) log(g_k / a_k) + 2 k (2K - k)

    and returns the minimiser, so ``0 <= L <= K-1``. Eigenvalues below
    ``K * eps * max`` (rank-deficient covariances) are raised to that floor.

    Parameters
    ----------
    eigenvalues : array_like, shape (bins, K) or (K,)
        Covariance eigenvalues of each bin, any order, real.
    snapshots_effective : float or array_like, shape (bins,)
        Effective number of snapshots N_eff > 0 (see :func:`effective_snapshots`),
        one for all bins or one per bin.
    rule : {"mdl", "aic"}

    Returns
    -------
    num_sources : ndarray, shape (bins,) or (), int64
    """
    if rule not in get_args(OrderRule):
        raise DspError(f"rule = {rule!r}: must be one of {get_args(OrderRule)}")
    ev = as_array("eigenvalues", eigenvalues, ndim=(1, 2))
    if np.iscomplexobj(ev):
        raise DspError(f"eigenvalues: expected real values, got dtype {ev.dtype}")
    n_eff = _check_snapshots(snapshots_effective, 1 if ev.ndim == 1 else ev.shape[0])
    scalar = ev.ndim == 1
    lam = np.sort(np.atleast_2d(ev).astype(np.float64), axis=1)[:, ::-1]
    K = lam.shape[1]
    if K < 2:
        raise DspError(f"eigenvalues: K = {K}, need K >= 2")
    top = np.maximum(lam[:, :1], np.finfo(np.float64).tiny)
    lam = np.maximum(lam, K * np.finfo(np.float64).eps * top)
    # suffix sums over the K-k smallest eigenvalues, k = 0..K-1
    log_suffix = np.cumsum(np.log(lam)[:, ::-1], axis=1)[:, ::-1]
    lin_suffix = np.cumsum(lam[:, ::-1], axis=1)[:, ::-1]
    L = _minimise(log_suffix, lin_suffix, K, n_eff, rule)
    return L[0] if scalar else L


def estimate_num_sources_partial(
    top_values: Any,
    trace: Any,
    logdet: Any,
    num_channels: int,
    snapshots_effective: Any,
    rule: OrderRule = "mdl",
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
    return _minimise(log_suffix, lin_suffix, K, n_eff, rule)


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
) -> NDArray[np.int64]:
    """argmin over candidates ``k = 0..C-1`` of MDL/AIC given the noise-tail sums.

    ``n_eff``: a float, or a (bins, 1) column of per-bin values.
    """
    k = np.arange(log_suffix.shape[1])
    m = K - k
    log_ratio = np.minimum(log_suffix / m - np.log(lin_suffix / m), 0.0)  # log(g/a) <= 0
    if rule == "mdl":
        crit = -n_eff * m * log_ratio + 0.5 * k * (2 * K - k) * np.log(n_eff)
    else:
        crit = -2.0 * n_eff * m * log_ratio + 2.0 * k * (2 * K - k)
    return np.argmin(crit, axis=1).astype(np.int64)
