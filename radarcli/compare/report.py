"""The comparison as an aligned table for people, or as the documented JSON for scripts.

The JSON format is documented in ``docs/compare-json.md``; :data:`SCHEMA_VERSION`
changes whenever a key is renamed or removed. NaN (undefined) becomes ``null``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Literal

from radarcli.compare.detection_study import (
    MAX_PFA_RATIO,
    MAX_SNR_LOSS_DB,
    PD_REFERENCE,
    DetectionStudy,
)
from radarcli.compare.run import Comparison
from radarcli.compare.studies import SnapshotStudy, SnrStudy, StudyConfig
from radarcli.compare.track_metrics import ObjectTracking, TrackingMetrics

SCHEMA_VERSION = 1
Better = Literal["higher", "lower", "abs-lower", "none"]
MARK = "*"


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, spec)


def _best(values: Sequence[float | None], better: Better) -> int | None:
    """Index of the strictly best value, None on a tie, with < 2 values, or no ordering."""
    if better == "none":
        return None
    ok = [(i, v) for i, v in enumerate(values) if v is not None and math.isfinite(v)]
    if len(ok) < 2:
        return None
    key: Callable[[float], float] = {
        "higher": lambda v: -v,
        "lower": lambda v: v,
        "abs-lower": lambda v: abs(v),
    }[better]
    ranked = sorted(ok, key=lambda iv: key(iv[1]))
    if math.isclose(key(ranked[0][1]), key(ranked[1][1]), rel_tol=1e-9, abs_tol=1e-12):
        return None
    return ranked[0][0]


def table(
    header: Sequence[str], rows: Sequence[tuple[str, Sequence[float | None], str, Better]]
) -> str:
    """Aligned text table; each row is (label, values, format spec, which is better).

    The best value of a row is followed by ``*``.
    """
    cells = [[label] + [_fmt(v, spec) for v in values] for label, values, spec, _ in rows]
    for cell, (_, values, _, better) in zip(cells, rows, strict=True):
        b = _best(values, better)
        for i in range(1, len(cell)):
            cell[i] += MARK if b == i - 1 else " "
    widths = [max(len(r[c]) for r in [list(header), *cells]) for c in range(len(header))]
    lines = [
        "  ".join(
            (h.ljust(w) if c == 0 else h.rjust(w))
            for c, (h, w) in enumerate(zip(header, widths, strict=True))
        )
    ]
    lines.append("  ".join("-" * w for w in widths))
    for r in cells:
        lines.append(
            "  ".join(
                (v.ljust(w) if c == 0 else v.rjust(w))
                for c, (v, w) in enumerate(zip(r, widths, strict=True))
            )
        )
    return "\n".join(lines)


# ---- recordings ---------------------------------------------------------------------------
Row = tuple[str, Sequence[float | None], str, Better]

#: The rows against the truth, in order: (label, value, format, which is better). A label
#: with ``{id}`` is one row per true object, its value taken of that object's metrics;
#: the others take the pipeline's :class:`~radarcli.compare.metrics.TruthMetrics`.
_TRUTH_ROWS: tuple[tuple[str, Callable[[Any], float], str, Better], ...] = (
    ("detection rate (all objects)", lambda t: t.detection_rate, ".3f", "higher"),
    ("  detection rate {id}", lambda o: o.detection_rate, ".3f", "higher"),
    ("azimuth bias (deg)", lambda t: t.azimuth_bias_deg, "+.3f", "abs-lower"),
    ("azimuth RMSE (deg)", lambda t: t.azimuth_rmse_deg, ".3f", "lower"),
    (
        "  on the {common} object-cycles all pipelines detect (deg)",
        lambda t: t.azimuth_rmse_common_deg,
        ".3f",
        "lower",
    ),
    ("  azimuth RMSE {id} (deg)", lambda o: o.azimuth_rmse_deg, ".3f", "lower"),
    ("range RMSE (m)", lambda t: t.range_rmse_m, ".3f", "lower"),
    ("radial velocity RMSE (m/s)", lambda t: t.radial_velocity_rmse_mps, ".3f", "lower"),
    ("  radial velocity RMSE {id} (m/s)", lambda o: o.radial_velocity_rmse_mps, ".3f", "lower"),
    ("false targets per cycle", lambda t: t.false_targets_per_cycle, ".2f", "lower"),
    (
        "  of which duplicates of a detected object",
        lambda t: t.duplicate_targets_per_cycle,
        ".2f",
        "lower",
    ),
    (
        "pairs at same range resolved ({pairs} pair-cycles)",
        lambda t: t.pair_resolution_rate,
        ".3f",
        "higher",
    ),
    ("longest run held {id} (cycles)", lambda o: float(o.longest_run_cycles), ".0f", "higher"),
)


#: The rows of two pipelines' agreement, in order: (label, value, format).
_AGREEMENT_ROWS: tuple[tuple[str, Callable[[Any], float], str], ...] = (
    ("matched targets", lambda a: float(a.matched), ".0f"),
    ("matched fraction of first", lambda a: a.matched_fraction_a, ".3f"),
    ("matched fraction of second", lambda a: a.matched_fraction_b, ".3f"),
    ("azimuth diff mean (deg)", lambda a: a.azimuth_diff_mean_deg, "+.3f"),
    ("azimuth diff RMS (deg)", lambda a: a.azimuth_diff_rms_deg, ".3f"),
    ("azimuth diff max (deg)", lambda a: a.azimuth_diff_max_deg, ".3f"),
    ("range diff RMS (m)", lambda a: a.range_diff_rms_m, ".3f"),
)


def comparison_rows(c: Comparison) -> list[Row]:
    runs = c.runs
    rows = _truth_rows(c) if c.has_truth else []
    rows += _tracking_rows(c)
    rows.append(("targets per cycle", [r.targets_per_cycle for r in runs], ".2f", "none"))
    rows.append(
        (
            "processing time per cycle (ms)",
            [1e3 * r.seconds_per_cycle for r in runs],
            ".2f",
            "lower",
        )
    )
    return rows


def _truth_rows(c: Comparison) -> list[Row]:
    """The rows of :data:`_TRUTH_ROWS` for every pipeline."""
    tm = [r.truth for r in c.runs if r.truth]
    assert len(tm) == len(c.runs)
    t0 = tm[0]
    rows: list[Row] = []
    for label, value, fmt, better in _TRUTH_ROWS:
        if "{common}" in label and len(tm) == 1:
            continue  # the same as the azimuth RMSE
        if "{id}" not in label:
            named = label.format(pairs=t0.pair_cycles, common=t0.common_object_cycles)
            rows.append((named, [value(t) for t in tm], fmt, better))
            continue
        for j, obj in enumerate(t0.objects):
            values = [value(t.objects[j]) for t in tm]
            rows.append((label.format(id=obj.object_id), values, fmt, better))
    return rows


def _tracking_rows(c: Comparison) -> list[tuple[str, Sequence[float | None], str, Better]]:
    """The tracks against the truth (pipelines without tracks show ``-``)."""
    tms = [r.tracking for r in c.runs]
    if not any(tms):
        return []

    def per_pipeline(get: Callable[[TrackingMetrics], float]) -> list[float | None]:
        return [None if t is None else get(t) for t in tms]

    def per_object(oid: str, get: Callable[[ObjectTracking], float]) -> list[float | None]:
        objs = [
            None if t is None else next((o for o in t.objects if o.object_id == oid), None)
            for t in tms
        ]
        return [None if o is None else get(o) for o in objs]

    rows: list[tuple[str, Sequence[float | None], str, Better]] = [
        ("GOSPA (m, c = gate range, p = 2)", per_pipeline(lambda t: t.gospa), ".3f", "lower"),
        ("false confirmed tracks", per_pipeline(lambda t: float(t.false_tracks)), ".0f", "lower"),
    ]
    first = next(t for t in tms if t is not None)
    for o in first.objects:
        oid = o.object_id
        rows += [
            (f"track coverage {oid}", per_object(oid, lambda x: x.track_coverage), ".3f", "higher"),
            (
                f"  id switches {oid}",
                per_object(oid, lambda x: float(x.id_switches)),
                ".0f",
                "lower",
            ),
            (
                f"  longest track {oid} (cycles)",
                per_object(oid, lambda x: float(x.longest_track_cycles)),
                ".0f",
                "higher",
            ),
            (
                f"  track velocity RMSE {oid} (m/s)",
                per_object(oid, lambda x: x.velocity_rmse_mps),
                ".3f",
                "lower",
            ),
        ]
    return rows


def _tracking_json(t: TrackingMetrics | None) -> dict[str, Any] | None:
    if t is None:
        return None
    return {
        "gospa": _num(t.gospa),
        "gospa_missed_per_cycle": _num(t.gospa_missed),
        "gospa_false_per_cycle": _num(t.gospa_false),
        "confirmed_tracks": t.confirmed_tracks,
        "false_tracks": t.false_tracks,
        "objects": [
            {
                "id": o.object_id,
                "cycles_present": o.present_cycles,
                "track_ids": list(o.track_ids),
                "id_switches": o.id_switches,
                "longest_track_cycles": o.longest_track_cycles,
                "track_coverage": _num(o.track_coverage),
                "track_velocity_rmse_mps": _num(o.velocity_rmse_mps),
            }
            for o in t.objects
        ],
    }


def format_comparison(c: Comparison) -> str:
    """The human-readable report of a recording comparison."""
    head = (
        f"{c.recording}: {c.cycles} cycles, "
        + ("ground truth" if c.has_truth else "no ground truth (agreement between pipelines)")
        + f"; gate {c.gate.range_m:g} m / {c.gate.azimuth_deg:g} deg; {MARK} = better"
    )
    out = [head, "", table(["metric", *[r.name for r in c.runs]], comparison_rows(c))]
    if c.agreements:
        rows: list[Row] = [
            (label, [value(a) for a in c.agreements], fmt, "none")
            for label, value, fmt in _AGREEMENT_ROWS
        ]
        header = ["agreement (second - first)", *[f"{a.a} vs {a.b}" for a in c.agreements]]
        out += ["", table(header, rows)]
    return "\n".join(out)


def comparison_json(c: Comparison) -> dict[str, Any]:
    """The documented JSON object of a recording comparison (docs/compare-json.md)."""
    pipes = []
    for r in c.runs:
        truth = None
        if r.truth is not None:
            t = r.truth
            truth = {
                "detection_rate": _num(t.detection_rate),
                "azimuth_bias_deg": _num(t.azimuth_bias_deg),
                "azimuth_rmse_deg": _num(t.azimuth_rmse_deg),
                "common_object_cycles": t.common_object_cycles,
                "azimuth_rmse_common_deg": _num(t.azimuth_rmse_common_deg),
                "range_rmse_m": _num(t.range_rmse_m),
                "false_targets_per_cycle": _num(t.false_targets_per_cycle),
                "pair_cycles": t.pair_cycles,
                "pair_resolution_rate": _num(t.pair_resolution_rate),
                "duplicate_targets_per_cycle": _num(t.duplicate_targets_per_cycle),
                "radial_velocity_rmse_mps": _num(t.radial_velocity_rmse_mps),
                "objects": [
                    {
                        "id": o.object_id,
                        "cycles_present": o.cycles_present,
                        "cycles_detected": o.cycles_detected,
                        "detection_rate": _num(o.detection_rate),
                        "azimuth_bias_deg": _num(o.azimuth_bias_deg),
                        "azimuth_rmse_deg": _num(o.azimuth_rmse_deg),
                        "range_rmse_m": _num(o.range_rmse_m),
                        "longest_run_cycles": o.longest_run_cycles,
                        "duplicate_targets_per_cycle": _num(o.duplicate_targets_per_cycle),
                        "radial_velocity_rmse_mps": _num(o.radial_velocity_rmse_mps),
                    }
                    for o in t.objects
                ],
            }
        pipes.append(
            {
                "name": r.name,
                "config": r.config.to_dict(),
                "cycles": r.cycles,
                "targets": r.targets,
                "targets_per_cycle": _num(r.targets_per_cycle),
                "seconds_per_cycle": _num(r.seconds_per_cycle),
                "truth": truth,
                "tracking": _tracking_json(r.tracking),
            }
        )
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": "recording",
        "recording": c.recording,
        "cycles": c.cycles,
        "ground_truth": c.has_truth,
        "gate": {"range_m": c.gate.range_m, "azimuth_deg": c.gate.azimuth_deg},
        "range_resolution_m": c.range_resolution_m,
        "pipelines": pipes,
        "agreement": [
            {
                "a": a.a,
                "b": a.b,
                "cycles": a.cycles,
                "targets_a": a.targets_a,
                "targets_b": a.targets_b,
                "matched": a.matched,
                "matched_fraction_a": _num(a.matched_fraction_a),
                "matched_fraction_b": _num(a.matched_fraction_b),
                "azimuth_diff_mean_deg": _num(a.azimuth_diff_mean_deg),
                "azimuth_diff_rms_deg": _num(a.azimuth_diff_rms_deg),
                "azimuth_diff_max_deg": _num(a.azimuth_diff_max_deg),
                "range_diff_rms_m": _num(a.range_diff_rms_m),
            }
            for a in c.agreements
        ],
    }


# ---- studies ------------------------------------------------------------------------------
def _study_config(cfg: StudyConfig) -> dict[str, Any]:
    return {
        "trials": cfg.trials,
        "seed": cfg.seed,
        "num_channels": cfg.num_channels,
        "spacing_wavelengths": cfg.spacing_wavelengths,
        "azimuth_deg": list(cfg.azimuth_deg),
        "snr_db": cfg.snr_db,
        "coherent": cfg.coherent,
        "tolerance_deg": cfg.tolerance_deg,
        "grid_deg": [cfg.grid_min_deg, cfg.grid_max_deg, cfg.grid_step_deg],
        "method": cfg.method,
    }


_METHOD_NAMES = {"music": "MUSIC", "esprit": "ESPRIT", "root-music": "root-MUSIC"}


def _study_head(cfg: StudyConfig, what: str) -> str:
    return (
        f"{what}: {_METHOD_NAMES[cfg.method]}, K={cfg.num_channels}, "
        f"d={cfg.spacing_wavelengths:g} lambda, waves at "
        f"{', '.join(f'{a:g}' for a in cfg.azimuth_deg)} deg"
        + (" (coherent)" if cfg.coherent else "")
        + f", {cfg.trials} trials, seed {cfg.seed}; resolved = every wave has a peak within "
        f"{cfg.tolerance_deg:g} deg"
    )


def format_snapshot_study(s: SnapshotStudy) -> str:
    c = s.config
    head = _study_head(c, f"snapshot study ({c.snr_db:g} dB per element)")
    conv = table(
        ["snapshots N", f"conventional {_METHOD_NAMES[c.method]} P(resolved)"],
        [(f"{n}", [p], ".3f", "none") for n, p in zip(s.snapshots, s.conventional, strict=True)],
    )
    header = ["method", "P(resolved)"]
    rows: list[tuple[str, Sequence[float | None], str, Better]] = []
    n3 = dict(zip(s.snapshots, s.conventional, strict=True)).get(s.proposed_snapshots)
    if n3 is not None:
        rows.append((f"conventional N={s.proposed_snapshots}", [n3], ".3f", "none"))
    for a, p in zip(s.alphas, s.proposed, strict=True):
        rows.append(
            (
                f"proposed N={s.proposed_snapshots} alpha={a:g} ({s.cycles} cycles)",
                [p],
                ".3f",
                "none",
            )
        )
    return "\n".join([head, "", conv, "", table(header, rows), "", f"({s.seconds:.2f} s)"])


def snapshot_study_json(s: SnapshotStudy) -> dict[str, Any]:
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": "study",
        "study": "snapshots",
        "config": _study_config(s.config),
        "conventional": {
            "snapshots": list(s.snapshots),
            "resolution_probability": list(s.conventional),
        },
        "proposed": {
            "snapshots": s.proposed_snapshots,
            "cycles": s.cycles,
            "alpha": list(s.alphas),
            "resolution_probability": list(s.proposed),
        },
        "seconds": s.seconds,
    }


def format_snr_study(s: SnrStudy) -> str:
    c = s.config
    head = _study_head(
        c, "SNR study (azimuth RMSE over trials with all peaks; CRB = stochastic bound)"
    )
    header = ["SNR (dB)"]
    for cv in s.curves:
        header += [f"{cv.label} RMSE (deg)", "P(res)", f"CRB N={cv.crb_snapshots:g} (deg)"]
    lines = [head, ""]
    cells = []
    for j, snr in enumerate(s.snr_db):
        row = [f"{snr:g}"]
        for cv in s.curves:
            row += [
                _fmt(cv.rmse_deg[j], ".3f"),
                _fmt(cv.resolved[j], ".3f"),
                _fmt(cv.crb_deg[j], ".3f"),
            ]
        cells.append(row)
    lines += _right_aligned(header, cells)
    lines += ["", f"({s.seconds:.2f} s)"]
    return "\n".join(lines)


def _right_aligned(header: list[str], cells: list[list[str]]) -> list[str]:
    """The lines of a text table, every column right-aligned, a rule below the header."""
    widths = [max(len(r[i]) for r in [header, *cells]) for i in range(len(header))]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths, strict=True)) for r in cells]
    return lines


def snr_study_json(s: SnrStudy) -> dict[str, Any]:
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": "study",
        "study": "snr",
        "config": _study_config(s.config),
        "snr_db": list(s.snr_db),
        "snapshots": s.snapshots,
        "cycles": s.cycles,
        "curves": [
            {
                "label": cv.label,
                "rmse_deg": [_num(v) for v in cv.rmse_deg],
                "resolution_probability": list(cv.resolved),
                "crb_snapshots": cv.crb_snapshots,
                "crb_deg": [_num(v) for v in cv.crb_deg],
            }
            for cv in s.curves
        ],
        "seconds": s.seconds,
    }


# ---- detection study ----------------------------------------------------------------------
def _ok(flag: bool) -> str:
    return "ok" if flag else "NOT MET"


def format_detection_study(s: DetectionStudy) -> str:
    """The human-readable report of the detection study."""
    r, d = s.radar, s.pipeline.detection
    head = [
        f"detection study: pipeline {s.pipeline.name!r} ({d.cfar}-CFAR, 2 x {d.training_cells} "
        f"training cells, profile {d.profile}, detection alpha {d.alpha:g}); one point target "
        f"at bin {s.config.target_bin} ({s.target_range_m:.1f} m), azimuth 0 deg (beam centre)",
        f"radar: K={r.num_channels}, N={r.chirps_per_cycle}, {r.num_range_bins} bins, "
        f"{s.beams} beams, {s.pipeline.window!r} window; {s.cycles} steady-state cycles per "
        f"point after {s.warmup_cycles} warm-up, seed {s.config.seed}",
        f"ideal detector: looks {s.looks:.1f} (kappa1^2/kappa2 of the statistic in steady "
        f"state), threshold {s.ideal_threshold:.4f} x noise power",
        "",
        f"Pfa configured {s.pfa_configured:.3g} ({' + '.join(s.tests)}, {s.pfa_per_test:.3g} "
        f"each); measured {s.pfa_measured:.3g} +- {s.pfa_measured_stderr:.2g} "
        f"(ratio {s.pfa_ratio:.2f}, requirement within {MAX_PFA_RATIO:g}x: {_ok(s.pfa_ok)}) "
        f"over {s.noise_cells} noise cells ({s.noise_cycles} cycles)",
        "  per test measured: "
        + ", ".join(f"{t} {v:.3g}" for t, v in s.pfa_measured_per_test.items())
        + "; exact for independent training cells: "
        + ", ".join(f"{t} {v:.3g}" for t, v in s.pfa_model_per_test.items())
        + f"; interior bins {s.pfa_measured_interior:.3g}",
        f"  false detections per noise cycle (local maxima, per bin): "
        f"{s.false_detections_per_cycle:.4f}",
    ]
    rows: list[tuple[str, Sequence[float | None], str, Better]] = []
    for c in s.curves:
        rows.append((f"{c.label}: pipeline", [c.snr_at_pd90_db], ".2f", "none"))
        rows.append(("  ideal (configured pfa)", [c.ideal_snr_at_pd90_db], ".2f", "none"))
        rows.append(
            ("  ideal at the pfa of one test", [c.ideal_split_snr_at_pd90_db], ".2f", "none")
        )
        rows.append(
            ("  model: one test with its CFAR", [c.cfar_model_snr_at_pd90_db], ".2f", "none")
        )
        rows.append(("  pipeline loss (dB)", [c.loss_at_pd90_db], "+.2f", "none"))
    out = [*head, "", table([f"SNR at Pd {PD_REFERENCE:g} (dB per element)", "value"], rows)]
    out.append(
        f"requirement: loss at most {MAX_SNR_LOSS_DB:g} dB for every curve: {_ok(s.snr_loss_ok)}"
    )
    for c in s.curves:
        header = ["SNR (dB)", "Pd pipeline", "+-", "Pd ideal"]
        cells = [
            [f"{x:.2f}", _fmt(p, ".3f"), _fmt(e, ".3f"), _fmt(i, ".3f")]
            for x, p, e, i in zip(c.snr_db, c.pd, c.pd_stderr, c.pd_ideal, strict=True)
        ]
        out += ["", c.label, *_right_aligned(header, cells)]
    out += ["", f"({s.seconds:.1f} s)"]
    return "\n".join(out)


def detection_study_json(s: DetectionStudy) -> dict[str, Any]:
    """The documented JSON object of the detection study (docs/compare-json.md)."""
    r = s.radar
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": "study",
        "study": "detection",
        "pipeline": s.pipeline.name,
        "detection_config": s.pipeline.to_dict()["detection"],
        "window": s.pipeline.window,
        "num_channels": r.num_channels,
        "chirps_per_cycle": r.chirps_per_cycle,
        "num_range_bins": r.num_range_bins,
        "beams": s.beams,
        "target_bin": s.config.target_bin,
        "target_range_m": s.target_range_m,
        "target_azimuth_deg": 0.0,
        "seed": s.config.seed,
        "cycles": s.cycles,
        "warmup_cycles": s.warmup_cycles,
        "tests": list(s.tests),
        "pfa_configured": s.pfa_configured,
        "pfa_per_test": s.pfa_per_test,
        "pfa_measured": s.pfa_measured,
        "pfa_measured_stderr": _num(s.pfa_measured_stderr),
        "pfa_ratio": s.pfa_ratio,
        "pfa_measured_per_test": dict(s.pfa_measured_per_test),
        "pfa_measured_interior": _num(s.pfa_measured_interior),
        "pfa_model_per_test": dict(s.pfa_model_per_test),
        "false_detections_per_cycle": s.false_detections_per_cycle,
        "noise_cells": s.noise_cells,
        "noise_cycles": s.noise_cycles,
        "looks_per_cycle": s.looks_per_cycle,
        "looks": s.looks,
        "ideal_threshold": s.ideal_threshold,
        "pd_reference": PD_REFERENCE,
        "requirements": {
            "max_snr_loss_db": MAX_SNR_LOSS_DB,
            "max_pfa_ratio": MAX_PFA_RATIO,
            "snr_loss_ok": s.snr_loss_ok,
            "pfa_ok": s.pfa_ok,
        },
        "curves": [
            {
                "label": c.label,
                "swerling": c.swerling,
                "snr_db": list(c.snr_db),
                "pd": list(c.pd),
                "pd_stderr": [_num(v) for v in c.pd_stderr],
                "pd_ideal": list(c.pd_ideal),
                "snr_at_pd90_db": _num(c.snr_at_pd90_db),
                "ideal_snr_at_pd90_db": c.ideal_snr_at_pd90_db,
                "ideal_split_snr_at_pd90_db": c.ideal_split_snr_at_pd90_db,
                "cfar_model_snr_at_pd90_db": c.cfar_model_snr_at_pd90_db,
                "loss_at_pd90_db": _num(c.loss_at_pd90_db),
            }
            for c in s.curves
        ],
        "seconds": s.seconds,
    }
