"""One target per object: peaks of one object close in range, azimuth and velocity."""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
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
    trail_s: float = 0.0,
    group: NDArray[np.integer] | None = None,
) -> NDArray[np.int64]:
    """Label of each peak's object: connected components of "close" pairs.

    Two peaks are close when they are at most ``range_gap_m`` apart in range,
    ``lateral_gap_m`` across the line of sight (the arc ``mean range * delta
    azimuth``, m) and ``velocity_gap_mps`` in radial velocity (a NaN velocity
    is close to any). Closeness chains: the three scatterers of
    a truck 1 m apart laterally are one object even when the outer two are
    further apart than the gap. Labels are 0..C-1 in order of first peak.
    A gap of 0 anywhere disables merging (every peak its own object).

    ``trail_s`` (s) widens the range gap of a pair moving at radial velocity
    ``v`` (the mean of the two; not when either is NaN) by ``|v| trail_s``: a
    time average over the last ``trail_s`` seconds holds an object moving
    relative to the radar in the bins it has passed, a trail along its line
    of sight at its own velocity, which this merges with it. An object at
    rest relative to the radar leaves no trail and keeps the plain gap.

    Parameters
    ----------
    range_m, azimuth_deg, velocity_mps : (P,) peaks.
    group : (P,) non-decreasing, optional
        Peaks of different groups (e.g. the cycles of a block) are never
        close: one call clusters every group, the same labels as one call per
        group offset by the labels before it.
    """
    r = np.asarray(range_m, dtype=np.float64)
    a = np.asarray(azimuth_deg, dtype=np.float64)
    v = np.asarray(velocity_mps, dtype=np.float64)
    if not r.shape == a.shape == v.shape or r.ndim != 1:
        raise DspError(f"range {r.shape}, azimuth {a.shape}, velocity {v.shape}: need equal (P,)")
    p = r.size
    if p == 0 or min(range_gap_m, lateral_gap_m, velocity_gap_mps) <= 0:
        return np.arange(p, dtype=np.int64)
    i, j = _pairs(np.zeros(p, dtype=np.int64) if group is None else np.asarray(group))
    arc_m = 0.5 * (r[i] + r[j]) * np.deg2rad(np.abs(a[i] - a[j]))
    with np.errstate(invalid="ignore"):
        dv = np.abs(v[i] - v[j])
    pair_v = np.nan_to_num(0.5 * (v[i] + v[j]))  # a velocity unknown: no trail
    close = (
        (np.abs(r[i] - r[j]) <= range_gap_m + np.abs(pair_v) * trail_s)
        & (arc_m <= lateral_gap_m)
        & ~(dv > velocity_gap_mps)
    )
    graph = scipy.sparse.coo_matrix((np.ones(int(close.sum())), (i[close], j[close])), (p, p))
    _, comp = scipy.sparse.csgraph.connected_components(graph, directed=False)
    # Renumber 0..C-1 in order of first appearance (the smallest index of each).
    first = np.full(comp.max() + 1, p)
    np.minimum.at(first, comp, np.arange(p))
    _, inverse = np.unique(first[comp], return_inverse=True)
    return inverse.astype(np.int64).reshape(-1)


def _pairs(group: NDArray[np.integer]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs ``i < j`` of the peaks in the same group (groups contiguous)."""
    if group.size > 1 and np.any(np.diff(group) < 0):
        raise DspError("group: must be non-decreasing")
    start = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
    size = np.diff(np.r_[start, group.size])
    width = int(size.max())
    pos = np.arange(width)
    upper = np.triu(np.ones((width, width), dtype=bool), k=1)
    ok = (pos[None, :, None] < size[:, None, None]) & (pos[None, None, :] < size[:, None, None])
    g, li, lj = np.nonzero(ok & upper[None])
    return start[g] + li, start[g] + lj


def representatives(
    labels: NDArray[np.int64],
    range_m: NDArray[np.floating],
    velocity_mps: NDArray[np.floating],
    score: NDArray[np.floating],
    *,
    range_gap_m: float,
    moving_mps: float,
) -> NDArray[np.int64]:
    """The peak that stands for each object (``labels`` from :func:`cluster_labels`), sorted.

    The highest ``score`` (e.g. this cycle's power) among the object's peaks
    near its leading edge: for an object moving faster than ``moving_mps``
    (mean finite radial velocity of its peaks), the peaks within ``range_gap_m``
    of its farthest peak in the direction of motion (the rest is its trail in
    the time averages, behind it); for any other object, all its peaks.
    Returns indices into the peaks, increasing.
    """
    lab = np.asarray(labels, dtype=np.int64)
    if lab.size == 0:
        return np.zeros(0, dtype=np.int64)
    r = np.asarray(range_m, dtype=np.float64)
    v = np.asarray(velocity_mps, dtype=np.float64)
    n = int(lab.max()) + 1
    finite = np.isfinite(v)
    count = np.bincount(lab[finite], minlength=n)
    total = np.bincount(lab[finite], weights=v[finite], minlength=n)
    mean_v = np.divide(total, count, out=np.zeros(n), where=count > 0)
    direction = np.where(np.abs(mean_v) > moving_mps, np.sign(mean_v), 0.0)
    ahead = r * direction[lab]  # larger = further along the motion
    lead = np.full(n, -np.inf)
    np.maximum.at(lead, lab, ahead)
    near = (direction[lab] == 0) | (ahead >= lead[lab] - range_gap_m)
    order = np.lexsort((-np.asarray(score, dtype=np.float64), ~near, lab))
    first = np.ones(order.size, dtype=bool)
    first[1:] = lab[order][1:] != lab[order][:-1]
    return np.sort(order[first]).astype(np.int64)
