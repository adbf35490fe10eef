import numpy as np
import pytest

from radarcli.compare.studies import StudyConfig, snapshot_study, snr_study
from radarcli.errors import UsageError


def test_snapshot_study_reproduces_the_papers_trend() -> None:
    s = snapshot_study(StudyConfig(trials=200, seed=3), (3, 15, 30), alphas=(0.5, 0.9))
    c3, c15, c30 = s.conventional
    assert c3 < 0.2  # paper: conventional MUSIC cannot separate 0/2 deg with 3 snapshots
    assert c3 < c15 <= c30
    assert c15 > 0.7
    assert all(p > c3 + 0.5 for p in s.proposed)  # proposed at N = 3 beats conventional at N = 3
    assert s.proposed[1] >= s.proposed[0]  # more averaging helps in a static scene


def test_study_is_reproducible_from_its_seed() -> None:
    a = snapshot_study(StudyConfig(trials=50, seed=7), (5,), alphas=(0.5,), cycles=5)
    b = snapshot_study(StudyConfig(trials=50, seed=7), (5,), alphas=(0.5,), cycles=5)
    c = snapshot_study(StudyConfig(trials=50, seed=8), (5,), alphas=(0.5,), cycles=5)
    assert a == b
    assert (a.conventional, a.proposed) != (c.conventional, c.proposed)


def test_single_source_rmse_is_near_the_cramer_rao_bound() -> None:
    cfg = StudyConfig(trials=400, seed=1, azimuth_deg=(5.0,))
    s = snr_study(cfg, (20.0, 30.0), snapshots=3, alphas=(0.9,), cycles=30)
    for curve in s.curves:
        rmse, crb = np.array(curve.rmse_deg), np.array(curve.crb_deg)
        assert np.all(rmse >= 0.8 * crb), curve.label  # no estimator beats the bound
        assert np.all(rmse <= 1.6 * crb), curve.label  # MUSIC is near-efficient for one wave
    conv, prop = s.curves
    assert prop.crb_snapshots == pytest.approx(3 * 1.9 / 0.1)
    assert prop.rmse_deg[0] < conv.rmse_deg[0] / 2  # averaging over ~57 snapshots


def test_rmse_falls_with_snr_for_the_proposed_method() -> None:
    s = snr_study(StudyConfig(trials=100, seed=2), (10.0, 30.0), alphas=(0.9,), cycles=20)
    prop = s.curves[1]
    assert prop.rmse_deg[1] < prop.rmse_deg[0]
    assert prop.resolved[1] > 0.9


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"trials": 0}, "--trials = 0"),
        ({"azimuth_deg": (1.0, 1.0)}, "--angles"),
        ({"num_channels": 2, "azimuth_deg": (0.0, 2.0)}, "K-1 = 1"),
        ({"spacing_wavelengths": 0.0}, "--spacing"),
    ],
)
def test_bad_study_options_are_usage_errors(kwargs: dict, text: str) -> None:
    with pytest.raises(UsageError, match=text):
        StudyConfig(**kwargs)


def test_bad_alpha_is_a_usage_error() -> None:
    with pytest.raises(UsageError, match="alpha"):
        snapshot_study(StudyConfig(trials=5), (3,), alphas=(1.0,))


@pytest.mark.slow
def test_snapshot_study_at_the_default_trial_count_matches_the_summary() -> None:
    s = snapshot_study(StudyConfig())
    conv = dict(zip(s.snapshots, s.conventional, strict=True))
    assert conv[3] < 0.12 and 0.8 < conv[15] < 0.95 and conv[30] > 0.97
    assert s.proposed[0] > 0.8 and s.proposed[2] > 0.98


def test_grid_free_estimators_resolve_the_coherent_pair() -> None:
    """Issue 13: --coherent, proposed N = 3, 30 cycles: ESPRIT / root-MUSIC >= 98% at 0.9."""
    for method in ("esprit", "root-music"):
        cfg = StudyConfig(trials=200, seed=5, coherent=True, method=method)
        s = snapshot_study(cfg, (3,), alphas=(0.8, 0.9))
        assert s.proposed[1] >= 0.98 and s.proposed[0] >= 0.95, method
        assert s.conventional[0] <= 0.1, method  # one coherent signal: rank one, no FB
    music = snapshot_study(StudyConfig(trials=200, seed=5, coherent=True), (3,), alphas=(0.9,))
    assert music.proposed[0] <= 0.9  # the spectral search merges the peaks


def test_one_cycle_root_music_study() -> None:
    """alpha = 0, one cycle of N = 3 (uncorrelated): unitary root-MUSIC resolves >= 85%."""
    cfg = StudyConfig(trials=300, seed=6, method="root-music")
    s = snapshot_study(cfg, (3,), alphas=(0.0,), cycles=1)
    assert s.proposed[0] >= 0.85
    with pytest.raises(UsageError, match="--method"):
        StudyConfig(method="capon")  # type: ignore[arg-type]
