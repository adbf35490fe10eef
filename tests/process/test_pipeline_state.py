"""Time averaging is carried correctly: split processing equals whole, resets on gaps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radarcli.io.recording import open_recording
from radarcli.pipeline import Pipeline, warmup_snapshots
from radarcli.pipeline_config import apply_overrides, preset
from radarcli.process import run_pipeline
from radarcli.products import TRACK_FIELDS


def _results(rec_path: Path, name: str, split: int | None) -> list:
    with open_recording(rec_path) as rec:
        pl = Pipeline(rec.config, preset(name))
        if split is None:
            return [r for r, _, _ in run_pipeline(pl, rec.cycles())]
        first = list(run_pipeline(pl, rec.cycles(stop=split)))
        state = first[-1][2]
    # A fresh reader and a fresh pipeline: only the state value crosses over.
    with open_recording(rec_path) as rec:
        pl2 = Pipeline(rec.config, preset(name))
        second = list(run_pipeline(pl2, rec.cycles(start=split), state))
    return [r for r, _, _ in first] + [r for r, _, _ in second]


@pytest.mark.parametrize("name", ["proposed", "conventional"])
def test_split_equals_whole(scenes: dict[str, Path], name: str) -> None:
    rec = scenes["side-by-side"]
    whole = _results(rec, name, None)
    split = _results(rec, name, 23)
    assert len(whole) == len(split) == 60
    for a, b in zip(whole, split, strict=True):
        assert a.index == b.index
        np.testing.assert_array_equal(a.image_db, b.image_db)
        np.testing.assert_array_equal(a.targets.azimuth, b.targets.azimuth)
        np.testing.assert_array_equal(a.targets.range, b.targets.range)
        np.testing.assert_array_equal(a.targets.track_id, b.targets.track_id)
        _same_tracks(a.tracks, b.tracks)
    # The tracks carried across the split: the cars keep their ids.
    assert len(whole[-1].tracks) >= 2 and any(
        r.targets.track_id.max(initial=-1) >= 0 for r in whole
    )


def test_gap_resets_average(scenes: dict[str, Path]) -> None:
    with open_recording(scenes["two-sources"]) as rec:
        pl = Pipeline(rec.config, preset("proposed"), image=False)
        cycles = list(rec.cycles(stop=6))
    st = pl.initial_state()
    for c in cycles[:3]:
        res, st = pl.step(c.index, c.time_s, c.adc, st)
        assert not res.reset
    assert st.cycles_averaged == 3
    # Cycle 5 after cycle 2: index jump and a time gap of 3 periods -> reset.
    c = cycles[5]
    res, st2 = pl.step(c.index, c.time_s, c.adc, st)
    assert res.reset and st2.cycles_averaged == 1 and st2.resets == 1
    # After a reset the average is this cycle's covariance alone.
    _, r_new = pl.covariance(c.adc)
    np.testing.assert_allclose(st2.covariance, r_new)


def test_warmup_snapshots() -> None:
    assert warmup_snapshots(6, 0.9, 1) == 6
    # Two cycles: weights 0.9 and 0.1 -> n / 0.82.
    assert warmup_snapshots(6, 0.9, 2) == pytest.approx(6 / 0.82)
    assert warmup_snapshots(6, 0.9, 10_000) == pytest.approx(6 * 1.9 / 0.1)
    assert warmup_snapshots(3, 0.0, 50) == 3
    # Normalized: weights 0.9 / 1.9 and 1 / 1.9 -> n 1.9^2 / 1.81, the same limit.
    assert warmup_snapshots(6, 0.9, 2, "normalized") == pytest.approx(6 * 1.9**2 / 1.81)
    assert warmup_snapshots(6, 0.9, 1, "normalized") == 6
    assert warmup_snapshots(6, 0.9, 10_000, "normalized") == pytest.approx(6 * 1.9 / 0.1)


def test_normalized_warmup_split_equals_whole_and_lowers_the_rmse(
    scenes: dict[str, Path],
) -> None:
    """warmup = "normalized": a split with the state equals the whole; on side-by-side
    (seed 11) the proposed pipeline's azimuth RMSE over cycles 2-19, where the first
    cycle still weighs 0.9^c in eq. 23, drops by 10% (0.191 -> 0.172 deg)."""
    cfg = apply_overrides(preset("proposed"), {"warmup": "normalized"}, "test")
    with open_recording(scenes["side-by-side"]) as rec:
        radar, cycles = rec.config, list(rec.cycles(stop=20))
    rms, azimuths = {}, []
    for name, c in (("first-cycle", preset("proposed")), ("normalized", cfg)):
        pl = Pipeline(radar, c, image=False)
        st, errs = pl.initial_state(), []
        for j, cyc in enumerate(cycles):
            res, st = pl.step(cyc.index, cyc.time_s, cyc.adc, st)
            azimuths.append(res.targets.azimuth)
            truth = np.array([o.azimuth_deg for o in cyc.truth or []])
            if j >= 2:
                errs += [float(np.min(np.abs(truth - az))) for az in res.targets.azimuth]
        rms[name] = float(np.sqrt(np.mean(np.square(errs))))
    assert rms["normalized"] < 0.95 * rms["first-cycle"], rms
    # Cycle by cycle, a fresh pipeline from cycle 7 with the state: the same numbers.
    pl = Pipeline(radar, cfg, image=False)
    st = pl.initial_state()
    for cyc in cycles[:7]:
        _, st = pl.step(cyc.index, cyc.time_s, cyc.adc, st)
    assert st.cycles_averaged == 7
    pl2 = Pipeline(radar, cfg, image=False)
    for j, cyc in enumerate(cycles[7:], start=7):
        res, st = pl2.step(cyc.index, cyc.time_s, cyc.adc, st)
        np.testing.assert_array_equal(res.targets.azimuth, azimuths[20 + j])


def test_no_image_gives_same_targets(scenes: dict[str, Path]) -> None:
    with open_recording(scenes["side-by-side"]) as rec:
        cycles = list(rec.cycles(stop=15))
        a = Pipeline(rec.config, preset("proposed"), image=True)
        b = Pipeline(rec.config, preset("proposed"), image=False)
    sa, sb = a.initial_state(), b.initial_state()
    for c in cycles:
        ra, sa = a.step(c.index, c.time_s, c.adc, sa)
        rb, sb = b.step(c.index, c.time_s, c.adc, sb)
        assert rb.image_db is None and ra.image_db is not None
        # The scene's field of view (+-60 deg) sets the grid: 1201 angles by 0.1 deg.
        assert ra.image_db.shape == (256, 1201) and ra.image_db.dtype == np.float32
        np.testing.assert_array_equal(ra.targets.azimuth, rb.targets.azimuth)


def test_image_peak_at_vehicle(scenes: dict[str, Path]) -> None:
    """The radar image (Fig. 6/7) peaks at the vehicles' range bin and azimuths."""
    with open_recording(scenes["side-by-side"]) as rec:
        pl = Pipeline(rec.config, preset("proposed"))
        results = [r for r, _, _ in run_pipeline(pl, rec.cycles(stop=20))]
        res_m = rec.config.range_resolution_m
    img = results[-1].image_db
    assert img is not None
    b, _ = np.unravel_index(np.argmax(img), img.shape)
    assert abs(b * res_m - 50.0) <= res_m
    az = pl.azimuth_deg
    row = img[b]
    # Two local maxima near 0 and -4 deg, a dip between them.
    i0, i4, imid = (int(np.argmin(np.abs(az - v))) for v in (0.0, -4.0, -2.0))
    assert row[imid] < min(row[i0 - 5 : i0 + 6].max(), row[i4 - 5 : i4 + 6].max()) - 3.0


def _same_results(a: list, b: list) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.index == y.index and x.reset == y.reset
        np.testing.assert_array_equal(x.detected_bins, y.detected_bins)
        np.testing.assert_array_equal(x.num_sources, y.num_sources)
        if x.image_db is None:
            assert y.image_db is None
        else:
            np.testing.assert_array_equal(x.image_db, y.image_db)
        for field in ("cycle", "time", "range", "azimuth", "x", "y", "power", "snr", "track_id"):
            np.testing.assert_array_equal(getattr(x.targets, field), getattr(y.targets, field))
        _same_tracks(x.tracks, y.tracks)


def _same_tracks(a, b) -> None:  # type: ignore[no-untyped-def]
    for field in TRACK_FIELDS:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


@pytest.mark.parametrize("image", [True, False])
@pytest.mark.parametrize("name", ["proposed", "conventional"])
def test_block_size_does_not_change_results(
    scenes: dict[str, Path], name: str, image: bool
) -> None:
    # Blocks only share the per-call cost: every bin of every cycle is computed on
    # its own, so 1, 5 or 64 cycles per block give bit-identical products and
    # states, also with a gap (reset) inside a block.
    with open_recording(scenes["side-by-side"]) as rec:
        cycles = [c for c in rec.cycles(stop=40) if not 12 <= c.index < 15]
        pl = Pipeline(rec.config, preset(name), image=image)
    runs = {}
    for size in (1, 5, 64):
        out = list(run_pipeline(pl, iter(cycles), block_cycles=size))
        runs[size] = out
    one = [r for r, _, _ in runs[1]]
    assert sum(r.reset for r in one) == (1 if name == "proposed" else 0)
    # the scene has targets: two cars for the proposed pipeline; one per cycle for the
    # conventional one (issue 13: its 3 complex snapshots of one signal per cycle support one
    # wave; the old order rule counted the zero eigenvalues as waves and gave it a second)
    targets = sum(len(r.targets) for r in one)
    assert targets > len(one) if name == "proposed" else targets >= len(one)
    for size in (5, 64):
        _same_results(one, [r for r, _, _ in runs[size]])
        for (_, _, s1), (_, _, s2) in zip(runs[1], runs[size], strict=True):
            assert (s1.last_index, s1.cycles_averaged, s1.resets) == (
                s2.last_index,
                s2.cycles_averaged,
                s2.resets,
            )
            if s1.covariance is None:
                assert s2.covariance is None
            else:
                np.testing.assert_array_equal(s1.covariance, s2.covariance)


def test_bad_cycle_in_a_block_fails_after_the_good_ones(scenes: dict[str, Path]) -> None:
    import dataclasses

    from radarcli.errors import RecordingError

    with open_recording(scenes["two-sources"]) as rec:
        cycles = list(rec.cycles(stop=6))
        pl = Pipeline(rec.config, preset("proposed"), image=False)
    bad = dataclasses.replace(cycles[3], adc=cycles[3].adc[:, :, :-1])
    seen = []
    with pytest.raises(RecordingError, match="does not match the radar config"):
        for res, _, _ in run_pipeline(pl, iter([*cycles[:3], bad, *cycles[4:]]), block_cycles=8):
            seen.append(res.index)
    assert seen == [0, 1, 2]


_REAL7 = """
name = "real7"
description = "real ADC, K = 7, 200 samples -> 100 range bins (not a multiple of 16)"
cycles = 30
seed = 3

[radar]
samples_per_chirp = 200
num_channels = 7
chirps_per_cycle = 4
adc_kind = "real"

[host]
speed_mps = 10.0

[[vehicle]]
id = "a"
x_m = 30.0
y_m = 0.0
vx_mps = 8.0
rcs_dbsm = 10.0
amplitude = "per-cycle"

[[vehicle]]
id = "b"
x_m = 45.0
y_m = 3.0
vx_mps = 12.0
rcs_dbsm = 10.0
amplitude = "per-cycle"
"""


@pytest.mark.parametrize("name", ["proposed", "capon"])
def test_block_size_does_not_change_results_real_adc_odd_sizes(tmp_path: Path, name: str) -> None:
    # 100 bins and K = 7: a bin's position in the DOA's 16-row BLAS chunks changes
    # with the block size, which is what the chunking has to make immaterial.
    from radarcli.sim.run import simulate_to_file
    from radarcli.sim.scenario import load_scenario

    toml = tmp_path / "real7.toml"
    toml.write_text(_REAL7)
    rec_path = tmp_path / "real7.mcap"
    simulate_to_file(load_scenario(toml), rec_path)
    with open_recording(rec_path) as rec:
        assert rec.config.num_range_bins == 100 and rec.config.adc_kind == "real"
        cycles = list(rec.cycles())
        pl = Pipeline(rec.config, preset(name), image=True)
    one = [r for r, _, _ in run_pipeline(pl, iter(cycles), block_cycles=1)]
    assert sum(len(r.targets) for r in one) >= len(one)
    for size in (3, 16):
        _same_results(one, [r for r, _, _ in run_pipeline(pl, iter(cycles), block_cycles=size)])


def test_a_block_holds_one_dtype(scenes: dict[str, Path]) -> None:
    # Precision follows the samples: a cycle of another dtype starts a new block
    # instead of promoting its neighbours.
    import dataclasses

    with open_recording(scenes["two-sources"]) as rec:
        cycles = list(rec.cycles(stop=12))
        pl = Pipeline(rec.config, preset("proposed"), image=True)
    assert cycles[0].adc.dtype == np.complex64
    mixed = [
        dataclasses.replace(c, adc=c.adc.astype(np.complex128)) if c.index in (4, 5, 9) else c
        for c in cycles
    ]
    one = [r for r, _, _ in run_pipeline(pl, iter(mixed), block_cycles=1)]
    _same_results(one, [r for r, _, _ in run_pipeline(pl, iter(mixed), block_cycles=8)])
    assert one[4].image_db.dtype == np.float32


def test_block_size_from_the_memory_budget(scenes: dict[str, Path]) -> None:
    import dataclasses

    from radarcli.pipeline import BLOCK_BYTES

    with open_recording(scenes["two-sources"]) as rec:
        radar = rec.config
    small_img = Pipeline(radar, preset("proposed"), image=True)
    small = Pipeline(radar, preset("proposed"), image=False)
    assert 1 <= small_img.block_cycles <= 16 and 1 <= small.block_cycles <= 64
    # A TI frame of 128 chirps x 8 channels x 512 samples: a block of one cycle.
    big = dataclasses.replace(
        radar, chirps_per_cycle=128, samples_per_chirp=512, sample_rate_hz=20e6, chirp_period_s=4e-5
    )
    pl = Pipeline(big, preset("proposed"), image=True)
    assert pl.block_cycles == 1 and pl.bytes_per_cycle() > BLOCK_BYTES / 2


def test_run_pipeline_arguments(scenes: dict[str, Path]) -> None:
    with open_recording(scenes["two-sources"]) as rec:
        pl = Pipeline(rec.config, preset("proposed"), image=False)
    with pytest.raises(ValueError, match="block_cycles"):
        run_pipeline(pl, iter([]), block_cycles=0)  # raised at the call, not at next()
    st = pl.initial_state()
    n, k, s = pl.adc_shape
    assert pl.step_block([], [], np.zeros((0, n, k, s), np.complex64), st) == ([], [])
