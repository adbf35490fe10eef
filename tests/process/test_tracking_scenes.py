"""Issue 14's numbers: tracks on the built-in scenes (the paper's Fig. 8 as tracks).

``overtake`` with seeds 0-3 (its default 200 cycles), ``side-by-side`` (seed
1, 60 cycles, as the demo), ``highway`` (seed 0, 60 cycles) and a noise-only
recording, compared against the ground truth with the default presets.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radarcli.compare.run import Comparison, compare_recording
from radarcli.compare.track_metrics import ObjectTracking, TrackingMetrics
from radarcli.io.recording import open_recording
from radarcli.pipeline import Pipeline
from radarcli.pipeline_config import apply_overrides, preset
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario, parse_scenario

NOISE_SCENE = """
name = "noise"
description = "receiver noise only: the one point is beyond the maximum range (silent)"
cycles = 200
seed = 0
[radar]
num_channels = 8
chirps_per_cycle = 3
snr_ref_db = 30.0
ref_range_m = 30.0
ref_rcs_dbsm = 10.0
[host]
speed_mps = 0.0
[[point]]
id = "beyond-range"
range_m = 1000.0
azimuth_deg = 0.0
rcs_dbsm = 10.0
"""


def _simulate(tmp: Path, name: str, seed: int, cycles: int | None = None) -> Path:
    scen = load_scenario(name)
    out = tmp / f"{name}-{seed}.mcap"
    simulate_to_file(scen, out, cycles=cycles or scen.cycles, seed=seed)
    return out


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Comparison]:
    tmp = tmp_path_factory.mktemp("tracking-scenes")
    configs = [preset("conventional"), preset("proposed")]
    runs = {f"overtake-{s}": ("overtake", s, None) for s in range(4)}
    runs |= {"side-by-side": ("side-by-side", 1, 60), "highway": ("highway", 0, 60)}
    return {
        key: compare_recording(_simulate(tmp, name, seed, n), configs)
        for key, (name, seed, n) in runs.items()
    }


def _tracking(cmp: Comparison, pipeline: str) -> TrackingMetrics:
    run = next(r for r in cmp.runs if r.name == pipeline)
    assert run.tracking is not None
    return run.tracking


def _object(cmp: Comparison, pipeline: str, object_id: str) -> ObjectTracking:
    return next(o for o in _tracking(cmp, pipeline).objects if o.object_id == object_id)


def _kept(o: ObjectTracking) -> bool:
    return len(o.track_ids) == 1 and o.id_switches == 0 and o.track_coverage >= 0.95


def test_overtake_proposed_keeps_vehicle2_conventional_loses_it(
    compared: dict[str, Comparison],
) -> None:
    """Paper Fig. 8: vehicle 2 followed through the pass by the proposed method only."""
    seeds = [compared[f"overtake-{s}"] for s in range(4)]
    proposed = [_object(c, "proposed", "vehicle2") for c in seeds]
    conventional = [_object(c, "conventional", "vehicle2") for c in seeds]
    assert sum(_kept(o) for o in proposed) >= 3, proposed
    broken = [o.id_switches >= 1 or len(o.track_ids) != 1 for o in conventional]
    assert sum(broken) >= 3, conventional
    for c in seeds:
        for pipeline in ("proposed", "conventional"):
            assert _object(c, pipeline, "vehicle1").track_coverage >= 0.95


def test_overtake_track_velocity_within_half_a_metre_per_second(
    compared: dict[str, Comparison],
) -> None:
    for s in range(4):
        for vehicle in ("vehicle1", "vehicle2"):
            o = _object(compared[f"overtake-{s}"], "proposed", vehicle)
            assert o.velocity_rmse_mps <= 0.5, (s, o)


@pytest.mark.parametrize("scene", ["side-by-side", "highway"])
def test_proposed_gospa_lower_than_conventional(
    compared: dict[str, Comparison], scene: str
) -> None:
    prop = _tracking(compared[scene], "proposed")
    conv = _tracking(compared[scene], "conventional")
    assert prop.gospa < conv.gospa, (prop.gospa, conv.gospa)


def test_side_by_side_both_cars_one_track_each(compared: dict[str, Comparison]) -> None:
    t = _tracking(compared["side-by-side"], "proposed")
    assert t.false_tracks == 0
    for o in t.objects:
        assert len(o.track_ids) == 1 and o.track_coverage >= 0.85, o


@pytest.mark.parametrize("pfa", [1e-6, 1e-3])
@pytest.mark.parametrize("name", ["proposed", "conventional"])
def test_noise_alone_confirms_no_track(tmp_path: Path, name: str, pfa: float) -> None:
    """200 cycles of receiver noise: no confirmed track, at the default Pfa and at 1e-3
    (about 3 noise targets a cycle, hundreds of tentative tracks)."""
    rec = tmp_path / "noise.mcap"
    simulate_to_file(
        parse_scenario(NOISE_SCENE, source="noise.toml", default_name="noise"),
        rec,
        cycles=200,
        seed=0,
    )
    cfg = apply_overrides(preset(name), {"detection": {"pfa": pfa}}, "test")
    confirmed: set[int] = set()
    targets = 0
    with open_recording(rec) as r:
        pl = Pipeline(r.config, cfg, image=False)
        state = pl.initial_state()
        for c in r.cycles():
            res, state = pl.step(c.index, c.time_s, c.adc, state)
            targets += len(res.targets)
            confirmed |= set(res.tracks.track_id[res.tracks.status >= 1].tolist())
    if pfa > 1e-5:
        assert targets >= 200  # the tracker saw clutter
    assert confirmed == set()


def test_targets_carry_their_track_ids(tmp_path: Path) -> None:
    rec = _simulate(tmp_path, "side-by-side", 1, 40)
    with open_recording(rec) as r:
        pl = Pipeline(r.config, preset("proposed"), image=False)
        state = pl.initial_state()
        for c in r.cycles():
            res, state = pl.step(c.index, c.time_s, c.adc, state)
            tr, tg = res.tracks, res.targets
            hit = tr.target_index >= 0
            np.testing.assert_array_equal(tg.track_id[tr.target_index[hit]], tr.track_id[hit])
            assert np.count_nonzero(tg.track_id >= 0) == np.count_nonzero(hit)
            assert np.all(tr.cycle == c.index)


def test_tracker_none_switches_tracking_off(tmp_path: Path) -> None:
    rec = _simulate(tmp_path, "side-by-side", 1, 20)
    cfg = apply_overrides(preset("proposed"), {"tracking": {"tracker": "none"}}, "test")
    with open_recording(rec) as r:
        pl = Pipeline(r.config, cfg, image=False)
        state = pl.initial_state()
        found = 0
        for c in r.cycles():
            res, state = pl.step(c.index, c.time_s, c.adc, state)
            found += len(res.targets)
            assert len(res.tracks) == 0 and np.all(res.targets.track_id == -1)
    assert found >= 30  # the cars are still detected
