"""Issue 13 in the pipeline: grid-free directions, the order rule in cycle 0, the real TI frame."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from radarcli.cli import main
from radarcli.compare.run import Comparison, compare_recording
from radarcli.io.recording import open_recording
from radarcli.pipeline import Pipeline
from radarcli.pipeline_config import PipelineConfig, apply_overrides, preset
from radarcli.radar import RadarConfig
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario


@pytest.fixture(scope="module")
def side_by_side(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The built-in scene with its own length and seed (40 cycles, seed 0), as in the issue."""
    scen = load_scenario("side-by-side")
    out = tmp_path_factory.mktemp("gridfree") / "side-by-side.mcap"
    simulate_to_file(scen, out, cycles=scen.cycles, seed=scen.seed)
    return out


@pytest.fixture(scope="module")
def compared(side_by_side: Path) -> Comparison:
    names = ("proposed", "proposed-esprit", "proposed-root-music")
    return compare_recording(side_by_side, [preset(n) for n in names])


def _truth(cmp: Comparison, name: str):  # type: ignore[no-untyped-def]
    run = next(r for r in cmp.runs if r.name == name)
    assert run.truth is not None
    return run.truth


def test_side_by_side_pairs_with_grid_free_directions(compared: Comparison) -> None:
    """Paper Fig. 7: both cars in every cycle, from cycle 0 on, and closer to the truth."""
    music = _truth(compared, "proposed")
    for name in ("proposed-esprit", "proposed-root-music"):
        t = _truth(compared, name)
        assert t.pair_resolution_rate is not None and t.pair_resolution_rate >= 0.98
        assert t.false_targets_per_cycle <= 0.05
    assert music.pair_resolution_rate is not None and music.pair_resolution_rate < 0.98
    # the reference: proposed 0.27 deg before the rank-aware order rule
    assert _truth(compared, "proposed-esprit").azimuth_rmse_deg < 0.27
    assert _truth(compared, "proposed-root-music").azimuth_rmse_deg < music.azimuth_rmse_deg
    # on the object-cycles all three detect (proposed misses vehicle2 in cycles 0-1,
    # which the grid-free ones resolve ~1 deg off), both are closer than proposed
    for name in ("proposed-esprit", "proposed-root-music"):
        t = _truth(compared, name)
        assert t.common_object_cycles == music.common_object_cycles < 80
        assert t.azimuth_rmse_common_deg < music.azimuth_rmse_common_deg


def test_cycle_zero_after_a_reset_has_the_supported_number_of_waves(side_by_side: Path) -> None:
    """6 real snapshots < K = 8 in cycle 0: two waves (MDL on all eigenvalues said 7)."""
    with open_recording(side_by_side) as rec:
        cycles = list(rec.cycles(stop=3))
        for name in ("proposed", "proposed-esprit"):
            pipe = Pipeline(rec.config, preset(name), image=False)
            state = pipe.initial_state()
            for c in cycles:
                result, state = pipe.step(c.index, c.time_s, c.adc, state)
                assert result.num_sources.tolist() == [2]
        esprit_az = np.sort(result.targets.azimuth)
    np.testing.assert_allclose(esprit_az, [-4.0, 0.0], atol=0.7)


def test_image_stays_the_music_spectrum(side_by_side: Path) -> None:
    with open_recording(side_by_side) as rec:
        cycles = list(rec.cycles(stop=4))
        images = {}
        for name in ("proposed", "proposed-esprit", "proposed-root-music"):
            pipe = Pipeline(rec.config, preset(name), image=True)
            state = pipe.initial_state()
            for c in cycles:
                result, state = pipe.step(c.index, c.time_s, c.adc, state)
            images[name] = result.image_db
    np.testing.assert_array_equal(images["proposed-esprit"], images["proposed"])
    np.testing.assert_array_equal(images["proposed-root-music"], images["proposed"])


def _ti_frame_waves(
    radar: RadarConfig, cyc: Any, config: PipelineConfig
) -> tuple[Any, Any, Pipeline]:
    """(L per range bin of the order rule, targets, pipeline) of the real frame's cycle."""
    pipe = Pipeline(radar, config, image=True)
    result, _ = pipe.step(cyc.index, cyc.time_s, cyc.adc, pipe.initial_state())
    _, r = pipe.covariance(cyc.adc)
    n0 = pipe.snapshots_for(np.array([1]))
    n = pipe.snapshots_effective if n0 is None else float(n0[0])
    return pipe.plan.num_sources(np.linalg.eigvalsh(r), n), result.targets, pipe


def test_real_ti_frame_waves_at_bins_59_to_61(ti_frame_recording: Path) -> None:
    """The uncalibrated TI array: MDL said 6-7 waves at range bins 59-61 (Capon shows two).

    The recording's radar config says the array is uncalibrated (``array_model_error_db
    = -10``, what ``record`` sets for TI raw captures), so the proposed preset's order rule
    takes that floor: at most 2 waves in each of the three bins and one at the strong
    single reflector of bin 107, whose second unitary-domain eigenvalue (-15.5 dB) is the
    forward-backward mirror of the miscalibrated array. A pipeline TOML's own
    ``model_error_db`` wins; without a floor MDL counts the model-error eigenvalues.
    """
    with open_recording(ti_frame_recording) as rec:
        radar, cyc = rec.config, next(iter(rec.cycles()))
    assert radar.array_model_error_db == -10.0
    res_m = radar.range_resolution_m
    L, targets, pipe = _ti_frame_waves(radar, cyc, preset("proposed"))
    assert pipe.config.model_error_db == -10.0  # resolved from the radar, in the outputs
    assert L[59:62].tolist() == [2, 2, 2] and L[107] == 1
    bins = np.rint(targets.range / res_m)
    assert int(np.sum((bins >= 59) & (bins <= 61))) <= 2
    weaker = apply_overrides(preset("proposed"), {"model_error_db": -20.0}, "test")
    L20, _, pipe20 = _ti_frame_waves(radar, cyc, weaker)
    assert pipe20.config.model_error_db == -20.0
    assert L20[59:62].tolist() == [3, 3, 4] and L20[107] == 2
    exact = dataclasses.replace(radar, array_model_error_db=None)  # as if calibrated
    L0, _, pipe0 = _ti_frame_waves(exact, cyc, preset("proposed"))
    assert pipe0.config.model_error_db is None
    assert L0[59:62].tolist() == [6, 7, 7]


def test_bad_method_in_a_pipeline_toml_is_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "mine.toml"
    bad.write_text('preset = "proposed"\nmethod = "sage"\n')
    r = CliRunner().invoke(
        main, ["process", "x.mcap", "-o", str(tmp_path / "o.h5"), "--pipeline", str(bad)]
    )
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1
    assert str(bad) in lines[0] and "method = 'sage'" in lines[0] and "esprit" in lines[0]


@pytest.mark.parametrize("name", ["proposed-esprit", "proposed-root-music"])
def test_blocks_give_the_same_targets(side_by_side: Path, name: str) -> None:
    """Every bin on its own: blocks of 1 or 16 cycles (a gap inside) give the same bits."""
    from radarcli.process import run_pipeline

    with open_recording(side_by_side) as rec:
        cycles = [c for c in rec.cycles(stop=24) if not 9 <= c.index < 11]
        pipe = Pipeline(rec.config, preset(name), image=False)
    one = [r for r, _, _ in run_pipeline(pipe, iter(cycles), block_cycles=1)]
    many = [r for r, _, _ in run_pipeline(pipe, iter(cycles), block_cycles=16)]
    assert sum(len(r.targets) for r in one) >= 2 * len(one) - 2
    for a, b in zip(one, many, strict=True):
        np.testing.assert_array_equal(a.num_sources, b.num_sources)
        for field in ("range", "azimuth", "power", "snr", "radial_velocity"):
            np.testing.assert_array_equal(getattr(a.targets, field), getattr(b.targets, field))
