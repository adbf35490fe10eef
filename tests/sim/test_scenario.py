"""Scenario TOML loading, line-aware errors, and the four built-ins."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from radarcli.errors import ScenarioError
from radarcli.radar import GratingLobeWarning
from radarcli.sim.scenario import builtin_names, builtin_scenarios, load_scenario, parse_scenario

GOOD = """\
name = "mine"
description = "one car"
cycles = 5

[radar]
num_channels = 4

[host]
speed_mps = 10.0

[[vehicle]]
id = "car"
x_m = 40.0
y_m = 0.0
vx_mps = 10.0
lane_change = { to_y_m = 3.5, start_s = 0.0, duration_s = 1.0 }

[[point]]
id = "post"
range_m = 20.0
azimuth_deg = 10.0
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scen.toml"
    p.write_text(text)
    return p


def test_builtins_are_the_four_of_the_paper() -> None:
    assert builtin_names() == ["highway", "overtake", "side-by-side", "two-sources"]
    for s in builtin_scenarios():
        assert s.description and "\n" not in s.description
        assert s.source == f"builtin:{s.name}"


def test_two_sources_matches_paper_simulation() -> None:
    s = load_scenario("two-sources")
    cfg = s.radar
    assert (cfg.num_channels, cfg.chirps_per_cycle, cfg.element_spacing_wavelengths) == (8, 3, 0.5)
    truth = s.scene.truth(0.0)
    assert [t.azimuth_deg for t in truth] == pytest.approx([0.0, 2.0])
    assert [t.range_m for t in truth] == pytest.approx([30.0, 30.0])
    assert all(t.amplitude == "per-chirp" for t in s.scene.targets)
    # per-element SNR after the range FFT from the radar equation: 30 dB for each source
    for t in s.scene.targets:
        rcs = t.points[0].rcs_dbsm
        snr = cfg.snr_ref_db + rcs - cfg.ref_rcs_dbsm - 40 * math.log10(30.0 / cfg.ref_range_m)
        assert snr == pytest.approx(30.0)


def test_side_by_side_geometry() -> None:
    assert load_scenario("side-by-side").radar.ref_range_m == 30.0
    s = load_scenario("side-by-side")
    v1, v2 = s.scene.truth(1.0)
    assert v1.azimuth_deg == pytest.approx(0.0)
    assert v2.azimuth_deg == pytest.approx(-4.0, abs=0.05)
    res = s.radar.range_resolution_m
    assert round(v1.range_m / res) == round(v2.range_m / res)  # same range bin
    assert v1.radial_velocity_mps == pytest.approx(0.0) == v2.radial_velocity_mps
    for t in s.scene.targets:
        rcs = t.points[0].rcs_dbsm
        snr_50 = s.radar.snr_ref_db + rcs - s.radar.ref_rcs_dbsm - 40 * math.log10(50 / 30)
        assert snr_50 >= 20.0 + 2.0  # margin for the off-bin-centre (scalloping) loss
    assert all(t.amplitude == "per-cycle" for t in s.scene.targets)


def test_overtake_side_by_side_in_the_middle() -> None:
    s = load_scenario("overtake")
    duration = s.cycles * s.radar.cycle_period_s
    assert duration == pytest.approx(10.0)
    res = s.radar.range_resolution_m
    mid = s.scene.truth(duration / 2)
    assert round(mid[0].range_m / res) == round(mid[1].range_m / res)
    start, end = s.scene.truth(0.0), s.scene.truth(duration)
    assert start[1].x_m < start[0].x_m - 10 and end[1].x_m > end[0].x_m + 10


def test_highway_dimensions_and_rails() -> None:
    s = load_scenario("highway")
    assert s.radar.num_range_bins == 256
    assert (s.radar.num_channels, s.radar.chirps_per_cycle) == (8, 3)
    ys = sorted(r.y_m for r in s.scene.rails)
    assert ys[0] < 0 < ys[1]
    scat = s.scene.scatterers(0.0, max_range_m=s.radar.max_range_m)
    assert (scat.owner == -1).sum() > 300


def test_toml_file_loads(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, GOOD))
    assert (s.name, s.cycles, s.radar.num_channels, s.scene.host_speed_mps) == ("mine", 5, 4, 10.0)
    truth = {t.object_id: t for t in s.scene.states(2.0)}
    car, post = truth["car"], truth["post"]
    assert post.x_m < 0 and [t.object_id for t in s.scene.truth(2.0)] == ["car"]  # passed
    assert car.y_m == pytest.approx(3.5)
    assert post.x_m == pytest.approx(20 * math.cos(math.radians(10)) - 20.0)
    assert s.toml_text == GOOD


@pytest.mark.parametrize(
    ("old", "new", "line", "match"),
    [
        ("vx_mps = 10.0\nlane", 'vx_mps = "fast"\nlane', 15, "key 'vx_mps' = 'fast' is invalid"),
        ("num_channels = 4", "num_channel = 4", 6, "unknown key 'num_channel'"),
        ("num_channels = 4", "num_channels = 1", 6, "num_channels = 1 is invalid"),
        ("num_channels = 4", "num_channels = 4.5", 6, "must be an integer"),
        ("azimuth_deg = 10.0", "azimuth = 10.0", 21, r"\[\[point\]\] #1: unknown key 'azimuth'"),
        (
            'id = "post"',
            'id = "car"',
            12,
            r"'car' is used more than once \(also by \[\[point\]\] #1\)",
        ),
        ("cycles = 5", "cycles = 0", 3, "key 'cycles' = 0 is invalid"),
        ("duration_s = 1.0", "duration_s = -1.0", 16, "duration_s = -1.0 is invalid"),
        ("speed_mps = 10.0", "speed_mps = 10.0\nwarp = 9", 10, r"\[host\]: unknown key 'warp'"),
        ("x_m = 40.0\n", "", 11, "missing required key 'x_m'"),
        ("range_m = 20.0", "range_m = 20.0\nx_m = 3.0", 18, "either x_m and y_m, or range_m"),
    ],
)
def test_bad_toml_names_key_and_line(
    tmp_path: Path, old: str, new: str, line: int, match: str
) -> None:
    assert old in GOOD
    p = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=match) as info:
        load_scenario(p)
    assert str(info.value).startswith(f"{p}:{line}: ")
    assert "\n" not in str(info.value)


def test_malformed_toml_gives_line(tmp_path: Path) -> None:
    p = write(tmp_path, GOOD.replace("y_m = 0.0", "y_m = = 0.0"))
    with pytest.raises(ScenarioError, match=r"scen\.toml:14: malformed TOML: Invalid value"):
        load_scenario(p)


def test_grating_lobe_spacing_warns(tmp_path: Path) -> None:
    p = write(tmp_path, GOOD.replace("num_channels = 4", "element_spacing_wavelengths = 0.8"))
    with pytest.warns(GratingLobeWarning, match="grating lobes"):
        s = load_scenario(p)
    assert s.radar.element_spacing_wavelengths == 0.8


def test_unknown_scenario_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"unknown scenario 'side-by-sid'.*two-sources"):
        load_scenario("side-by-sid")
    with pytest.raises(ScenarioError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.toml")


def test_empty_scene_rejected(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="the scene is empty"):
        load_scenario(write(tmp_path, 'name = "x"\n'))


def test_loaded_scene_values_reach_the_scatterers(tmp_path: Path) -> None:
    text = GOOD.replace("lane_change = { to_y_m = 3.5, start_s = 0.0, duration_s = 1.0 }\n", "")
    text = text.replace("vx_mps = 10.0\n", "vx_mps = 10.0\nrcs_dbsm = 3.0\n", 1)
    s = load_scenario(write(tmp_path, text))
    scat = s.scene.scatterers(0.0)
    np.testing.assert_allclose(sorted(scat.rcs_dbsm), [3.0, 10.0])


def test_documented_example_loads_and_runs() -> None:
    from radarcli.sim.run import simulate_cycles

    doc = (Path(__file__).parents[2] / "docs" / "scenario-format.md").read_text()
    text = doc.split("```toml\n", 1)[1].split("```", 1)[0]
    s = parse_scenario(text, source="docs example", default_name="x")
    assert s.name == "cut-in" and len(s.scene.rails) == 1
    (last,) = simulate_cycles(s, 1, start=99)
    assert last.truth[0].y_m == pytest.approx(0.0)  # the cut-in is complete at t = 4.95 s


def test_scene_fov_is_the_recordings_radar_field_of_view(tmp_path: Path) -> None:
    for s in builtin_scenarios():  # none sets it: [scene] fov_deg, default 60
        assert s.radar.field_of_view_deg == s.scene.fov_deg == 60.0
    narrow = load_scenario(
        write(tmp_path, GOOD.replace("[host]", "[scene]\nfov_deg = 30.0\n[host]"))
    )
    assert narrow.radar.field_of_view_deg == narrow.scene.fov_deg == 30.0
    # [radar] field_of_view_deg set: kept, and the scene's default
    own = GOOD.replace("num_channels = 4", "num_channels = 4\nfield_of_view_deg = 45.0")
    s = load_scenario(write(tmp_path, own))
    assert s.radar.field_of_view_deg == s.scene.fov_deg == 45.0
    both = own.replace("[host]", "[scene]\nfov_deg = 20.0\n[host]")
    s = load_scenario(write(tmp_path, both))
    assert (s.radar.field_of_view_deg, s.scene.fov_deg) == (45.0, 20.0)
    bad = write(tmp_path, GOOD.replace("[host]", "[scene]\nfov_deg = 95.0\n[host]"))
    with pytest.raises(ScenarioError, match=r"scen\.toml:9: \[scene\]: key 'fov_deg' = 95\.0"):
        load_scenario(bad)
    bad = write(tmp_path, own.replace("45.0", "120.0"))
    with pytest.raises(ScenarioError, match=r"scen\.toml:7: \[radar\]: field_of_view_deg = 120\.0"):
        load_scenario(bad)
