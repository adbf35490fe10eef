"""Figures of a comparison and of the studies (matplotlib, the ``plot`` extra).

PNG, SVG or PDF (:mod:`radarcli.figures`), each written atomically. Every
figure names the recording, the cycle and its time in its title, and has axes
with units and a legend.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from radarcli.compare.detection_study import PD_REFERENCE, DetectionStudy
from radarcli.compare.run import Comparison, PlotSnapshot
from radarcli.compare.studies import SnapshotStudy, SnrStudy, StudyConfig
from radarcli.errors import UsageError
from radarcli.figures import check_figures as _check_figures
from radarcli.figures import check_format
from radarcli.figures import figure as _figure
from radarcli.figures import require_matplotlib as require_matplotlib
from radarcli.figures import save_all as _save_all
from radarcli.pipeline_config import PipelineConfig

_FLOOR_DB = -40.0


def _plot_dir(out_dir: str | Path) -> Path:
    """The --plot folder, refused when it is a file (nothing is created)."""
    d = Path(out_dir)
    if d.exists() and not d.is_dir():
        raise UsageError(f"--plot {d}: exists and is not a directory")
    return d


def check_plot(paths: list[Path], *, force: bool) -> None:
    """Refuse, before the work, figures this run cannot write: their folder is a file, one
    exists (unless ``force``), matplotlib is missing. Every path is checked; nothing is written."""
    for d in dict.fromkeys(p.parent for p in paths):
        _plot_dir(d)
    _check_figures(paths, force=force)


def _write(figures: list[tuple[Any, Path]], force: bool) -> list[Path]:
    """Create the folders, then write the figures all or none (every path checked first)."""
    for d in dict.fromkeys(p.parent for _, p in figures):
        _plot_dir(d).mkdir(parents=True, exist_ok=True)
    return _save_all(figures, force)


def comparison_paths(
    recording: str | Path, out_dir: str | Path, fmt: str, *, tracks: bool
) -> list[Path]:
    """The figures :func:`plot_comparison` writes for ``recording``: ``<stem>_spectra``,
    ``_image``, ``_tracks`` and, when ``tracks`` (a pipeline tracks), ``_fig8``."""
    kinds = ("spectra", "image", "tracks", *(("fig8",) if tracks else ()))
    stem, ext = Path(recording).stem, check_format(fmt)
    return [Path(out_dir) / f"{stem}_{k}.{ext}" for k in kinds]


def study_path(study: str, out_dir: str | Path, fmt: str) -> Path:
    """The figure of ``--study snapshots|snr|detection``: ``study_<study>.FMT``."""
    return Path(out_dir) / f"study_{study}.{check_format(fmt)}"


def tracking(configs: Iterable[PipelineConfig]) -> bool:
    """Whether a pipeline tracks (``tracker`` other than ``"none"``): a comparison of them has
    a ``_fig8`` figure."""
    return any(cfg.tracking.tracker != "none" for cfg in configs)


def spectrum_bin(s: PlotSnapshot, range_resolution_m: float) -> int:
    """Range bin of the spectra: where most true objects share a bin, else the strongest target.

    Falls back to the bin of the largest image value of the first pipeline.
    """
    rng = s.range_m
    if s.truth:
        r = np.array([t[1] for t in s.truth])
        close = (np.abs(r[:, None] - r[None, :]) <= range_resolution_m).sum(axis=1)
        pick = r[np.flatnonzero(close == close.max())].min()
        return int(np.argmin(np.abs(rng - pick)))
    for tr, _ in s.targets.values():
        if tr.size:
            return int(np.argmin(np.abs(rng - np.median(tr))))
    first = next(iter(s.image_db.values()))
    return int(np.unravel_index(np.argmax(first), first.shape)[0])


def _where(c: Comparison) -> str:
    s = c.snapshot
    assert s is not None
    return f"{Path(c.recording).name}, cycle {s.index} (t = {s.time_s:.2f} s)"


def _spectra_figure(c: Comparison) -> Any:
    """Every pipeline's spectrum at one range bin and cycle, true directions marked (Fig. 5, 7)."""
    s = c.snapshot
    if s is None or not s.image_db:
        raise UsageError("spectra plot: the comparison kept no radar image (images=True)")
    b = spectrum_bin(s, c.range_resolution_m)
    fig = _figure(9.0, 4.2)
    ax = fig.add_subplot()
    for name, img in s.image_db.items():
        row = img[b].astype(np.float64)
        ax.plot(s.azimuth_deg[name], row - row.max(), label=name, linewidth=1.4)
    if s.truth:
        near = [t for t in s.truth if abs(t[1] - s.range_m[b]) <= 1.5 * c.range_resolution_m]
        # One legend entry per object (its own line style): labels on the plot overlapped
        # for objects a few degrees apart.
        for k, (oid, _, az) in enumerate(near):
            ax.axvline(
                az,
                color="k",
                linestyle=("--", ":", "-.", (0, (5, 1, 1, 1)))[k % 4],
                linewidth=1.0,
                label=f"true direction {oid} ({az:+.1f} deg)",
            )
    ax.set_xlabel("azimuth (deg, positive left)")
    ax.invert_xaxis()  # left of the vehicle on the left, as in the radar image
    ax.set_ylabel("spectrum relative to its peak (dB)")
    ax.set_ylim(_FLOOR_DB, 3.0)
    ax.set_title(f"Spectra at range {s.range_m[b]:.1f} m: {_where(c)}", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)  # beside the curves
    return fig


def _images_figure(c: Comparison) -> Any:
    """The radar image, range against azimuth, of every pipeline (Fig. 6)."""
    s = c.snapshot
    if s is None or not s.image_db:
        raise UsageError("image plot: the comparison kept no radar image (images=True)")
    names = list(s.image_db)
    far = [t[1] for t in s.truth or ()] + [float(r.max()) for r, _ in s.targets.values() if r.size]
    r_max = min(float(s.range_m[-1]), 1.3 * max(far) + 10.0) if far else float(s.range_m[-1])
    keep = s.range_m <= r_max
    fig = _figure(3.6 * len(names) + 0.8, 4.6)
    axes = fig.subplots(1, len(names), squeeze=False, sharey=True)[0]
    mesh = None
    for ax, name in zip(axes, names, strict=True):
        img = s.image_db[name][keep].astype(np.float64)
        img = np.maximum(img - img.max(), _FLOOR_DB)
        mesh = ax.pcolormesh(
            s.azimuth_deg[name],
            s.range_m[keep],
            img,
            shading="nearest",
            cmap="viridis",
            rasterized=True,  # an image in SVG/PDF too: 300k cells as vector paths take ~10 s
        )
        if s.truth:
            ax.scatter(
                [t[2] for t in s.truth],
                [t[1] for t in s.truth],
                marker="o",
                s=40,
                facecolors="none",
                edgecolors="r",
                label="ground truth",
            )
        tr, ta = s.targets[name]
        ax.scatter(ta, tr, marker="x", s=25, color="w", label="targets")
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("azimuth (deg, positive left)")
        ax.invert_xaxis()
        ax.legend(loc="upper right", fontsize=7)
    axes[0].set_ylabel("range (m)")
    fig.colorbar(mesh, ax=list(axes), label="spectrum relative to image peak (dB)")
    fig.suptitle(f"Radar image: {_where(c)}", fontsize=10)
    return fig


def _frame_truth(ax: Any, c: Comparison) -> None:
    """Bird's-eye limits around the true paths (6 m across, 15 m along; y positive left)."""
    if c.truth_tracks:
        ys = np.concatenate([v[1] for v in c.truth_tracks.values()])
        xs = np.concatenate([v[0] for v in c.truth_tracks.values()])
        ax.set_xlim(float(ys.max()) + 6.0, float(ys.min()) - 6.0)
        ax.set_ylim(max(0.0, float(xs.min()) - 15.0), float(xs.max()) + 15.0)


def _tracks_figure(c: Comparison) -> Any:
    """Target positions over the recording, distance against lateral position (Fig. 8)."""
    fig = _figure(3.4 * len(c.runs) + 1.4, 4.8)
    axes = fig.subplots(1, len(c.runs), squeeze=False, sharey=True, sharex=True)[0]
    t0, t1 = c.time_span_s
    points = None
    for ax, run in zip(axes, c.runs, strict=True):
        # Targets coloured by time since the first cycle; each true object a line
        # drawn on top (black shades: the colour map is for time).
        points = ax.scatter(
            run.target_y_m,
            run.target_x_m,
            s=6,
            c=run.target_time_s - t0,
            cmap="viridis",
            vmin=0.0,
            vmax=max(t1 - t0, 1e-9),
            label="targets",
        )
        for k, (oid, (tx, ty)) in enumerate(c.truth_tracks.items()):
            ax.plot(
                ty,
                tx,
                "-o",
                color=("k", "0.45", "tab:red", "tab:orange")[k % 4],
                linewidth=1.4,
                markersize=4,
                markevery=10,
                zorder=3,
                label=f"truth {oid}",
            )
        ax.set_title(run.name, fontsize=10)
        ax.set_xlabel("lateral position y (m, positive left)")
        ax.invert_xaxis()
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[0].set_ylabel("distance x (m)")
    _frame_truth(axes[0], c)
    fig.colorbar(points, ax=list(axes), label="time since the first cycle (s)")
    fig.suptitle(
        f"Targets over {Path(c.recording).name}: {c.cycles} cycles, t = {t0:.2f}..{t1:.2f} s",
        fontsize=10,
    )
    return fig


def _track_ids_figure(c: Comparison) -> Any:
    """The paper's Fig. 8 as tracks: distance against lateral position, one panel per
    pipeline, each confirmed track in its own colour with its id at its first point, the
    truth beside them (grey dashed); time as markers every second on every line
    (labelled on the truth)."""
    fig = _figure(3.4 * len(c.runs) + 0.6, 4.8)
    axes = fig.subplots(1, len(c.runs), squeeze=False, sharey=True, sharex=True)[0]
    t0, t1 = c.time_span_s
    for ax, run in zip(axes, c.runs, strict=True):
        for tx, ty in c.truth_tracks.values():
            ax.plot(ty, tx, "--", color="0.55", linewidth=1.2, zorder=1)
        _truth_seconds(ax, c, t0)
        tp = run.tracks
        if tp is None:
            continue
        ids = np.unique(tp.track_id).tolist()
        for k, tid in enumerate(ids):
            sel = tp.track_id == tid
            x, y, t = tp.x[sel], tp.y[sel], tp.time[sel]
            colour = f"C{k % 10}"
            ax.plot(y, x, "-", color=colour, linewidth=1.6, zorder=2)
            whole = np.flatnonzero(np.diff(np.floor(t - t0), prepend=-1.0) > 0)
            ax.plot(y[whole], x[whole], "o", color=colour, markersize=3.5, zorder=3)
            ax.annotate(
                f"{tid}", (y[0], x[0]), color=colour, fontsize=7, xytext=(3, -9),
                textcoords="offset points",
            )  # fmt: skip
        ax.set_title(f"{run.name}: {len(ids)} confirmed tracks", fontsize=10)
        ax.set_xlabel("lateral position y (m, positive left)")
        ax.invert_xaxis()
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("distance x (m)")
    _frame_truth(axes[0], c)
    fig.suptitle(
        f"Tracks over {Path(c.recording).name}: {c.cycles} cycles, t = {t0:.2f}..{t1:.2f} s "
        "(dots every second; truth grey, labelled in s)",
        fontsize=10,
    )
    return fig


def _truth_seconds(ax: Any, c: Comparison, t0: float) -> None:
    """Mark and label every whole second on each true object's path."""
    for oid, (tx, ty) in c.truth_tracks.items():
        t = c.truth_times.get(oid, np.zeros(0)) - t0
        if t.size != len(tx) or t.size < 2:
            continue
        whole = np.flatnonzero(np.diff(np.floor(t), prepend=-1.0) > 0)
        ax.plot(ty[whole], tx[whole], "s", color="0.55", markersize=3, zorder=1)
        if np.hypot(np.ptp(tx), np.ptp(ty)) < 2.0:
            continue  # an object that stays put: its labels would pile up
        for i in whole[:: max(1, whole.size // 5)]:
            ax.annotate(f"{t[i]:.0f} s", (ty[i], tx[i]), color="0.4", fontsize=6,
                        xytext=(4, 2), textcoords="offset points")  # fmt: skip


def plot_comparison(
    c: Comparison, out_dir: str | Path, *, force: bool = False, fmt: str = "png"
) -> list[Path]:
    """Write ``<stem>_spectra.FMT``, ``<stem>_image.FMT``, ``<stem>_tracks.FMT`` (targets over
    time) and, when a pipeline tracks, ``<stem>_fig8.FMT`` (the tracks); return them.

    All or none: every path is checked before any figure is drawn, and the
    figures appear only when all are written.
    """
    paths = comparison_paths(c.recording, out_dir, fmt, tracks=_has_tracks(c))
    check_plot(paths, force=force)
    draw = (_spectra_figure, _images_figure, _tracks_figure, _track_ids_figure)[: len(paths)]
    return _write([(d(c), p) for d, p in zip(draw, paths, strict=True)], force)


def _has_tracks(c: Comparison) -> bool:
    return tracking(r.config for r in c.runs if r.tracks is not None)


def _angles(cfg: StudyConfig) -> str:
    return ", ".join(f"{a:g}" for a in cfg.azimuth_deg)


def _study_axes(
    ax: Any,
    xlabel: str,
    ylabel: str,
    title: str,
    *,
    ylim: tuple[float, float] | None = None,
    grid: str = "major",
    legend: tuple[str, int] = ("lower right", 8),
) -> None:
    """Labels, limits, grid, legend and title of a study's figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.grid(True, which=grid, alpha=0.3)
    ax.legend(loc=legend[0], fontsize=legend[1])
    ax.set_title(title, fontsize=9)


def plot_snapshot_study(
    s: SnapshotStudy, out_dir: str | Path, *, force: bool = False, fmt: str = "png"
) -> Path:
    """Resolution probability against N (conventional) with the proposed method at N = 3."""
    path = study_path("snapshots", out_dir, fmt)
    check_plot([path], force=force)  # before the figure is drawn
    cfg = s.config
    fig = _figure(6.5, 4.2)
    ax = fig.add_subplot()
    ax.plot(s.snapshots, s.conventional, "o-", label="conventional MUSIC (one cycle of N)")
    for k, (a, p) in enumerate(zip(s.alphas, s.proposed, strict=True)):
        ax.plot(
            [s.proposed_snapshots],
            [p],
            "sD^vo"[k % 5],
            markersize=max(11 - 2.5 * k, 4),
            markerfacecolor="none" if k % 2 else None,
            markeredgewidth=1.8,
            label=f"proposed, N={s.proposed_snapshots}, alpha={a:g}, {s.cycles} cycles",
        )
    ax.set_xscale("log")
    ax.set_xticks(s.snapshots, [str(n) for n in s.snapshots])
    _study_axes(
        ax,
        "snapshots per estimate N (chirps)",
        "probability of resolving both waves",
        f"Snapshot study (paper Fig. 4/5): K={cfg.num_channels}, waves at {_angles(cfg)} deg, "
        f"{cfg.snr_db:g} dB, {cfg.trials} trials",
        ylim=(-0.02, 1.05),
    )
    return _write([(fig, path)], force)[0]


def plot_snr_study(
    s: SnrStudy, out_dir: str | Path, *, force: bool = False, fmt: str = "png"
) -> Path:
    """Azimuth RMSE against SNR of each method, with its Cramér-Rao bound dashed."""
    path = study_path("snr", out_dir, fmt)
    check_plot([path], force=force)  # before the figure is drawn
    cfg = s.config
    fig = _figure(6.5, 4.2)
    ax = fig.add_subplot()
    for k, cv in enumerate(s.curves):
        color = f"C{k}"
        ax.semilogy(s.snr_db, cv.rmse_deg, "o-", color=color, label=f"{cv.label} RMSE")
        ax.semilogy(
            s.snr_db, cv.crb_deg, "--", color=color, label=f"CRB, {cv.crb_snapshots:g} snapshots"
        )
    _study_axes(
        ax,
        "per-element SNR (dB)",
        "azimuth RMSE (deg)",
        f"SNR study: K={cfg.num_channels}, waves at {_angles(cfg)} deg, {cfg.trials} trials",
        grid="both",
        legend=("lower left", 8),
    )
    return _write([(fig, path)], force)[0]


def plot_detection_study(
    s: DetectionStudy, out_dir: str | Path, *, force: bool = False, fmt: str = "png"
) -> Path:
    """Pd against per-element SNR: the pipeline (points, +-1 standard error), the ideal (dashed)."""
    path = study_path("detection", out_dir, fmt)
    check_plot([path], force=force)  # before the figure is drawn
    fig = _figure(6.5, 4.2)
    ax = fig.add_subplot()
    for k, c in enumerate(s.curves):
        color = f"C{k}"
        ax.plot(c.snr_db, c.pd_ideal, "--", color=color, label=f"{c.label}: ideal (exact)")
        ax.errorbar(
            c.snr_db,
            c.pd,
            yerr=np.nan_to_num(np.asarray(c.pd_stderr, dtype=np.float64)),
            fmt="o-",
            color=color,
            markersize=4,
            capsize=2,
            label=f"{c.label}: {s.pipeline.name} "
            f"({c.loss_at_pd90_db:+.2f} dB at Pd {PD_REFERENCE:g})",
        )
    ax.axhline(PD_REFERENCE, color="k", linewidth=0.8, linestyle=":")
    _study_axes(
        ax,
        "per-element SNR after the windowed range FFT (dB)",
        "probability of detection",
        f"Detection study: K={s.radar.num_channels}, N={s.radar.chirps_per_cycle}, "
        f"Pfa {s.pfa_configured:.0e} (measured {s.pfa_measured:.2e}), looks {s.looks:.0f}, "
        f"{s.cycles} cycles/point",
        ylim=(-0.02, 1.02),
        legend=("lower right", 7),
    )
    return _write([(fig, path)], force)[0]
