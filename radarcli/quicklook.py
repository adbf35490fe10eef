"""``radarcli plot``: a quick look at a process output (HDF5 or MCAP) without reprocessing.

One figure with up to three panels: the radar image of one cycle (range up,
azimuth positive to the left, colour bar in dB with its reference, that cycle's
targets and truth marked), the bird's-eye view of every target over the output
(x forward up, y left to the left, colour = time since the first cycle) and,
when the output carries ground truth, the true positions beside it on the same
axes. matplotlib is the ``plot`` extra (:mod:`radarcli.figures`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli import figures
from radarcli.io import process_outputs as po
from radarcli.io.recording import TruncatedRecordingWarning

#: Colour range of the image below its peak (dB).
DYNAMIC_RANGE_DB = 40.0
_XY = ("cycle", "time", "x", "y", "range", "azimuth")


@dataclass(frozen=True)
class QuickLook:
    """What the figure shows (also for tests): the image (or None), targets and truth columns."""

    image: po.CycleImage | None
    targets: dict[str, NDArray[Any]]
    truth: dict[str, NDArray[Any]] | None


def _columns(blocks: Any) -> dict[str, NDArray[Any]]:
    kept = po.concat({k: b[k] for k in _XY if k in b} for b in blocks)
    return kept or {k: np.zeros(0) for k in _XY}


def load(path: str | Path, cycle: int | None) -> QuickLook:
    """Read what :func:`plot_output` draws: the image of ``cycle`` (None: the last)."""
    p = Path(path)
    po.output_format(p)
    everything = po.CycleSelection()
    targets = _columns(po.read_targets(p, everything))  # warns once for a truncated file
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedRecordingWarning)
        truth = _columns(po.read_truth(p, everything)) if po.has_truth(p) else None
        image = None
        try:
            image = po.read_image(p, cycle)
        except po.NoImageError:
            if cycle is not None:
                po.check_cycle(p, cycle)
    return QuickLook(image=image, targets=targets, truth=truth)


def plot_output(
    path: str | Path, figure_path: str | Path, *, cycle: int | None = None, force: bool = False
) -> Path:
    """Draw the quick look of the process output ``path`` into ``figure_path`` (.png/.svg/.pdf)."""
    out = Path(figure_path)
    figures.check_figures([out], force=force)  # format, existing figure, matplotlib: first
    fig = draw(load(path, cycle), Path(path).name)
    return figures.save(fig, out, force)


def draw(look: QuickLook, name: str) -> Any:
    """The quick-look ``Figure`` of ``look``; ``name`` (the file's) goes in the title."""
    panels = (look.image is not None) + 1 + (look.truth is not None)
    fig = figures.figure(4.6 * panels + 0.6, 5.0)
    axes = list(fig.subplots(1, panels, squeeze=False)[0])
    if look.image is not None:
        _image_panel(fig, axes.pop(0), look)
    _birdseye_panels(fig, axes, look)
    where = (
        f"cycle {look.image.cycle} (t = {look.image.time_s:.2f} s)"
        if look.image is not None
        else "no radar image (processed with --no-image)"
    )
    fig.suptitle(f"{name}: {where}", fontsize=10)
    return fig


def _image_panel(fig: Any, ax: Any, look: QuickLook) -> None:
    img = look.image
    assert img is not None
    finite = np.isfinite(img.image_db)
    peak = float(img.image_db[finite].max()) if finite.any() else 0.0
    mesh = ax.pcolormesh(
        img.azimuth_deg,
        img.range_m,
        np.ma.masked_invalid(img.image_db),
        shading="nearest",
        cmap="viridis",
        rasterized=True,  # an image in SVG/PDF too: 300k cells as vector paths take ~10 s
        vmin=peak - DYNAMIC_RANGE_DB,
        vmax=peak,
    )
    ax.set_facecolor("0.85")  # NaN: a bin with no wave
    t = look.targets
    here = t["cycle"] == img.cycle
    ax.scatter(t["azimuth"][here], t["range"][here], marker="x", s=30, color="w", label="targets")
    if look.truth is not None:
        tr = look.truth
        now = tr["cycle"] == img.cycle
        ax.scatter(
            tr["azimuth"][now],
            tr["range"][now],
            marker="o",
            s=50,
            facecolors="none",
            edgecolors="r",
            label="ground truth",
        )
    # range shown: to beyond the truth, else beyond most targets (not a stray far one)
    if look.truth is not None and look.truth["range"].size:
        far: float | None = float(look.truth["range"].max())
    else:
        far = float(np.percentile(t["range"], 98)) if t["range"].size else None
    top = float(img.range_m[-1]) if far is None else min(float(img.range_m[-1]), 1.3 * far + 10)
    ax.set_ylim(float(img.range_m[0]), top)
    ax.invert_xaxis()  # positive azimuth (left of the vehicle) on the left
    ax.set_xlabel("azimuth (deg, positive left)")
    ax.set_ylabel("range (m)")
    ax.set_title("radar image (grey: no wave)", fontsize=9)
    ax.legend(loc="upper right", fontsize=7, facecolor="0.6")  # the white target marks show
    fig.colorbar(mesh, ax=ax, label=f"dB re {img.reference.split(':')[0]}", shrink=0.9)


def _birdseye_panels(fig: Any, axes: list[Any], look: QuickLook) -> None:
    t = look.targets
    sets = [("targets", t)] + ([("ground truth", look.truth)] if look.truth is not None else [])
    times = np.concatenate([c["time"] for _, c in sets])
    t_max = float(times.max()) if times.size else 1.0
    view = _view(look)
    points = None
    for ax, (title, cols) in zip(axes, sets, strict=True):
        points = ax.scatter(
            cols["y"], cols["x"], c=cols["time"], s=6, cmap="viridis", vmin=0.0, vmax=t_max
        )
        ax.set_title(f"{title}: bird's-eye view, colour = time", fontsize=9)
        ax.set_xlabel("y (m, positive left)")
        ax.set_ylabel("x (m, forward)")
        ax.grid(True, alpha=0.3)
        if view is not None:
            (y_left, y_right), (x_near, x_far) = view
            ax.set_xlim(y_left, y_right)  # left on the left
            ax.set_ylim(x_near, x_far)
        else:
            ax.invert_xaxis()
    fig.colorbar(points, ax=axes, label="time since the first cycle (s)", shrink=0.9)


def _view(look: QuickLook) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """Bird's-eye limits ((y left, y right), (x near, x far)): the truth's extent when there
    is truth (as compare's tracks figure), else the 2nd to 98th percentile of the targets, so
    a stray target far off (a guard-rail post at 45 deg) does not shrink the scene to a dot."""
    if look.truth is not None and look.truth["x"].size:
        xs, ys = look.truth["x"], look.truth["y"]
        pad_y, pad_x = 6.0, 15.0
    elif look.targets["x"].size:
        xs = np.percentile(look.targets["x"], [2, 98])
        ys = np.percentile(look.targets["y"], [2, 98])
        pad_y, pad_x = 5.0, 5.0
    else:
        return None
    return (
        (float(np.max(ys)) + pad_y, float(np.min(ys)) - pad_y),
        (max(0.0, float(np.min(xs)) - pad_x), float(np.max(xs)) + pad_x),
    )
