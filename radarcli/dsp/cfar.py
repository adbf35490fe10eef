"""CFAR detection on a range profile.

Pure functions on 1-D power profiles (or batches ``(..., bins)``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import maximum_filter1d

from radarcli.errors import DspError

CfarKind = Literal["ca", "os"]


@dataclass(frozen=True)
class Detections:
    """Detected range bins of one profile.

    Attributes
    ----------
    bins : (D,) int64
        Range-bin indices, increasing.
    power : (D,) float64
        Profile power at each bin (same units as the profile).
    noise : (D,) float64
        CFAR noise estimate at each bin (same units).
    snr_db : (D,) float64
        ``10 log10((power - noise) / noise)``; the per-element SNR when the
        profile is the chirp- and channel-averaged power.
    """

    bins: NDArray[np.int64]
    power: NDArray[np.float64]
    noise: NDArray[np.float64]
    snr_db: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.bins.size)


def ca_threshold_factor(num_training: int, pfa: float) -> float:
    """Cell-averaging CFAR multiplier for exponential (square-law, one look) noise.

    ``T = M (pfa**(-1/M) - 1)`` for ``M`` training cells. With averaged looks
    (chirps, channels) the noise is less variable, so the true false-alarm
    rate is lower than ``pfa``: the factor is conservative.
    """
    if num_training < 1:
        raise DspError(f"num_training = {num_training} must be >= 1")
    if not 0 < pfa < 1:
        raise DspError(f"pfa = {pfa} must be in (0, 1)")
    return float(num_training * (pfa ** (-1.0 / num_training) - 1.0))


@functools.lru_cache(maxsize=64)
def os_threshold_factor(num_training: int, rank: int, pfa: float) -> float:
    """Ordered-statistic CFAR multiplier: solves ``prod_{i<k} (M-i)/(M-i+T) = pfa``.

    Cached: the pipeline asks for the same factor every cycle.
    """
    if not 1 <= rank <= num_training:
        raise DspError(f"rank = {rank} must be in 1..num_training = {num_training}")
    i = np.arange(rank)
    m = num_training

    def log_pfa(t: float) -> float:
        return float(np.sum(np.log((m - i) / (m - i + t))))

    lo, hi = 0.0, 1.0
    while log_pfa(hi) > np.log(pfa):
        hi *= 2.0
        if hi > 1e12:
            raise DspError(f"pfa = {pfa} too small for OS-CFAR with {m} cells")
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if log_pfa(mid) > np.log(pfa):
            lo = mid
        else:
            hi = mid
    return hi


def _training_windows(profile: NDArray[np.float64], guard: int, train: int) -> NDArray[np.float64]:
    """(..., bins, 2*train) training cells either side of each cell; edges reflect."""
    n = profile.shape[-1]
    pad = guard + train
    widths = [(0, 0)] * (profile.ndim - 1) + [(pad, pad)]
    padded = np.pad(profile, widths, mode="reflect" if n > pad else "edge")
    idx = np.arange(n)[:, None] + pad
    offs = np.concatenate([np.arange(-pad, -guard), np.arange(guard + 1, pad + 1)])
    return padded[..., idx + offs[None, :]]


def cfar_noise(
    profile: NDArray[np.floating],
    *,
    kind: CfarKind = "ca",
    guard_cells: int = 2,
    training_cells: int = 8,
    os_rank_fraction: float = 0.75,
) -> NDArray[np.float64]:
    """Noise estimate per bin from the training cells either side.

    Parameters
    ----------
    profile : (bins,) or (rows, bins) float
        Power (linear) per range bin; each row of a 2-D batch on its own.
    kind : {"ca", "os"}
        Cell averaging (mean) or ordered statistic (the rank-th smallest).

    Returns
    -------
    (bins,) or (rows, bins) float64 noise power estimate per bin.
    """
    p = np.asarray(profile, dtype=np.float64)
    if p.ndim not in (1, 2) or p.shape[-1] < 3:
        raise DspError(f"profile shape {p.shape} must be (bins,) or (rows, bins) with bins >= 3")
    if kind not in ("ca", "os"):
        raise DspError(f"kind = {kind!r} must be 'ca' or 'os'")
    win = _training_windows(p, guard_cells, training_cells)
    if kind == "ca":
        # Cell by cell in a fixed order: NumPy's own reduction rounds differently
        # with the batch shape, and a row must not depend on the rows beside it.
        acc = win[..., 0].copy()
        for j in range(1, win.shape[-1]):
            acc += win[..., j]
        return acc / win.shape[-1]
    m = win.shape[-1]
    k = max(1, min(m, round(os_rank_fraction * m)))
    return np.partition(win, k - 1, axis=-1)[..., k - 1]


def detect(
    profile: NDArray[np.floating],
    *,
    kind: CfarKind = "ca",
    guard_cells: int = 2,
    training_cells: int = 8,
    pfa: float = 1e-5,
    os_rank_fraction: float = 0.75,
    min_snr_db: float = 12.0,
    first_bin: int = 0,
    max_detections: int = 32,
) -> Detections:
    """CFAR detection with one detection per object along range.

    A bin is kept when it exceeds ``factor * noise`` (CA or OS CFAR),
    its SNR is at least ``min_snr_db``, it is a local maximum of the
    profile over +-1 bin, and its index is >= ``first_bin``. At most
    ``max_detections`` bins are kept, strongest first, then sorted by bin.
    """
    p = np.asarray(profile, dtype=np.float64)
    if p.ndim != 1 or p.size < 3:
        raise DspError(
            f"profile shape {p.shape} must be (bins,) with bins >= 3 (detect_rows for a batch)"
        )
    return detect_rows(
        p[None, :],
        kind=kind,
        guard_cells=guard_cells,
        training_cells=training_cells,
        pfa=pfa,
        os_rank_fraction=os_rank_fraction,
        min_snr_db=min_snr_db,
        first_bin=first_bin,
        max_detections=max_detections,
    )[0]


def detect_rows(
    profiles: NDArray[np.floating],
    *,
    kind: CfarKind = "ca",
    guard_cells: int = 2,
    training_cells: int = 8,
    pfa: float = 1e-5,
    os_rank_fraction: float = 0.75,
    min_snr_db: float = 12.0,
    first_bin: int = 0,
    max_detections: int = 32,
) -> list[Detections]:
    """:func:`detect` on every row of ``profiles`` (rows, bins) at once (e.g. many cycles).

    Each row is detected on its own, with the same result as :func:`detect`
    on that row; the work is batched so the per-call cost is paid once.
    """
    p = np.asarray(profiles, dtype=np.float64)
    if p.ndim != 2:
        raise DspError(f"profiles shape {p.shape} must be (rows, bins)")
    if not np.all(np.isfinite(p)):
        raise DspError("profile has non-finite values")
    m = 2 * training_cells
    noise = cfar_noise(
        p,
        kind=kind,
        guard_cells=guard_cells,
        training_cells=training_cells,
        os_rank_fraction=os_rank_fraction,
    )
    if kind == "ca":
        factor = ca_threshold_factor(m, pfa)
    else:
        factor = os_threshold_factor(m, max(1, min(m, round(os_rank_fraction * m))), pfa)
    noise = np.maximum(noise, np.finfo(np.float64).tiny)
    with np.errstate(divide="ignore", invalid="ignore"):
        snr_db = 10.0 * np.log10(np.maximum(p - noise, 0.0) / noise)
    local_max = p >= maximum_filter1d(p, size=3, axis=-1, mode="nearest")
    ok = (p > factor * noise) & (snr_db >= min_snr_db) & local_max
    ok[:, :first_bin] = False
    rows, bins = np.nonzero(ok)
    counts = np.bincount(rows, minlength=p.shape[0])
    if np.any(counts > max_detections):  # keep the strongest of a crowded row
        keep = np.ones(rows.size, dtype=bool)
        ends = np.cumsum(counts)
        for r in np.flatnonzero(counts > max_detections):
            lo, hi = ends[r] - counts[r], ends[r]
            weak = np.argsort(p[r, bins[lo:hi]])[::-1][max_detections:]
            keep[lo + weak] = False
        rows, bins = rows[keep], bins[keep]
        counts = np.minimum(counts, max_detections)
    bins = bins.astype(np.int64)
    power, nse, snr = p[rows, bins], noise[rows, bins], snr_db[rows, bins]
    out: list[Detections] = []
    start = 0
    for count in counts.tolist():
        sl = slice(start, start + count)
        start += count
        out.append(Detections(bins=bins[sl], power=power[sl], noise=nse[sl], snr_db=snr[sl]))
    return out


def merge_detections(*sets: Detections, min_separation_bins: int = 2) -> Detections:
    """Union of several detection sets in priority order, one detection per object.

    Every detection of the first set is kept; a detection of a later set is
    added only when it is at least ``min_separation_bins`` from every bin
    kept so far. Each kept bin carries the values of the set it came from.
    """
    keep_bins: list[int] = []
    parts: list[tuple[Detections, NDArray[np.int64]]] = []
    for d in sets:
        sel = [
            i
            for i in range(len(d))
            if all(abs(int(d.bins[i]) - b) >= min_separation_bins for b in keep_bins)
        ]
        keep_bins.extend(int(d.bins[i]) for i in sel)
        parts.append((d, np.array(sel, dtype=np.int64)))
    bins = np.concatenate([d.bins[i] for d, i in parts]).astype(np.int64)
    order = np.argsort(bins, kind="stable")
    return Detections(
        bins=bins[order],
        power=np.concatenate([d.power[i] for d, i in parts])[order],
        noise=np.concatenate([d.noise[i] for d, i in parts])[order],
        snr_db=np.concatenate([d.snr_db[i] for d, i in parts])[order],
    )
