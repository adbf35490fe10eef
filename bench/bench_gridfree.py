"""Issue 13: grid-free DOA (unitary ESPRIT, root-MUSIC), Capon loading, the order rule.

Speed: the DOA of the 10 detected bins of the DSP benchmark (``bench_dsp``: 256 bins,
K = 8, N = 3, alpha = 0.9, MDL), from the averaged covariances to the azimuths, per
estimator. Statistics (seeded Monte Carlo, 0 and 2 deg, K = 8, d = lambda/2 unless
said): the snapshot study with ``--coherent`` per estimator, one cycle of N = 3,
single-wave RMSE against the CRB, Capon's resolution, the order rule's right-L rates,
and the side-by-side scene.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from bench.bench_dsp import ALPHA, DETECTED, GRID, K, N, _adc_cycles, _rate
from radarcli import dsp
from radarcli.compare import studies


def _speed_rows() -> list[dict[str, Any]]:
    cycles = _adc_cycles(16)
    r_avg = None
    for a in cycles:
        x = dsp.snapshots(dsp.range_fft(a))
        r_avg = dsp.time_average(r_avg, dsp.unitary_sample_covariance(x), ALPHA)
    assert r_avg is not None
    R = np.ascontiguousarray(r_avg[DETECTED])
    n_eff = dsp.effective_snapshots(N, unitary=True, alpha=ALPHA)
    plan = dsp.DoaPlan(
        K, GRID, 0.5, unitary=True, method="music", sources="mdl", snapshots_effective=n_eff
    )
    lmax = plan.max_sources

    def esprit(i: int) -> Any:
        L = plan.num_sources(np.linalg.eigvalsh(R))
        return dsp.esprit(R, L, 0.5, max_sources=lmax)

    def root_music(i: int) -> Any:
        C, L = plan.quadratic_matrix(R)
        return dsp.root_music(plan.coefficients(C), L, 0.5, max_sources=lmax)

    rows = []
    for name, fn in (
        ("DOA of 10 bins: spectral MUSIC (estimate)", lambda i: plan.estimate(R)),
        ("DOA of 10 bins: unitary ESPRIT", esprit),
        ("DOA of 10 bins: root-MUSIC", root_music),
    ):
        rate = _rate(fn, 1000)
        rows.append({"stage": name, "cycles_per_s": rate, "target": ">= 3000"})
    return rows


def _study_rows() -> list[dict[str, Any]]:
    rows = []
    for method in ("music", "esprit", "root-music"):
        cfg = studies.StudyConfig(trials=500, coherent=True, method=method)
        s = studies.snapshot_study(cfg, (3, 15), alphas=(0.8, 0.9))
        rows.append(
            {
                "metric": f"coherent, proposed N=3 30 cycles, {method}: alpha 0.8 / 0.9",
                "value": list(s.proposed),
                "target": ">= 0.95 / 0.98 (ESPRIT, root-MUSIC)",
            }
        )
        one = studies.snapshot_study(
            studies.StudyConfig(trials=500, method=method), (3,), alphas=(0.0,), cycles=1
        )
        rows.append(
            {
                "metric": f"one cycle N=3 alpha 0 uncorrelated, {method}",
                "value": one.proposed[0],
                "target": ">= 0.85 (root-MUSIC)",
            }
        )
    for snr_db in (10.0, 20.0):
        cfg = studies.StudyConfig(trials=2000, seed=1, azimuth_deg=(3.0,), snr_db=snr_db)
        crb = studies._crb(cfg, snr_db, 64)
        for method in ("music", "esprit", "root-music"):
            rng = np.random.default_rng([1, int(snr_db)])
            x = studies.draw_snapshots(cfg, rng, 64, snr_db)
            c = studies.StudyConfig(
                trials=2000, seed=1, azimuth_deg=(3.0,), snr_db=snr_db, method=method
            )
            err = studies._errors(c, studies.estimate(c, dsp.unitary_sample_covariance(x), True))
            rows.append(
                {
                    "metric": f"one wave, 64 snapshots, {snr_db:g} dB, {method}: RMSE / sqrt(CRB)",
                    "value": studies._rmse(err) / crb,
                    "target": "<= 1.1 (root-MUSIC), <= 1.5 (ESPRIT)",
                }
            )
        rng = np.random.default_rng([1, int(snr_db)])
        R = dsp.unitary_sample_covariance(studies.draw_snapshots(cfg, rng, 64, snr_db))
        for shift in (1, 4):
            err = studies._errors(cfg, dsp.esprit(R, 1, 0.5, max_shift=shift))
            rows.append(
                {
                    "metric": f"one wave, 64 snapshots, {snr_db:g} dB, esprit max_shift={shift}: "
                    "RMSE / sqrt(CRB)",
                    "value": studies._rmse(err) / crb,
                    "target": "(the default, shifts 1..3, above)",
                }
            )
    return rows


def _capon_rows() -> list[dict[str, Any]]:
    cfg = studies.StudyConfig(trials=5000)
    rows = []
    for n in (15, 30):
        R = dsp.sample_covariance(studies.draw_snapshots(cfg, np.random.default_rng([0, n]), n, 30))
        w = np.linalg.eigvalsh(R)
        for label, load, extra in (
            ("new loading (0.01 x smallest supported eigenvalue)", 0.01, 0.0),
            ("unloaded", 0.0, 0.0),
            ("old loading (1e-3 x mean eigenvalue)", 0.0, 1e-3),
        ):
            plan = dsp.DoaPlan(
                8, cfg.grid_deg, 0.5, unitary=False, method="capon", sources=2, capon_loading=load
            )
            Rl = R + (extra * w.mean(axis=1))[:, None, None] * np.eye(8)
            az, _, _ = plan.estimate(Rl)
            p = float(studies._resolved(cfg, studies._errors(cfg, az)).mean())
            rows.append(
                {
                    "metric": f"Capon N={n} 30 dB, {label}",
                    "value": p,
                    "target": ">= 0.45 (N=15, new)",
                }
            )
    return rows


def _order_rows() -> list[dict[str, Any]]:
    rows = []
    cfg = studies.StudyConfig(trials=1000, snr_db=20.0)
    x = studies.draw_snapshots(cfg, np.random.default_rng([0, 64]), 64, 20.0)
    wu = np.linalg.eigvalsh(dsp.unitary_sample_covariance(x))
    wc = np.linalg.eigvalsh(dsp.sample_covariance(x))
    for rule in ("aic", "mdl"):
        rows.append(
            {
                "metric": f"{rule.upper()} right L, N=64 20 dB: unitary real form / "
                "unitary complex form (old) / conventional",
                "value": [
                    float(np.mean(dsp.estimate_num_sources(wu, 128, rule, real=True) == 2)),
                    float(np.mean(dsp.estimate_num_sources(wu, 128, rule) == 2)),
                    float(np.mean(dsp.estimate_num_sources(wc, 64, rule) == 2)),
                ],
                "target": "unitary close to conventional",
            }
        )
    coh = studies.StudyConfig(trials=1000, coherent=True, azimuth_deg=(0.0, -4.0))
    x = studies.draw_snapshots(coh, np.random.default_rng([0, 3]), 3, 30.0)
    w0 = np.linalg.eigvalsh(dsp.unitary_sample_covariance(x))
    L0 = dsp.estimate_num_sources(w0, 6, "mdl", real=True)
    rows.append(
        {
            "metric": "cycle 0 (6 real snapshots), 0/-4 deg coherent 30 dB: L histogram 0..7",
            "value": np.bincount(L0, minlength=8).tolist(),
            "target": "no spurious L = 7 (was the MDL answer)",
        }
    )
    return rows


def _scene_rows() -> list[dict[str, Any]]:
    from radarcli.compare.run import compare_recording
    from radarcli.pipeline_config import preset
    from radarcli.sim.run import simulate_to_file
    from radarcli.sim.scenario import load_scenario

    scen = load_scenario("side-by-side")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "side-by-side.mcap"
        simulate_to_file(scen, path, cycles=scen.cycles, seed=scen.seed)
        names = ("proposed", "proposed-esprit", "proposed-root-music")
        cmp = compare_recording(path, [preset(n) for n in names])
    for run in cmp.runs:
        t = run.truth
        assert t is not None
        rows.append(
            {
                "metric": f"side-by-side {run.name}: pairs resolved / azimuth RMSE (deg), "
                f"all / on the {t.common_object_cycles} object-cycles all three report",
                "value": [t.pair_resolution_rate, t.azimuth_rmse_deg, t.azimuth_rmse_common_deg],
                "target": "proposed-esprit >= 0.98, RMSE below proposed",
            }
        )
    rows += _seed_rows(scen, names)
    rows += _seed_rows(scen, names, warmup="normalized")
    two = load_scenario("two-sources")
    return rows + _seed_rows(two, names, 4) + _seed_rows(two, names, 4, warmup="normalized")


def _seed_rows(
    scen: Any, names: tuple[str, ...], seeds: int = 8, warmup: str = "first-cycle"
) -> list[dict[str, Any]]:
    """A scene's seeds 0..seeds-1 pooled: azimuth RMSE over all detections and over the
    object-cycles every pipeline reports (``compare``'s ``azimuth_rmse_common_deg``),
    with the pipelines' ``warmup``."""
    from radarcli.compare.run import compare_recording
    from radarcli.pipeline_config import apply_overrides, preset
    from radarcli.sim.run import simulate_to_file

    configs = [apply_overrides(preset(n), {"warmup": warmup}, "bench") for n in names]
    # per pipeline: [squared error sums, counts] over all matches and the common ones
    sums = {n: np.zeros((2, 2)) for n in names}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(seeds):
            path = Path(tmp) / f"s{seed}.mcap"
            simulate_to_file(scen, path, cycles=scen.cycles, seed=seed)
            for run in compare_recording(path, configs).runs:
                t = run.truth
                assert t is not None
                matched = sum(o.cycles_detected for o in t.objects)
                for k, (rmse, n) in enumerate(
                    (
                        (t.azimuth_rmse_deg, matched),
                        (t.azimuth_rmse_common_deg, t.common_object_cycles),
                    )
                ):
                    if n:
                        sums[run.name][k] += (n * rmse**2, n)
    return [
        {
            "metric": f"{scen.name} seeds 0-{seeds - 1} {n} warmup={warmup}: azimuth RMSE "
            "(deg) all / where every pipeline reports the object",
            "value": [float(np.sqrt(sq / c)) for sq, c in sums[n]],
            "target": "proposed-esprit below proposed",
        }
        for n in names
    ]


TI_FRAME = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "openradar-frames"
TI_TOML = (
    "carrier_hz = 77.42e9\nbandwidth_hz = 3.72e9\nchirp_duration_s = 62e-6\n"
    "chirp_period_s = 184e-6\nsample_rate_hz = 2.5e6\nsamples_per_chirp = 128\n"
    "chirps_per_cycle = 128\ncycle_period_s = 0.04\nnum_channels = 8\nfield_of_view_deg = 60.0\n"
    "array_model_error_db = -10.0\n"
)


def _ti_rows() -> list[dict[str, Any]]:
    """The real TI frame: the order rule's L at range bins 59-61 and 107, targets at 59-61."""
    from radarcli.capture.arrays import ArrayOptions
    from radarcli.capture.convert import record_capture
    from radarcli.io.recording import open_recording
    from radarcli.pipeline import Pipeline
    from radarcli.pipeline_config import apply_overrides, preset

    src = TI_FRAME / "tdm_mimo_2tx4rx_frame.npy"
    if not src.is_file():
        print(f"(real TI frame {src} not present: skipped)")
        return []
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        toml, path = Path(tmp) / "ti.toml", Path(tmp) / "ti.mcap"
        toml.write_text(TI_TOML)
        opts = ArrayOptions(axes="chirp,channel,sample", uint16_wrapped=True)
        record_capture([src], path, config_path=toml, array_options=opts)
        with open_recording(path) as rec:
            cyc = next(iter(rec.cycles()))
            res = rec.config.range_resolution_m
            exact = dataclasses.replace(rec.config, array_model_error_db=None)
            weak = apply_overrides(preset("proposed"), {"model_error_db": -20.0}, "bench")
            for label, radar, cfg in (
                ("proposed (the radar's floor, -10 dB)", rec.config, preset("proposed")),
                ("proposed, model_error_db = -20", rec.config, weak),
                ("proposed, no floor (as if calibrated)", exact, preset("proposed")),
            ):
                pipe = Pipeline(radar, cfg, image=False)
                out, _ = pipe.step(cyc.index, cyc.time_s, cyc.adc, pipe.initial_state())
                _, r = pipe.covariance(cyc.adc)
                n0 = pipe.snapshots_for(np.array([1]))
                n = pipe.snapshots_effective if n0 is None else float(n0[0])
                L = pipe.plan.num_sources(np.linalg.eigvalsh(r), n)
                b = np.rint(out.targets.range / res)
                rows.append(
                    {
                        "metric": f"real TI frame, {label}: L at bins 59/60/61, L at 107, "
                        "targets at 59-61",
                        "value": [
                            *L[59:62].tolist(),
                            int(L[107]),
                            int(np.sum((b >= 59) & (b <= 61))),
                        ],
                        "target": "<= 2 waves at bins 59-61",
                    }
                )
    return rows


def main() -> list[dict[str, Any]]:
    """Run everything, print one line per row, return the rows."""
    from bench.bench_dsp import machine_description

    print(f"machine: {machine_description()}")
    rows = _speed_rows()
    for r in rows:
        print(f"{r['stage']:52s} {r['cycles_per_s']:10.0f} /s   (target {r['target']})")
    more = _study_rows() + _capon_rows() + _order_rows() + _scene_rows() + _ti_rows()
    for r in more:
        v = r["value"]
        text = (
            f"{v:.4f}"
            if isinstance(v, float)
            else " / ".join(f"{x:.4f}" if isinstance(x, float) else str(x) for x in v)
        )
        print(f"{r['metric']:90s} {text}   ({r['target']})")
    return rows + more


if __name__ == "__main__":
    main()
