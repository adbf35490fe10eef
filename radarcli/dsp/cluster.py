"""One target per object: peaks of one object close in range, azimuth and velocity."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from radarcli.errors import DspError


def cluster_labels(
    range_m: NDArray[np.floating],
    azimuth_deg: NDArray[np.floating],
    velocity_mps: NDArray[np.floating],
    *,
    range_gap_m: float,
    lateral_gap_m: float,
    velocity_gap_mps: float,
) -> NDArray[np.int64]:
    """Label of each peak's object: connected components of "close" pairs.

    Two peaks are close when they are at most ``range_gap_m`` apart in range,
    ``lateral_gap_m`` across the line of sight (the arc ``mean range * delta
    azimuth``, m) and ``velocity_gap_mps`` in radial velocity (a NaN velocity
    is close to any). Closeness chains: the three scatterers of
    a truck 1 m apart laterally are one object even when the outer two are
    further apart than the gap. Labels are 0..C-1 in order of first peak.
    A gap of 0 anywhere disables merging (every peak its own object).

    Parameters
    ----------
    range_m, azimuth_deg, velocity_mps : (P,) peaks of one cycle.
    """
    r = np.asarray(range_m, dtype=np.float64)
    a = np.asarray(azimuth_deg, dtype=np.float64)
    v = np.asarray(velocity_mps, dtype=np.float64)
    if not r.shape == a.shape == v.shape or r.ndim != 1:
        raise DspError(f"range {r.shape}, azimuth {a.shape}, velocity {v.shape}: need equal (P,)")
    p = r.size
    if p == 0 or min(range_gap_m, lateral_gap_m, velocity_gap_mps) <= 0:
        return np.arange(p, dtype=np.int64)
    arc_m = 0.5 * (r[:, None] + r[None, :]) * np.deg2rad(np.abs(a[:, None] - a[None, :]))
    with np.errstate(invalid="ignore"):
        dv = np.abs(v[:, None] - v[None, :])
    close = (
        (np.abs(r[:, None] - r[None, :]) <= range_gap_m)
        & (arc_m <= lateral_gap_m)
        & ~(dv > velocity_gap_mps)
    )
    # Connected components by label propagation: each peak takes the smallest
    # label among its neighbours until nothing changes (at most P rounds; a
    # cycle's few dozen peaks settle in a handful).
    labels = np.arange(p)
    while True:
        new = np.min(np.where(close, labels[None, :], p), axis=1)
        if np.array_equal(new, labels):
            break
        labels = new
    # Renumber 0..C-1 in order of first appearance (the smallest index of each).
    _, inverse = np.unique(labels, return_inverse=True)
    return inverse.astype(np.int64).reshape(-1)
