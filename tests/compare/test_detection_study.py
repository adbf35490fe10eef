"""The detection study: per-element SNR, pipeline Pd against the ideal detector, measured Pfa."""

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from radarcli import dsp
from radarcli.cli import main
from radarcli.compare import detection_study as ds
from radarcli.compare import plots, report
from radarcli.errors import UsageError
from radarcli.pipeline_config import preset
from radarcli.sim.synth import synthesize_cycle

DOC = Path(__file__).parents[2] / "docs" / "compare-json.md"


@pytest.fixture(scope="module")
def reduced() -> ds.DetectionStudy:
    """Both target models at the ideal's SNR for Pd 0.9 and 1.5 dB above, pfa 1e-3."""
    cfg = ds.DetectionStudyConfig(
        pipeline=preset("proposed"),
        pfa=1e-3,
        cycles=400,
        seed=1,
        snr_offsets_db=(0.0, ds.MAX_SNR_LOSS_DB),
        noise_cells=1_000_000,
    )
    return ds.detection_study(cfg)


def _measured_snr_db(swerling: int, snr_db: float, cycles: int) -> tuple[float, float]:
    """Per-element SNR (dB) measured on simulated cycles, and the chirp-to-chirp correlation."""
    radar = ds.study_radar()
    b0 = 40
    r = b0 * radar.range_resolution_m
    scene = ds.target_scene(radar, r, ds.rcs_for_snr_dbsm(radar, "hann", r, snr_db), swerling)
    scat = scene.scatterers(0.0, max_range_m=radar.max_range_m)
    rng = np.random.default_rng(3)
    adc = np.stack([synthesize_cycle(radar, scat, rng) for _ in range(cycles)])
    cube = dsp.range_fft(adc, window="hann").astype(np.complex128)  # (C, N, K, bins)
    far = np.r_[5:30, 50:120]
    noise = np.mean(np.abs(cube[..., far]) ** 2)
    x = cube[..., b0]
    if swerling == 0:
        signal = np.abs(x.mean()) ** 2  # static, at azimuth 0: the same phase everywhere
    else:
        signal = np.mean(np.abs(x) ** 2) - noise
    c = x[:, 0, :] * np.conj(x[:, 1, :])  # chirp 0 against chirp 1, every channel
    rho = np.abs(c.mean()) / np.sqrt(np.mean(np.abs(x[:, 0]) ** 2) * np.mean(np.abs(x[:, 1]) ** 2))
    return 10 * math.log10(signal / noise), float(rho)


def test_per_element_snr_is_after_the_windowed_range_fft() -> None:
    radar = ds.study_radar()
    r = 40 * radar.range_resolution_m
    hann = ds.per_element_snr_db(radar, "hann", r, 10.0)
    rect = ds.per_element_snr_db(radar, "boxcar", r, 10.0)
    assert rect - hann == pytest.approx(10 * math.log10(1.5), abs=0.01)  # Hann ENBW 1.5 bins
    # the simulator's reference: rectangular window, snr_ref_db at ref_range_m
    ref = ds.per_element_snr_db(radar, "boxcar", radar.ref_range_m, radar.ref_rcs_dbsm)
    assert ref == pytest.approx(radar.snr_ref_db)
    rcs = ds.rcs_for_snr_dbsm(radar, "hann", r, -7.25)
    assert ds.per_element_snr_db(radar, "hann", r, rcs) == pytest.approx(-7.25)


def test_per_element_snr_is_what_the_simulator_delivers() -> None:
    # constant: |mean of 4800 looks|^2, 0.2 % (0.01 dB) standard error at 20 dB
    got, _ = _measured_snr_db(0, 20.0, 200)
    assert got == pytest.approx(20.0, abs=0.05)
    # per cycle: an exponential power, 1.6 % (0.07 dB) standard error over 4000 cycles
    got, rho = _measured_snr_db(1, 10.0, 4000)
    assert got == pytest.approx(10.0, abs=0.25)
    assert rho > 0.85  # coherent over the chirps of a cycle: 10 / (10 + 1) at 10 dB


def test_pipeline_needs_at_most_1p5_db_more_than_the_ideal(reduced: ds.DetectionStudy) -> None:
    assert len(reduced.curves) == 2
    for c in reduced.curves:
        assert c.pd_ideal[0] == pytest.approx(ds.PD_REFERENCE, abs=1e-5)
        assert c.pd_ideal[1] > 0.97
        # monotone Pd: reaching 0.9 at ideal + 1.5 dB is the requirement itself
        assert c.pd[1] >= ds.PD_REFERENCE, c
        assert 0.6 < c.pd[0] < 0.97, c  # and the pipeline is no better than ideal by far
        assert c.loss_ok
        # the loss budget: splitting pfa and the CFAR each cost SNR, a few tenths of a dB
        assert 0.1 < c.ideal_split_snr_at_pd90_db - c.ideal_snr_at_pd90_db < 0.4
        assert 0.1 < c.cfar_model_snr_at_pd90_db - c.ideal_split_snr_at_pd90_db < 0.4
    assert reduced.snr_loss_ok


def test_measured_pfa_is_within_a_factor_2(reduced: ds.DetectionStudy) -> None:
    s = reduced
    assert s.pfa_configured == 1e-3 and s.pfa_per_test == 5e-4
    assert s.noise_cells >= 1_000_000
    assert 0.5 < s.pfa_ratio < 2.0 and s.pfa_ok
    assert abs(s.pfa_measured - 1e-3) < 4 * s.pfa_measured_stderr + 2e-4
    for t in s.tests:
        assert 0.5 < s.pfa_measured_per_test[t] / s.pfa_per_test < 2.0
    # one cycle's map: the shifted gamma is exact, so the threshold gives pfa/2 exactly
    assert s.pfa_model_per_test["cycle"] == pytest.approx(5e-4, rel=1e-3)
    assert s.looks == pytest.approx(57.0)


@pytest.mark.slow
def test_full_study_meets_issue_11_at_pfa_1e5() -> None:
    s = ds.detection_study(ds.DetectionStudyConfig(pipeline=preset("proposed"), pfa=1e-5))
    for c in s.curves:
        assert c.loss_at_pd90_db <= ds.MAX_SNR_LOSS_DB, c
    assert s.pfa_ok, s.pfa_measured


def test_snr_at_pd_interpolates_a_monotone_probit() -> None:
    snr = (0.0, 1.0, 2.0, 3.0)
    assert math.isnan(ds.snr_at_pd(snr, (0.1, 0.2, 0.5, 0.8), 100))  # never reaches 0.9
    assert math.isnan(ds.snr_at_pd(snr, (0.95, 0.96, 0.99, 1.0), 100))  # starts above it
    x = ds.snr_at_pd(snr, (0.5, 0.8, 0.95, 1.0), 100)
    assert 1.0 < x < 2.0
    # a Monte Carlo dip is pooled, not taken as the crossing
    assert ds.snr_at_pd(snr, (0.5, 0.91, 0.85, 0.99), 100) > 1.0


def test_pipeline_hits_are_reproducible() -> None:
    from radarcli.pipeline import Pipeline

    radar = ds.study_radar()
    pipe = Pipeline(radar, preset("proposed"), image=False)
    r = 40 * radar.range_resolution_m
    scene = ds.target_scene(radar, r, ds.rcs_for_snr_dbsm(radar, "hann", r, -9.0), 1)
    a = ds.pipeline_hits(pipe, scene, np.random.default_rng(4), 5, 30, 40)
    b = ds.pipeline_hits(pipe, scene, np.random.default_rng(4), 5, 30, 40)
    assert a.shape == (30,) and np.array_equal(a, b)


def test_bad_config_is_a_usage_error() -> None:
    with pytest.raises(UsageError, match="--swerling"):
        ds.DetectionStudyConfig(pipeline=preset("proposed"), swerling=(2,))
    with pytest.raises(UsageError, match="--pfa"):
        ds.DetectionStudyConfig(pipeline=preset("proposed"), pfa=0.5)
    with pytest.raises(UsageError, match="not both"):
        ds.DetectionStudyConfig(pipeline=preset("proposed"), snr_db=(1.0,), snr_offsets_db=(0.0,))


def test_report_and_plot(reduced: ds.DetectionStudy, tmp_path: Path) -> None:
    text = report.format_detection_study(reduced)
    assert "Swerling 0" in text and "Swerling 1" in text and "NOT MET" not in text
    assert "looks 57.0" in text
    path = plots.plot_detection_study(reduced, tmp_path)
    assert path.name == "study_detection.png" and path.read_bytes()[:4] == b"\x89PNG"


def _keys(obj: Any, out: set[str]) -> set[str]:
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.add(k)
            if k != "detection_config":  # the pipeline's table: documented in process.md
                _keys(v, out)
    elif isinstance(obj, list):
        for v in obj:
            _keys(v, out)
    return out


def test_cli_json_is_documented() -> None:
    args = ["compare", "--study", "detection", "--swerling", "1", "--pfa", "1e-2"]
    args += ["--trials", "60", "--snr", "-10,-8", "--noise-cells", "20000", "--json"]
    r = CliRunner().invoke(main, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    obj = json.loads(r.output)
    assert obj["schema_version"] == 1 and obj["kind"] == "study" and obj["study"] == "detection"
    assert obj["pfa_configured"] == 1e-2 and obj["detection_config"]["pfa"] == 1e-2
    assert obj["cycles"] == 60 and obj["seed"] == 0 and obj["looks"] == pytest.approx(57.0)
    (curve,) = obj["curves"]
    assert curve["swerling"] == 1 and curve["snr_db"] == [-10.0, -8.0]
    assert len(curve["pd"]) == len(curve["pd_ideal"]) == 2
    for key in ("snr_at_pd90_db", "ideal_snr_at_pd90_db", "pfa_measured"):
        assert key in curve or key in obj
    documented = set(re.findall(r"`([a-z0-9_]+)`", DOC.read_text(encoding="utf-8")))
    missing = _keys(obj, set()) - documented
    assert not missing, sorted(missing)


@pytest.mark.parametrize(
    ("args", "text"),
    [
        (["--pipeline", "proposed", "--pipeline", "bf"], "at most one --pipeline"),
        (["--swerling", "2"], "--swerling"),
    ],
)
def test_cli_usage_errors(args: list[str], text: str) -> None:
    r = CliRunner().invoke(main, ["compare", "--study", "detection", *args])
    assert r.exit_code == 2 and text in r.output, r.output


def test_other_studies_still_take_no_pipeline() -> None:
    r = CliRunner().invoke(main, ["compare", "--study", "snr", "--pipeline", "proposed"])
    assert r.exit_code == 2 and "takes no --pipeline" in r.output
