"""CFAR detection: thresholds, false-alarm rate, one detection per object."""

from __future__ import annotations

import numpy as np
import pytest

from radarcli.dsp.cfar import ca_threshold_factor, cfar_noise, detect, os_threshold_factor
from radarcli.errors import DspError


def test_ca_factor_gives_pfa_for_exponential_noise() -> None:
    # For CA-CFAR on exponential noise, Pfa = (1 + T/M)^-M exactly.
    m, pfa = 16, 1e-4
    t = ca_threshold_factor(m, pfa)
    assert (1 + t / m) ** (-m) == pytest.approx(pfa, rel=1e-9)


def test_os_factor_solves_its_equation() -> None:
    m, k, pfa = 16, 12, 1e-4
    t = os_threshold_factor(m, k, pfa)
    i = np.arange(k)
    assert np.prod((m - i) / (m - i + t)) == pytest.approx(pfa, rel=1e-6)


@pytest.mark.parametrize("kind", ["ca", "os"])
def test_false_alarm_rate_on_noise(kind: str) -> None:
    rng = np.random.default_rng(1)
    pfa = 1e-2
    n_fa = 0
    trials = 300
    for _ in range(trials):
        n_fa += len(detect(rng.exponential(1.0, 256), kind=kind, pfa=pfa, min_snr_db=-100))
    rate = n_fa / (trials * 256)
    # The local-maximum rule only removes alarms: the rate is at most pfa
    # (plus Monte Carlo spread), and not orders of magnitude below it.
    assert 0.2 * pfa < rate < 1.3 * pfa


def test_targets_detected_once_each_with_snr() -> None:
    rng = np.random.default_rng(2)
    p = rng.exponential(1.0, 256)
    # An object spread over three bins (window main lobe): one detection.
    p[60:63] += np.array([30.0, 100.0, 30.0])
    p[150] += 1000.0
    d = detect(p, min_snr_db=10)
    assert d.bins.tolist() == [61, 150]
    assert d.snr_db[1] == pytest.approx(30.0, abs=1.0)


def test_min_snr_and_first_bin() -> None:
    p = np.ones(128)
    p[5] = 1e4
    p[50] = 30.0  # 14.6 dB
    assert detect(p, first_bin=10, min_snr_db=10).bins.tolist() == [50]
    assert detect(p, first_bin=10, min_snr_db=20).bins.tolist() == []


def test_noise_estimate_of_flat_profile() -> None:
    assert np.allclose(cfar_noise(np.full(64, 3.0)), 3.0)
    assert np.allclose(cfar_noise(np.full(64, 3.0), kind="os"), 3.0)


def test_bad_input() -> None:
    with pytest.raises(DspError, match="non-finite"):
        detect(np.array([1.0, np.nan, 1.0, 1.0]))
    with pytest.raises(DspError, match="pfa"):
        ca_threshold_factor(16, 2.0)


def test_merge_detections_priority() -> None:
    from radarcli.dsp.cfar import Detections, merge_detections

    def dets(bins: list[int], snr: float) -> Detections:
        b = np.array(bins, dtype=np.int64)
        return Detections(b, np.full(b.size, 10.0), np.ones(b.size), np.full(b.size, snr))

    cycle = dets([40, 100], 15.0)
    averaged = dets([38, 41, 70], 30.0)  # 41 is the same object as 40; 38 is 2 bins away
    m = merge_detections(cycle, averaged)
    assert m.bins.tolist() == [38, 40, 70, 100]
    assert m.snr_db.tolist() == [30.0, 15.0, 30.0, 15.0]
    assert len(merge_detections(dets([], 0.0), dets([], 0.0))) == 0


@pytest.mark.parametrize("kind", ["ca", "os"])
def test_detect_rows_equals_detect_on_each_row(kind: str) -> None:
    from radarcli.dsp.cfar import detect_rows

    rng = np.random.default_rng(7)
    profiles = rng.exponential(1.0, (6, 128))
    profiles[1, [20, 40, 90]] += [300.0, 1000.0, 50.0]
    profiles[3, 6:126:12] += 500.0  # a crowded row: only the strongest max_detections stay
    profiles[3, 54] += 5000.0
    rows = detect_rows(profiles, kind=kind, min_snr_db=10, first_bin=4, max_detections=8)
    assert len(rows) == 6
    assert [int(b) for b in rows[1].bins] == [20, 40, 90]
    assert len(rows[3]) == 8 and 54 in rows[3].bins
    for p, got in zip(profiles, rows, strict=True):
        want = detect(p, kind=kind, min_snr_db=10, first_bin=4, max_detections=8)
        for field in ("bins", "power", "noise", "snr_db"):
            np.testing.assert_array_equal(getattr(got, field), getattr(want, field))
