"""Direction finding over every range bin at once: BF, Capon and MUSIC spectra, peaks.

A :class:`DoaPlan` is built once for a channel count, an azimuth grid, an
element spacing and a domain (complex element space, or the real unitary
domain of paper eq. 22), in the style of :class:`scipy.signal.CZT`, and then
applied to many covariance stacks ``(bins, K, K)``.

Every spectrum here is ``a^H C a`` for a per-bin Hermitian ``C`` (``R`` for
BF, ``R^-1`` for Capon, ``E_N E_N^H`` for MUSIC). With the phase reference at
the array centre ``a^H C a = t_0 + 2 Re sum_{m>0} t_m e^{j m mu}``, where
``t_m`` is the sum of the m-th subdiagonal of ``C`` (of ``Q C Q^H`` in the
unitary domain). The plan maps ``C`` to the ``2K - 1`` real coefficients by one
fixed linear map and evaluates all angles with one ``(bins, 2K-1) x (2K-1, A)``
product: O(K) per angle instead of O(K (K - L)). The same trigonometric
polynomial gives exact derivatives, so peaks are refined off the grid by a
guarded Newton iteration in ``mu`` (grid-free, no interpolation bias).
"""

from __future__ import annotations

from typing import Any, get_args

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp._rows import row_product
from radarcli.dsp._validate import (
    check_azimuth,
    check_channels,
    check_covariance,
    check_num_sources,
    check_spacing,
)
from radarcli.dsp.covariance import unitary_matrix
from radarcli.dsp.order import (
    OrderRule,
    _check_snapshots,
    estimate_num_sources,
    estimate_num_sources_partial,
    order_of_ascending,
)
from radarcli.dsp.peaks import refine_peaks, select_peaks
from radarcli.errors import DspError
from radarcli.options import SpectrumMethod as Method


def _coefficient_map(K: int, unitary: bool) -> NDArray[np.float64]:
    """Real matrix mapping a flattened ``C`` to ``[t_0, Re t_1.., Im t_1..]``.

    Complex domain: rows index ``C.view(float).reshape(bins, 2 K^2)``;
    unitary domain: rows index the real ``C.reshape(bins, K^2)``.
    """
    k, l = np.meshgrid(np.arange(K), np.arange(K), indexing="ij")
    diag = k - l  # subdiagonal index of element (k, l)
    if not unitary:
        M = np.zeros((2 * K * K, 2 * K - 1))
        for kk in range(K):
            for ll in range(K):
                m = diag[kk, ll]
                if m < 0:
                    continue
                M[2 * (kk * K + ll), m] = 1.0
                if m > 0:
                    M[2 * (kk * K + ll) + 1, K - 1 + m] = 1.0
        return M
    Q = unitary_matrix(K)
    H = np.zeros((K * K, K), dtype=np.complex128)
    for m in range(K):
        rows = np.arange(m, K)
        # t_m = sum_{k-l=m} sum_{p,q} Q[k,p] C[p,q] conj(Q[l,q])
        H[:, m] = np.einsum("kp,kq->pq", Q[rows], Q[rows - m].conj()).reshape(-1)
    return np.concatenate((H.real, H[:, 1:].imag), axis=1)


def _basis(mu: NDArray[np.float64], K: int) -> NDArray[np.float64]:
    """``(2K-1, A)`` rows ``1, 2 cos(m mu), -2 sin(m mu)`` for ``m = 1..K-1``."""
    m = np.arange(1, K)[:, None]
    return np.concatenate((np.ones((1, mu.size)), 2 * np.cos(m * mu), -2 * np.sin(m * mu)))


class DoaPlan:
    """Precomputed direction-finding plan for a ULA on a fixed azimuth grid.

    Parameters
    ----------
    num_channels : int
        K >= 2.
    azimuth_deg : array_like, shape (A,)
        Increasing azimuth grid in degrees within [-90, 90] (positive left), A >= 3.
    spacing_wavelengths : float
        Element spacing d / lambda (> 0).
    unitary : bool
        True: covariances are the real ``Re{Q^H R Q}``; False: complex element space.
    method : {"bf", "capon", "music"}
        Bartlett beamformer (power ``a^H R a / K^2``), Capon/MVDR
        (``1 / a^H (R + delta I)^-1 a``, loaded relative to the noise) or MUSIC (eq. 18,
        ``a^H a / a^H E_N E_N^H a``).
    sources : int or {"mdl", "aic"}
        Number of waves L (0..K-1), or the rule estimating it per bin
        (:func:`radarcli.dsp.estimate_num_sources`: rank-aware, in its real
        form for a unitary plan).
    snapshots_effective : float, optional
        Effective snapshots for the MDL/AIC rule (required for a rule).
    model_error_db : float, optional
        Array model error floor of the rule (dB, see ``estimate_num_sources``);
        None: none.
    capon_loading : float
        Capon diagonal loading relative to the noise (>= 0): the smallest
        eigenvalue the snapshots support (``min(K, floor(n))`` of them for
        ``n`` effective snapshots, else the numerically nonzero ones; about
        0.2 sigma^2 for N = 15, K = 8). The default 0.01 keeps Capon's
        resolution (a load of about the noise power, 1e-3 of the mean
        eigenvalue at 30 dB, cancelled it) and makes a rank-deficient
        covariance invertible.

    Notes
    -----
    Output precision follows the covariance: float32/complex64 in gives float32 out.
    """

    def __init__(
        self,
        num_channels: int,
        azimuth_deg: Any,
        spacing_wavelengths: float,
        *,
        unitary: bool,
        method: Method = "music",
        sources: int | OrderRule = "mdl",
        snapshots_effective: float | None = None,
        capon_loading: float = 0.01,
        model_error_db: float | None = None,
    ) -> None:
        K = check_channels("num_channels", num_channels)
        az = check_azimuth("azimuth_deg", azimuth_deg)
        if az.size < 3 or np.any(np.diff(az) <= 0):
            raise DspError(f"azimuth_deg: need >= 3 strictly increasing values, got {az.size}")
        d = check_spacing(spacing_wavelengths)
        if method not in get_args(Method):
            raise DspError(f"method = {method!r}: must be one of {get_args(Method)}")
        if isinstance(sources, str):
            if sources not in get_args(OrderRule):
                raise DspError(
                    f"sources = {sources!r}: must be an int or one of {get_args(OrderRule)}"
                )
            if snapshots_effective is None or not float(snapshots_effective) > 0:
                raise DspError(
                    f"snapshots_effective = {snapshots_effective!r}: must be > 0 "
                    f"for sources = {sources!r}"
                )
        elif isinstance(sources, bool) or not isinstance(sources, int | np.integer):
            raise DspError(f"sources = {sources!r}: must be an int in 0..{K - 1} or 'mdl'/'aic'")
        elif not 0 <= int(sources) <= K - 1:
            raise DspError(f"sources = {sources}: must be in 0..K-1 = {K - 1} (L >= K)")
        if not (float(capon_loading) >= 0):
            raise DspError(f"capon_loading = {capon_loading!r}: must be >= 0")
        if model_error_db is not None and not np.isfinite(model_error_db):
            raise DspError(f"model_error_db = {model_error_db!r}: must be finite (dB) or None")
        self.num_channels = K
        self.azimuth_deg = az
        self.spacing_wavelengths = d
        self.unitary = bool(unitary)
        self.method: Method = method
        self.sources: int | OrderRule = sources if isinstance(sources, str) else int(sources)
        self.snapshots_effective = (
            None if snapshots_effective is None else float(snapshots_effective)
        )
        self.capon_loading = float(capon_loading)
        self.model_error_db = None if model_error_db is None else float(model_error_db)
        self.mu_rad = 2 * np.pi * d * np.sin(np.deg2rad(az))
        self._cmap = _coefficient_map(K, self.unitary)
        self._basis = _basis(self.mu_rad, K)
        self._cache: dict[Any, tuple[NDArray[Any], NDArray[Any]]] = {}

    # ---- helpers -------------------------------------------------------
    @property
    def max_sources(self) -> int:
        """Largest L this plan can report: the fixed L, or K - 1 for a rule."""
        return self.sources if isinstance(self.sources, int) else self.num_channels - 1

    def _check(self, R: Any) -> NDArray[Any]:
        Rc = check_covariance("R", R)
        K = self.num_channels
        if Rc.shape[1] != K:
            raise DspError(f"R: shape {Rc.shape} does not match the plan's num_channels = {K}")
        if self.unitary and np.iscomplexobj(Rc):
            raise DspError(f"R: dtype {Rc.dtype} is complex but the plan is unitary (real domain)")
        if not self.unitary and not np.iscomplexobj(Rc):
            Rc = Rc.astype(np.complex64 if Rc.dtype == np.float32 else np.complex128)
        return Rc

    def _mats(self, dtype: Any) -> tuple[NDArray[Any], NDArray[Any]]:
        key = np.dtype(dtype)
        if key not in self._cache:
            self._cache[key] = (self._cmap.astype(key), self._basis.astype(key))
        return self._cache[key]

    def num_sources(
        self, eigenvalues: NDArray[Any], snapshots_effective: Any = None
    ) -> NDArray[np.int64]:
        """L per bin from eigenvalues ``(bins, K)`` (fixed L or the plan's rule).

        ``snapshots_effective`` (float or ``(bins,)``) overrides the plan's count
        for the rule, e.g. per cycle while a time average warms up.
        """
        if isinstance(self.sources, int):
            return np.full(eigenvalues.shape[0], self.sources, dtype=np.int64)
        n = self.snapshots_effective if snapshots_effective is None else snapshots_effective
        assert n is not None
        return estimate_num_sources(
            eigenvalues, n, self.sources, real=self.unitary, model_error_db=self.model_error_db
        )

    def _num_sources_ascending(
        self, w: NDArray[np.float64], snapshots_effective: Any
    ) -> NDArray[np.int64]:
        """:meth:`num_sources` of eigh's ascending float64 eigenvalues ``(bins, K)``: no
        sort, the plan's rule and snapshot count already checked (the same L)."""
        if isinstance(self.sources, int):
            return np.full(w.shape[0], self.sources, dtype=np.int64)
        if snapshots_effective is None:
            n: Any = self.snapshots_effective
        else:
            n = _check_snapshots(snapshots_effective, w.shape[0])
        return order_of_ascending(w, n, self.sources, self.unitary, self.model_error_db)

    def _override(self, num_sources: Any, bins: int) -> NDArray[np.int64] | None:
        if num_sources is None:
            return None
        return check_num_sources(num_sources, bins, self.num_channels)

    def quadratic_matrix(
        self,
        R: Any,
        num_sources: Any = None,
        subspace: Any = None,
        *,
        snapshots_effective: Any = None,
    ) -> tuple[NDArray[Any], NDArray[np.int64]]:
        """The per-bin ``C`` whose quadratic form is the spectrum, and L per bin.

        ``num_sources`` (int or ``(bins,)`` ints in 0..K-1) overrides the plan's L.
        ``subspace`` = ``(basis, values)`` from :func:`radarcli.dsp.track_subspace`
        replaces the eigendecomposition (MUSIC only; L is clamped to the tracked rank).
        ``snapshots_effective`` (float or ``(bins,)``) overrides the plan's count
        for the MDL/AIC rule.

        Returns
        -------
        C : ndarray, shape (bins, K, K), dtype of the (checked) ``R``
        num_sources : ndarray, shape (bins,), int64
        """
        C, L, _ = self._quadratic(self._check(R), num_sources, subspace, snapshots_effective)
        return C, L

    def _quadratic(
        self, Rc: NDArray[Any], num_sources: Any, subspace: Any, snapshots_effective: Any
    ) -> tuple[NDArray[Any], NDArray[np.int64], NDArray[Any] | None]:
        """``(C, L, eigenvalues)``: ascending eigenvalues ``(bins, K)`` when computed, else None."""
        K = self.num_channels
        fixed = self._override(num_sources, Rc.shape[0])
        n_eff = snapshots_effective
        if self.method == "bf":
            if fixed is not None:
                L = fixed
            elif isinstance(self.sources, int):
                L = self.num_sources(np.empty((Rc.shape[0], 0)))
            else:
                w = np.linalg.eigvalsh(Rc)
                return Rc, self.num_sources(w, n_eff), w
            return Rc, L, None
        if subspace is not None:
            C, L = self._tracked_projector(Rc, fixed, subspace, n_eff)
            return C, L, None
        # In double precision whatever R's (as fast for K x K this small), so the
        # eigenvalues returned are accurate where a caller needs the noise level.
        w, V = np.linalg.eigh(Rc.astype(np.promote_types(Rc.dtype, np.float64), copy=False))
        V = V.astype(Rc.dtype, copy=False)
        rdt = V.real.dtype
        L = self._num_sources_ascending(w, n_eff) if fixed is None else fixed
        if self.method == "music":
            noise = (np.arange(K) < (K - L)[:, None]).astype(rdt)
            Vn = V * noise[:, None, :]
            VnH = Vn.transpose(0, 2, 1)
            VnH = np.ascontiguousarray(VnH.conj() if np.iscomplexobj(VnH) else VnH)
            return np.matmul(Vn, VnH), L, w
        wr = w.astype(rdt)
        floor = np.finfo(rdt).tiny + np.finfo(rdt).eps * np.abs(wr).max(axis=1, keepdims=True)
        load = self.capon_loading * self._noise_floor(wr, n_eff, floor)
        inv = 1.0 / np.maximum(wr + load, floor)
        C = np.matmul(V * inv[:, None, :], np.ascontiguousarray(V.conj().transpose(0, 2, 1)))
        return C, L, w

    def _noise_floor(
        self, w: NDArray[Any], snapshots_effective: Any, floor: NDArray[Any]
    ) -> NDArray[Any]:
        """``(bins, 1)`` the smallest eigenvalue the snapshots support: Capon's noise reference.

        ``n`` snapshots support ``min(K, floor(n))`` eigenvalues (the rest are
        zero to round-off); without a count, those above ``100 K eps`` times the
        largest. ``w``: ascending eigenvalues ``(bins, K)``.
        """
        K = self.num_channels
        n = self.snapshots_effective if snapshots_effective is None else snapshots_effective
        if n is None:
            supported = np.sum(w > 100 * K * floor, axis=1)
        else:
            n_arr = np.broadcast_to(np.asarray(n, dtype=np.float64), (w.shape[0],))
            supported = np.floor(n_arr + 1e-9).astype(np.int64)
        idx = K - np.clip(supported, 1, K)  # ascending: the smallest supported one
        return np.maximum(np.take_along_axis(w, idx[:, None], 1), floor)

    def _tracked_projector(
        self,
        Rc: NDArray[Any],
        fixed: NDArray[np.int64] | None,
        subspace: Any,
        snapshots_effective: Any = None,
    ) -> tuple[NDArray[Any], NDArray[np.int64]]:
        if self.method != "music":
            raise DspError(f"subspace: tracking is for method='music', not {self.method!r}")
        try:
            U, values = (np.asarray(a) for a in subspace)
        except (TypeError, ValueError):
            raise DspError("subspace: expected (basis, values) from track_subspace") from None
        B, K = Rc.shape[:2]
        if U.ndim != 3 or U.shape[:2] != (B, K) or values.shape != (B, U.shape[2]):
            raise DspError(
                f"subspace: basis {U.shape} and values {values.shape} do not match R {Rc.shape}"
            )
        r = U.shape[2]
        if fixed is not None:
            L = np.minimum(fixed, r)
        elif isinstance(self.sources, int):
            L = np.full(B, min(self.sources, r), dtype=np.int64)
        else:
            n = self.snapshots_effective if snapshots_effective is None else snapshots_effective
            assert n is not None
            n = np.asarray(n, dtype=np.float64)
            sign, logdet = np.linalg.slogdet(Rc)
            trace = np.real(np.trace(Rc, axis1=1, axis2=2))
            ok = (np.real(sign) > 0) & np.isfinite(logdet)
            L = np.zeros(B, dtype=np.int64)
            if np.any(ok):
                L[ok] = estimate_num_sources_partial(
                    values[ok],
                    trace[ok],
                    logdet[ok],
                    K,
                    n if n.ndim == 0 else n[ok],
                    self.sources,
                    real=self.unitary,
                )
            if not np.all(ok):  # singular covariance: exact eigenvalues, clamped to r
                n_bad = n if n.ndim == 0 else n[~ok]
                L[~ok] = np.minimum(self.num_sources(np.linalg.eigvalsh(Rc[~ok]), n_bad), r)
        signal = (np.arange(r) < L[:, None]).astype(U.real.dtype)
        Us = U.astype(Rc.dtype, copy=False) * signal[:, None, :]
        C = np.eye(K, dtype=Rc.dtype) - np.matmul(
            Us, np.ascontiguousarray(Us.conj().transpose(0, 2, 1))
        )
        return C, L

    def coefficients(self, C: NDArray[Any]) -> NDArray[Any]:
        """``(bins, 2K-1)`` real trigonometric coefficients of ``a^H C a`` in ``mu``."""
        fdt = np.float32 if C.dtype in (np.float32, np.complex64) else np.float64
        cmap, _ = self._mats(fdt)
        flat = np.ascontiguousarray(C).view(fdt).reshape(C.shape[0], -1)
        return row_product(flat, cmap)

    def _power(self, f: NDArray[Any], *, overwrite: bool = False) -> NDArray[Any]:
        """Spectrum from the quadratic form ``f``; ``overwrite`` reuses ``f``'s memory."""
        K = self.num_channels
        tiny = f.dtype.type(K * np.finfo(f.dtype).eps)
        out = f if overwrite else None
        if self.method == "bf":
            p = np.maximum(f, 0, out=out)
            p /= f.dtype.type(K * K)
            return p
        p = np.maximum(f, tiny, out=out)
        return np.divide(f.dtype.type(1.0 if self.method == "capon" else K), p, out=p)

    # ---- public --------------------------------------------------------
    def spectrum(
        self,
        R: Any,
        *,
        num_sources: Any = None,
        subspace: Any = None,
        snapshots_effective: Any = None,
    ) -> tuple[NDArray[np.floating[Any]], NDArray[np.int64]]:
        """Spectrum of every bin on the plan's grid.

        Parameters
        ----------
        R : array_like, shape (bins, K, K)
            Real (unitary plan) or complex (conventional plan) covariances.
        num_sources : int or array_like of int, shape (bins,), optional
            Override of the plan's L (0..K-1); for MUSIC it sets the noise subspace.
        subspace : (basis, values), optional
            Tracked signal subspace from :func:`radarcli.dsp.track_subspace`
            (MUSIC only): replaces the eigendecomposition.
        snapshots_effective : float or array_like, shape (bins,), optional
            Override of the plan's effective snapshots for the MDL/AIC rule.

        Returns
        -------
        P : ndarray, shape (bins, A), float32 or float64
            Linear power (BF, Capon: V^2 per source) or pseudo-power (MUSIC,
            dimensionless); an image is ``10 log10(P)``.
        num_sources : ndarray, shape (bins,), int64
        """
        P, L, _, _ = self.analyse(
            R, num_sources=num_sources, subspace=subspace, snapshots_effective=snapshots_effective
        )
        return P, L

    def spectrum_from_matrix(self, C: NDArray[Any]) -> NDArray[Any]:
        """Spectrum ``(bins, A)`` from the quadratic-form matrices of :meth:`quadratic_matrix`."""
        return self._grid_power(self.coefficients(C))

    def _grid_power(self, c: NDArray[Any]) -> NDArray[Any]:
        """Spectrum ``(bins, A)`` on the grid from trigonometric coefficients ``(bins, 2K-1)``."""
        _, basis = self._mats(c.dtype)
        return self._power(row_product(c, basis), overwrite=True)

    def analyse(
        self,
        R: Any,
        *,
        num_sources: Any = None,
        subspace: Any = None,
        snapshots_effective: Any = None,
    ) -> tuple[NDArray[Any], NDArray[np.int64], NDArray[Any], NDArray[Any] | None]:
        """Everything :meth:`peaks` and a caller need from one eigendecomposition.

        Same parameters as :meth:`spectrum`. Returns ``(P, L, c, eigenvalues)``:
        the spectrum ``(bins, A)``, L per bin, the trigonometric coefficients
        ``(bins, 2K-1)`` and the ascending eigenvalues ``(bins, K)`` of ``R``
        (None when the method did not need them: BF with a fixed L, tracking).
        Every bin is computed on its own, so rows do not depend on the batch.
        """
        C, L, w = self._quadratic(self._check(R), num_sources, subspace, snapshots_effective)
        c = self.coefficients(C)
        return self._grid_power(c), L, c, w

    def estimate(
        self,
        R: Any,
        max_peaks: int | None = None,
        *,
        num_sources: Any = None,
        subspace: Any = None,
        snapshots_effective: Any = None,
    ) -> tuple[NDArray[np.floating[Any]], NDArray[np.floating[Any]], NDArray[np.int64]]:
        """The L strongest peaks of every bin, refined off the grid.

        Local maxima of the grid spectrum (end points excluded) are ranked by
        power; the best ``min(L, max_peaks)`` are refined by a guarded Newton
        iteration on the exact trigonometric polynomial in ``mu``, kept inside
        the neighbouring grid points (parabolic interpolation on the dB
        spectrum is the start and the fallback).

        Parameters
        ----------
        R : array_like, shape (bins, K, K)
        max_peaks : int, optional
            Columns of the output (default: the plan's ``max_sources``, or the
            largest ``num_sources`` override).
        num_sources : int or array_like of int, shape (bins,), optional
            Override of the plan's L (0..K-1).
        subspace : (basis, values), optional
            Tracked signal subspace (see :meth:`spectrum`).
        snapshots_effective : float or array_like, shape (bins,), optional
            Override of the plan's effective snapshots for the MDL/AIC rule.

        Returns
        -------
        azimuth_deg : ndarray, shape (bins, Lmax), float
            Refined directions (deg, positive left), strongest first, NaN-padded.
        power : ndarray, shape (bins, Lmax), float
            Spectrum value at each refined direction, NaN-padded.
        num_sources : ndarray, shape (bins,), int64
            L per bin (fixed or from MDL/AIC); a bin may have fewer peaks than L.
        """
        _, az, power, L = self.spectrum_and_peaks(
            R,
            max_peaks,
            num_sources=num_sources,
            subspace=subspace,
            snapshots_effective=snapshots_effective,
        )
        return az, power, L

    def spectrum_and_peaks(
        self,
        R: Any,
        max_peaks: int | None = None,
        *,
        num_sources: Any = None,
        subspace: Any = None,
        snapshots_effective: Any = None,
    ) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any], NDArray[np.int64]]:
        """:meth:`spectrum` and :meth:`estimate` in one pass (one eigendecomposition).

        Returns
        -------
        P : ndarray, shape (bins, A)
        azimuth_deg, power : ndarray, shape (bins, Lmax)
        num_sources : ndarray, shape (bins,), int64
        """
        P, L, c, _ = self.analyse(
            R, num_sources=num_sources, subspace=subspace, snapshots_effective=snapshots_effective
        )
        if max_peaks is not None:
            Lmax = max_peaks
        elif num_sources is not None:
            Lmax = max(int(L.max(initial=0)), 1)
        else:
            Lmax = max(self.max_sources, 1)
        az, power = self.peaks(P, c, L, Lmax)
        return P, az, power, L

    def peaks(
        self, P: NDArray[Any], c: NDArray[Any], num_sources: NDArray[np.int64], max_peaks: int
    ) -> tuple[NDArray[Any], NDArray[Any]]:
        """The ``min(L, max_peaks)`` strongest refined peaks of rows of :meth:`analyse`.

        ``P``, ``c``, ``num_sources``: (any subset of) the rows returned by
        :meth:`analyse`. Returns ``azimuth_deg, power``, each ``(bins, max_peaks)``,
        strongest first, NaN-padded (see :meth:`estimate`).
        """
        Lmax = max_peaks
        if isinstance(Lmax, bool) or not isinstance(Lmax, int | np.integer) or Lmax < 1:
            raise DspError(f"max_peaks = {max_peaks!r}: must be an integer >= 1")
        idx, valid = select_peaks(P, np.minimum(num_sources, Lmax), int(Lmax))
        mu, f = refine_peaks(self, P, c, idx, valid)  # NaN where not valid
        arg = mu / (2 * np.pi * self.spacing_wavelengths)
        az = np.rad2deg(np.arcsin(np.minimum(np.maximum(arg, -1.0), 1.0))).astype(P.dtype)
        power = self._power(f, overwrite=True).astype(P.dtype)
        # Strongest first; NaN (no peak) sorts last, in column order.
        order = np.argsort(-power, axis=1, kind="stable")
        rows = np.arange(P.shape[0])[:, None]
        return az[rows, order], power[rows, order]
