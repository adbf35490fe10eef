"""Issue 11's numbers on the built-in scenes: detection in range x azimuth, one target per object,
radial velocity, the full field of view, and real TI data.

Each scene is simulated with the built-in seed and length the issue measured
(``highway``: seed 0, 60 cycles; the others: their scenario defaults, seed 0)
and compared against its ground truth with the default presets.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radarcli.compare.run import Comparison, compare_recording
from radarcli.io.recording import open_recording
from radarcli.pipeline import Pipeline
from radarcli.pipeline_config import preset
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario


def _simulate(tmp: Path, name: str, cycles: int | None = None) -> Path:
    scen = load_scenario(name)
    out = tmp / f"{name}.mcap"
    simulate_to_file(scen, out, cycles=cycles or scen.cycles, seed=0)
    return out


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Comparison]:
    tmp = tmp_path_factory.mktemp("detection-scenes")
    configs = [preset("conventional"), preset("proposed")]
    lengths = {"highway": 60, "side-by-side": None, "overtake": None, "two-sources": None}
    return {
        name: compare_recording(_simulate(tmp, name, n), configs) for name, n in lengths.items()
    }


def _truth(cmp: Comparison, pipeline: str):  # type: ignore[no-untyped-def]
    run = next(r for r in cmp.runs if r.name == pipeline)
    assert run.truth is not None
    return run.truth


def _rates(cmp: Comparison, pipeline: str) -> dict[str, float]:
    return {o.object_id: o.detection_rate for o in _truth(cmp, pipeline).objects}


def test_highway_car_ahead_found_by_both_pipelines(compared: dict[str, Comparison]) -> None:
    """Paper Fig. 6: both methods find the vehicle ahead (was 7 % of cycles with a 1-D CFAR)."""
    hw = compared["highway"]
    assert _rates(hw, "conventional")["ahead"] >= 0.95
    assert _rates(hw, "proposed")["ahead"] >= 0.95


def test_highway_proposed_finds_every_car(compared: dict[str, Comparison]) -> None:
    """Beside the guard rails, 90 m away (left-lane: was 0 %), and the truck."""
    rates = _rates(compared["highway"], "proposed")
    assert set(rates) == {"ahead", "left-lane", "truck-right"}
    assert min(rates.values()) >= 0.85, rates


@pytest.mark.parametrize("scene", ["side-by-side", "overtake", "highway"])
def test_one_target_per_object(compared: dict[str, Comparison], scene: str) -> None:
    assert _truth(compared[scene], "proposed").duplicate_targets_per_cycle <= 0.1


@pytest.mark.parametrize(("scene", "before"), [("side-by-side", 0.07), ("two-sources", 0.20)])
def test_false_targets_no_more_than_before(
    compared: dict[str, Comparison], scene: str, before: float
) -> None:
    """False targets per cycle of the proposed pipeline at commit 70d62aa (1-D CFAR)."""
    assert _truth(compared[scene], "proposed").false_targets_per_cycle <= before + 1e-9


@pytest.mark.parametrize("scene", ["side-by-side", "overtake"])
def test_radial_velocity_rmse(compared: dict[str, Comparison], scene: str) -> None:
    truth = _truth(compared[scene], "proposed")
    assert truth.radial_velocity_rmse_mps <= 0.5
    for o in truth.objects:
        assert o.radial_velocity_rmse_mps <= 0.5, o.object_id


def test_paper_contrast_stays(compared: dict[str, Comparison]) -> None:
    """Detection is shared; the DOA still separates the pipelines (paper Fig. 7)."""
    sbs = compared["side-by-side"]
    assert _truth(sbs, "proposed").pair_resolution_rate >= 0.9
    assert _truth(sbs, "conventional").pair_resolution_rate <= 0.2


def test_guard_rails_still_arcs_in_the_image(tmp_path: Path) -> None:
    """The radar image keeps the rails (paper Fig. 6): a ridge at asin(y / r) at every range.

    Up to 60 m, where the rails' -10 dBsm posts are well above the noise. Not
    every row: where the order rule finds no wave in a bin (MDL on the
    averaged covariance) the MUSIC row is flat, and where a car takes the
    bin's waves the rail may be left out; two thirds of the rows is what the
    image of cycle 12 shows (9 and 10 of 13).
    """
    rec_path = _simulate(tmp_path, "highway", 12)
    with open_recording(rec_path) as rec:
        pipe = Pipeline(rec.config, preset("proposed"))
        state = pipe.initial_state()
        for cyc in rec.cycles():
            result, state = pipe.step(cyc.index, cyc.time_s, cyc.adc, state)
    assert result.image_db is not None
    img = result.image_db
    for y_m in (5.5, -7.25):  # rail-left, rail-right
        ridge = 0
        ranges = np.arange(12.0, 61.0, 4.0)
        for r_m in ranges:
            row = img[round(r_m / rec.config.range_resolution_m)]
            az = np.degrees(np.arcsin(y_m / r_m))
            col = np.abs(pipe.azimuth_deg - az) <= 1.5
            ridge += bool(row[col].max() > np.median(row) + 10.0)
        assert ridge >= 2 * ranges.size / 3, (y_m, ridge)


WIDE_TI_LIKE = """\
name = "wide"
cycles = 30
seed = 3
[radar]
num_channels = 4
chirps_per_cycle = 1
samples_per_chirp = 256
snr_ref_db = 25.0
[scene]
fov_deg = 60.0
[[point]]
id = "p45"
range_m = 20.0
azimuth_deg = 45.0
rcs_dbsm = 10.0
amplitude = "per-cycle"
"""


def test_reflector_at_45_deg_on_a_ti_like_radar(tmp_path: Path) -> None:
    """4 channels, 1 chirp, +-60 deg field of view: the default preset sees 45 deg."""
    out = tmp_path / "wide.mcap"
    (tmp_path / "wide.toml").write_text(WIDE_TI_LIKE)
    scen = load_scenario(tmp_path / "wide.toml")
    simulate_to_file(scen, out)
    cmp = compare_recording(out, [preset("proposed")])
    run = cmp.runs[0]
    assert run.truth is not None
    assert run.truth.objects[0].detection_rate >= 0.9
    assert run.truth.azimuth_rmse_deg <= 1.0


def test_real_ti_frame_strongest_reflector_is_one_target(ti_frame_recording: Path) -> None:
    """The OpenRadar IWR frame (128 chirps, 8 virtual channels): one target at ~5.2 m."""
    with open_recording(ti_frame_recording) as rec:
        pipe = Pipeline(rec.config, preset("proposed"), image=False)
        cyc = next(iter(rec.cycles()))
        result, _ = pipe.step(cyc.index, cyc.time_s, cyc.adc, pipe.initial_state())
        res = rec.config.range_resolution_m
    t = result.targets
    best = int(np.argmax(t.power))
    # the strong return the dataset's README names: range bin 106-107 of 128
    assert 105.5 <= t.range[best] / res <= 107.5
    near = (np.abs(t.range - t.range[best]) <= 3 * res) & (
        np.abs(t.azimuth - t.azimuth[best]) <= 15.0
    )
    assert int(near.sum()) == 1
    assert np.all(np.abs(t.azimuth) <= 60.0)
    assert np.all(np.isfinite(t.radial_velocity))
