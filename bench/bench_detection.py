"""Detection study at pfa 1e-5 (issue 11, item 2): the proposed pipeline against the ideal detector.

The full ``radarcli compare --study detection --pfa 1e-5 --trials 2000`` (both target
models, the default SNR grid, 1e7 noise-only cells for the measured Pfa). Prints the
study's report and one row per requirement: the SNR at Pd 0.9 of the pipeline and of
the ideal detector (at most 1.5 dB apart), and the measured Pfa (within a factor 2).
"""

from __future__ import annotations

from typing import Any

from radarcli.compare.detection_study import (
    MAX_PFA_RATIO,
    MAX_SNR_LOSS_DB,
    DetectionStudyConfig,
    detection_study,
)
from radarcli.compare.report import format_detection_study
from radarcli.pipeline_config import preset

PFA = 1e-5
CYCLES = 2000


def main() -> list[dict[str, Any]]:
    """Run the study, print its report and a summary; return the summary rows."""
    s = detection_study(DetectionStudyConfig(pipeline=preset("proposed"), pfa=PFA, cycles=CYCLES))
    print(format_detection_study(s))
    rows: list[dict[str, Any]] = []
    for c in s.curves:
        rows.append(
            {
                "metric": f"{c.label}: SNR at Pd 0.9 (dB)",
                "pipeline": c.snr_at_pd90_db,
                "ideal": c.ideal_snr_at_pd90_db,
                "loss_db": c.loss_at_pd90_db,
                "target": f"loss <= {MAX_SNR_LOSS_DB:g} dB",
                "ok": c.loss_ok,
            }
        )
    rows.append(
        {
            "metric": "Pfa per range-beam cell",
            "pipeline": s.pfa_measured,
            "ideal": s.pfa_configured,
            "ratio": s.pfa_ratio,
            "target": f"within {MAX_PFA_RATIO:g}x",
            "ok": s.pfa_ok,
        }
    )
    print()
    for r in rows:
        extra = f"loss {r['loss_db']:+.2f} dB" if "loss_db" in r else f"ratio {r['ratio']:.2f}"
        print(
            f"{r['metric']:<42} pipeline {r['pipeline']:.4g}  ideal/configured {r['ideal']:.4g}"
            f"  {extra}  ({r['target']}: {'ok' if r['ok'] else 'NOT MET'})"
        )
    print(f"looks {s.looks:.1f}; {s.seconds:.0f} s")
    return rows
