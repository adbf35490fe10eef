"""The comparison as an aligned table for people, or as the documented JSON for scripts.

The JSON format is documented in ``docs/compare-json.md``; :data:`SCHEMA_VERSION`
changes whenever a key is renamed or removed. NaN (undefined) becomes ``null``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Literal

from radarcli.compare.run import Comparison
from radarcli.compare.studies import SnapshotStudy, SnrStudy, StudyConfig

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
        "abs-lower": abs,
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
def comparison_rows(c: Comparison) -> list[tuple[str, Sequence[float | None], str, Better]]:
    runs = c.runs
    rows: list[tuple[str, Sequence[float | None], str, Better]] = []
    if c.has_truth:
        tm = [r.truth for r in runs]
        assert all(t is not None for t in tm)
        t0 = tm[0]
        assert t0 is not None
        rows.append(
            ("detection rate (all objects)", [t.detection_rate for t in tm if t], ".3f", "higher")
        )
        for j, obj in enumerate(t0.objects):
            rows.append(
                (
                    f"  detection rate {obj.object_id}",
                    [t.objects[j].detection_rate for t in tm if t],
                    ".3f",
                    "higher",
                )
            )
        rows.append(
            ("azimuth bias (deg)", [t.azimuth_bias_deg for t in tm if t], "+.3f", "abs-lower")
        )
        rows.append(("azimuth RMSE (deg)", [t.azimuth_rmse_deg for t in tm if t], ".3f", "lower"))
        for j, obj in enumerate(t0.objects):
            rows.append(
                (
                    f"  azimuth RMSE {obj.object_id} (deg)",
                    [t.objects[j].azimuth_rmse_deg for t in tm if t],
                    ".3f",
                    "lower",
                )
            )
        rows.append(("range RMSE (m)", [t.range_rmse_m for t in tm if t], ".3f", "lower"))
        rows.append(
            (
                "radial velocity RMSE (m/s)",
                [t.radial_velocity_rmse_mps for t in tm if t],
                ".3f",
                "lower",
            )
        )
        for j, obj in enumerate(t0.objects):
            rows.append(
                (
                    f"  radial velocity RMSE {obj.object_id} (m/s)",
                    [t.objects[j].radial_velocity_rmse_mps for t in tm if t],
                    ".3f",
                    "lower",
                )
            )
        rows.append(
            (
                "false targets per cycle",
                [t.false_targets_per_cycle for t in tm if t],
                ".2f",
                "lower",
            )
        )
        rows.append(
            (
                "  of which duplicates of a detected object",
                [t.duplicate_targets_per_cycle for t in tm if t],
                ".2f",
                "lower",
            )
        )
        rows.append(
            (
                f"pairs at same range resolved ({t0.pair_cycles} pair-cycles)",
                [t.pair_resolution_rate for t in tm if t],
                ".3f",
                "higher",
            )
        )
        for j, obj in enumerate(t0.objects):
            rows.append(
                (
                    f"longest run held {obj.object_id} (cycles)",
                    [float(t.objects[j].longest_run_cycles) for t in tm if t],
                    ".0f",
                    "higher",
                )
            )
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


def format_comparison(c: Comparison) -> str:
    """The human-readable report of a recording comparison."""
    head = (
        f"{c.recording}: {c.cycles} cycles, "
        + ("ground truth" if c.has_truth else "no ground truth (agreement between pipelines)")
        + f"; gate {c.gate.range_m:g} m / {c.gate.azimuth_deg:g} deg; {MARK} = better"
    )
    out = [head, "", table(["metric", *[r.name for r in c.runs]], comparison_rows(c))]
    if c.agreements:
        rows: list[tuple[str, Sequence[float | None], str, Better]] = [
            ("matched targets", [float(a.matched) for a in c.agreements], ".0f", "none"),
            (
                "matched fraction of first",
                [a.matched_fraction_a for a in c.agreements],
                ".3f",
                "none",
            ),
            (
                "matched fraction of second",
                [a.matched_fraction_b for a in c.agreements],
                ".3f",
                "none",
            ),
            (
                "azimuth diff mean (deg)",
                [a.azimuth_diff_mean_deg for a in c.agreements],
                "+.3f",
                "none",
            ),
            (
                "azimuth diff RMS (deg)",
                [a.azimuth_diff_rms_deg for a in c.agreements],
                ".3f",
                "none",
            ),
            (
                "azimuth diff max (deg)",
                [a.azimuth_diff_max_deg for a in c.agreements],
                ".3f",
                "none",
            ),
            ("range diff RMS (m)", [a.range_diff_rms_m for a in c.agreements], ".3f", "none"),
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
    }


def _study_head(cfg: StudyConfig, what: str) -> str:
    return (
        f"{what}: K={cfg.num_channels}, d={cfg.spacing_wavelengths:g} lambda, waves at "
        f"{', '.join(f'{a:g}' for a in cfg.azimuth_deg)} deg"
        + (" (coherent)" if cfg.coherent else "")
        + f", {cfg.trials} trials, seed {cfg.seed}; resolved = every wave has a peak within "
        f"{cfg.tolerance_deg:g} deg"
    )


def format_snapshot_study(s: SnapshotStudy) -> str:
    c = s.config
    head = _study_head(c, f"snapshot study ({c.snr_db:g} dB per element)")
    conv = table(
        ["snapshots N", "conventional MUSIC P(resolved)"],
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
    widths = [max(len(r[i]) for r in [header, *cells]) for i in range(len(header))]
    lines.append("  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True)))
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths, strict=True)) for r in cells]
    lines += ["", f"({s.seconds:.2f} s)"]
    return "\n".join(lines)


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
