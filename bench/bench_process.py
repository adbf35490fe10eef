"""End-to-end ``radarcli process`` benchmark (issue 4).

Workload: a simulated ``highway`` recording (the DSP reference dimensions:
256 range bins, K = 8, N = 3), 200 cycles, through the ``proposed`` pipeline
on the 401-angle grid (-20..20 deg by 0.1 deg), MCAP in, HDF5 and MCAP out,
with and without images, with the tracker against ``tracker = "none"``, and the sizes of
the outputs with images. On a 10x longer recording: the rate without images (the
files' fixed cost spread over 2000 cycles), and the peak memory of the job with images,
each run in a fresh process (``ru_maxrss``), as a ratio to the short one.

``process_recording`` is timed in this process with glibc's malloc thresholds set as
``radarcli process`` sets them for every input (:func:`radarcli.batch.tune_malloc`).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

from radarcli.batch import tune_malloc
from radarcli.pipeline_config import apply_overrides, preset
from radarcli.process import process_recording
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario

CYCLES = 200
GRID = {"azimuth_min_deg": -20.0, "azimuth_max_deg": 20.0, "azimuth_step_deg": 0.1}


def bench_config() -> Any:
    """The proposed preset on the reference 401-angle grid."""
    return apply_overrides(preset("proposed"), GRID, "bench")


def _rate(
    rec: Path, out: Path, image: bool, repeats: int = 3, cfg: Any = None, cycles: int = CYCLES
) -> float:
    cfg = bench_config() if cfg is None else cfg
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        s = process_recording(rec, out, cfg, image=image, force=True)
        best = min(best, time.perf_counter() - t0)
        assert s.cycles == cycles
    return cycles / best


def _tracking_overhead(rec: Path, d: Path) -> list[dict[str, Any]]:
    """``process`` with the tracker against ``tracker = "none"``, alternated (issue 14: <= 10 %)."""
    off = apply_overrides(bench_config(), {"tracking": {"tracker": "none"}}, "bench")
    rows = []
    for image in (True, False):
        on_r, off_r = 0.0, 0.0
        for _ in range(6):  # alternate, so the shared machine's load hits both alike
            on_r = max(on_r, _rate(rec, d / "t.h5", image, repeats=1))
            off_r = max(off_r, _rate(rec, d / "t.h5", image, repeats=1, cfg=off))
        overhead = off_r / on_r - 1.0
        label = f"tracking overhead, {'with images' if image else '--no-image'}"
        rows.append({"stage": label, "overhead": overhead, "target": 0.10})
        print(
            f"{label:34s} {100 * overhead:+8.1f} %  ({on_r:.0f} vs {off_r:.0f} cycles/s "
            "without the tracker; target <= +10 %)",
            flush=True,
        )
    return rows


def _repeat(src: Path, dst: Path, times: int) -> None:
    """``dst``: the cycles of ``src`` ``times`` over, indices and times continued.

    (The highway scene itself leaves the radar's range after about 50 s.)
    """
    from radarcli.io.recording import RecordingWriter, open_recording

    with open_recording(src) as rec, RecordingWriter(dst, rec.config) as w:
        period = rec.config.cycle_period_s
        for rep in range(times):
            for cyc in rec.cycles():
                i = rep * CYCLES + cyc.index
                w.write_cycle(i, i * period, cyc.adc)


def _peak_rss_mb(rec: Path, out: Path) -> float:
    code = textwrap.dedent(
        f"""
        import resource, sys
        sys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})
        from bench.bench_process import bench_config
        from radarcli.batch import tune_malloc
        from radarcli.process import process_recording
        tune_malloc()
        process_recording({str(rec)!r}, {str(out)!r}, bench_config(), force=True)
        print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
        """
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(res.stdout.strip().splitlines()[-1]) / 1024.0


def main() -> list[dict[str, Any]]:
    tune_malloc()  # as radarcli process does (batch.run_one)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="radarcli-bench-") as tmp:
        d = Path(tmp)
        scen = load_scenario("highway")
        short = d / "highway.mcap"
        simulate_to_file(scen, short, cycles=CYCLES, seed=1)
        print(f"{'output':34s} {'cycles/s':>9s} {'ms/cycle':>9s} {'target':>8s}")
        for label, out, image, target in (
            ("MCAP -> HDF5, with images", d / "o.h5", True, 150),
            ("MCAP -> MCAP, with images", d / "o.mcap", True, 150),
            ("MCAP -> HDF5, --no-image", d / "n.h5", False, 1000),
            ("MCAP -> MCAP, --no-image", d / "n.mcap", False, 1000),
        ):
            r = _rate(short, out, image)
            rows.append({"stage": label, "cycles_per_s": r, "target": target})
            print(f"{label:34s} {r:9.1f} {1e3 / r:9.2f} {'>= ' + str(target):>8s}", flush=True)
        h5_mb, mcap_mb = ((d / name).stat().st_size / 1e6 for name in ("o.h5", "o.mcap"))
        rows.append({"stage": "MCAP / HDF5 size, images", "ratio": mcap_mb / h5_mb, "target": 1.1})
        print(
            f"size with images, {CYCLES} cycles: HDF5 {h5_mb:.1f} MB, MCAP {mcap_mb:.1f} MB, "
            f"ratio {mcap_mb / h5_mb:.2f} (target <= 1.1)",
            flush=True,
        )
        rows += _tracking_overhead(short, d)
        long = d / "highway-long.mcap"
        _repeat(short, long, 10)
        # The same job on the 10x recording: the rate once opening and closing the
        # files (tens of ms) is spread over a whole drive (for information; the
        # targets are those of the 200-cycle rows).
        for label, out in (("HDF5", d / "nl.h5"), ("MCAP", d / "nl.mcap")):
            r = _rate(long, out, False, repeats=2, cycles=10 * CYCLES)
            label = f"MCAP -> {label}, --no-image, {10 * CYCLES} cycles"
            rows.append({"stage": label, "cycles_per_s": r})
            print(f"{label:34s} {r:9.1f} {1e3 / r:9.2f}", flush=True)
        m_short = _peak_rss_mb(short, d / "ms.h5")
        m_long = _peak_rss_mb(long, d / "ml.h5")
        ratio = m_long / m_short
        rows.append(
            {
                "stage": "peak memory 10x / 1x",
                "ratio": ratio,
                "short_mb": m_short,
                "long_mb": m_long,
                "target": 1.2,
            }
        )
        print(
            f"peak memory, {CYCLES} vs {10 * CYCLES} cycles (HDF5 with images): "
            f"{m_short:.0f} MB vs {m_long:.0f} MB, ratio {ratio:.3f} (target <= 1.2)"
        )
    return rows
