"""Pipeline presets, TOML files and overrides."""

from __future__ import annotations

from pathlib import Path

import pytest

from radarcli.errors import ConfigError
from radarcli.pipeline_config import PRESETS, apply_overrides, load_pipeline, preset


def test_presets() -> None:
    p = preset("proposed")
    assert (p.method, p.unitary, p.alpha, p.sources) == ("music", True, 0.9, "mdl")
    c = preset("conventional")
    assert (c.method, c.unitary, c.alpha) == ("music", False, 0.0)
    assert preset("bf").method == "bf"
    assert preset("capon").method == "capon"
    assert preset("proposed-esprit").method == "esprit"
    assert preset("proposed-root-music").method == "root-music"
    for name in ("proposed-esprit", "proposed-root-music"):
        q = preset(name)
        assert (q.unitary, q.alpha, q.sources, q.name) == (True, 0.9, "mdl", name)
    assert set(PRESETS) == {
        "proposed",
        "conventional",
        "bf",
        "capon",
        "proposed-esprit",
        "proposed-root-music",
    }


def test_grid_size() -> None:
    """No bounds: the radar's field of view decides (+-90 deg until resolved)."""
    p = preset("proposed")
    assert (p.azimuth_min_deg, p.azimuth_max_deg) == (None, None)
    assert p.num_azimuths == 1801
    assert p.for_radar(60.0).num_azimuths == 1201
    assert p.for_radar(60.0).azimuth_limits_deg() == (-60.0, 60.0)
    narrow = apply_overrides(p, {"azimuth_min_deg": -20, "azimuth_max_deg": 20}, "t")
    assert narrow.for_radar(60.0).num_azimuths == 401


def test_order_rule_floor_defaults_to_the_radars_array_model_error() -> None:
    """None (every preset) takes the radar's array_model_error_db; a pipeline's own wins."""
    p = preset("proposed")
    assert p.for_radar(60.0).model_error_db is None  # an exact array: no floor
    assert p.for_radar(60.0, array_model_error_db=-10.0).model_error_db == -10.0
    own = apply_overrides(p, {"model_error_db": -20}, "t")
    assert own.for_radar(60.0, array_model_error_db=-10.0).model_error_db == -20.0


def test_grid_outside_field_of_view_is_an_error() -> None:
    p = apply_overrides(preset("proposed"), {"azimuth_min_deg": 70}, "t")
    with pytest.raises(ConfigError, match=r"outside the field of view of the radar \(\+-60 deg\)"):
        p.for_radar(60.0)
    both = apply_overrides(preset("proposed"), {"azimuth_min_deg": 70, "azimuth_max_deg": 89}, "t")
    with pytest.raises(ConfigError, match=r"'proposed': azimuth_min_deg = 70\.0 is invalid"):
        both.for_radar(60.0)
    below = apply_overrides(
        preset("proposed"), {"azimuth_min_deg": -89, "azimuth_max_deg": -60}, "t"
    )
    with pytest.raises(ConfigError, match=r"azimuth_max_deg = -60.0 is invalid: .* below -60 deg"):
        below.for_radar(60.0)
    partly = apply_overrides(
        preset("proposed"), {"azimuth_min_deg": 50, "azimuth_max_deg": 89}, "t"
    )
    assert partly.for_radar(60.0).azimuth_limits_deg() == (50.0, 89.0)  # kept as it is


def test_check_for_radar_names_the_toml_file_key_value_and_recording(tmp_path: Path) -> None:
    from radarcli.radar import RadarConfig

    radar = RadarConfig(field_of_view_deg=60.0)  # 256 range bins of 0.75 m, K = 8
    f = tmp_path / "mine.toml"
    f.write_text("[detection]\nmin_range_m = 500\n")
    cfg = load_pipeline(str(f))
    assert cfg.origin == str(f) and "origin" not in cfg.to_dict()
    assert cfg == apply_overrides(
        preset("proposed"), {"name": "mine", "detection": {"min_range_m": 500}}, "t"
    )
    with pytest.raises(ConfigError) as info:
        cfg.check_for_radar(radar, recording="drive.mcap")
    assert str(info.value).startswith(f"{f}: detection: min_range_m = 500.0 is invalid: ")
    assert "drive.mcap's radar" in str(info.value) and info.value.key == "min_range_m"
    with pytest.raises(ConfigError, match=r"^pipeline 'proposed': sources = 8 .* of the radar$"):
        apply_overrides(preset("proposed"), {"sources": 8}, "cli").check_for_radar(radar)
    preset("proposed").check_for_radar(radar)


def test_origin_is_not_a_toml_key(tmp_path: Path) -> None:
    f = tmp_path / "o.toml"
    f.write_text('origin = "elsewhere.toml"\n')
    with pytest.raises(ConfigError, match="unknown key 'origin'"):
        load_pipeline(str(f))


def test_toml_file(tmp_path: Path) -> None:
    f = tmp_path / "mine.toml"
    f.write_text(
        'preset = "conventional"\nalpha = 0.5\nsources = 2\nazimuth_step_deg = 0.5\n'
        'warmup = "normalized"\n[detection]\ncfar = "ca"\nalpha = 0.8\n'
    )
    cfg = load_pipeline(str(f))
    assert cfg.name == "mine" and cfg.warmup == "normalized"
    assert preset("proposed").warmup == "first-cycle"
    assert (cfg.unitary, cfg.alpha, cfg.sources, cfg.azimuth_step_deg) == (False, 0.5, 2, 0.5)
    assert cfg.detection.cfar == "ca"
    assert cfg.detection.alpha == 0.8


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("alpha = 1.0\n", "alpha = 1.0 is invalid"),
        ('warmup = "fast"\n', "warmup = 'fast' is invalid"),
        ("alpha = -0.1\n", "alpha"),
        ("bogus = 1\n", "unknown key 'bogus'"),
        ("[detection]\nbogus = 1\n", "unknown key detection.bogus"),
        ("unitary = 1\n", "unitary = 1 must be true or false"),
        ('sources = "many"\n', "sources"),
        ('preset = "nope"\n', "preset = 'nope'"),
        ("alpha = \n", "malformed TOML"),
        ('method = "sage"\n', "method = 'sage' is invalid: one of"),
        ("model_error_db = 5.0\n", "model_error_db = 5.0 is invalid"),
        ('model_error_db = "low"\n', "must be a number \\(dB\\)"),
        ('window = "nosuchwindow"\n', "window = 'nosuchwindow'"),
    ],
)
def test_bad_toml(tmp_path: Path, text: str, match: str) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match) as info:
        load_pipeline(str(f))
    assert str(f) in str(info.value)


def test_unknown_preset() -> None:
    with pytest.raises(ConfigError, match="unknown pipeline 'fancy'"):
        load_pipeline("fancy")


def test_overrides_and_array_check() -> None:
    cfg = apply_overrides(preset("proposed"), {"alpha": 0.5, "sources": 3}, "cli")
    assert (cfg.alpha, cfg.sources) == (0.5, 3)
    cfg.check_for_array(8)
    with pytest.raises(ConfigError, match="sources = 8"):
        apply_overrides(cfg, {"sources": 8}, "cli").check_for_array(8)


def test_load_pipeline_not_utf8(tmp_path: Path) -> None:
    bad = tmp_path / "p.toml"
    bad.write_bytes(b"alpha = 0.5\n# caf\xe9\n")
    with pytest.raises(ConfigError, match=r"p\.toml: not a TOML file: byte 17 is not UTF-8"):
        load_pipeline(str(bad))


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_load_pipeline_nested_too_deeply(tmp_path: Path, depth: int) -> None:
    deep = tmp_path / "deep.toml"
    deep.write_text("alpha = " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(ConfigError, match=r"deep\.toml: malformed TOML: nested too deeply"):
        load_pipeline(str(deep))


def test_load_pipeline_bogus_detection_profile(tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.toml"
    bogus.write_text('[detection]\nprofile = "bogus"\n')
    with pytest.raises(ConfigError, match=r"bogus\.toml: .*profile = 'bogus' is invalid"):
        load_pipeline(str(bogus))


def test_model_error_floor_from_toml(tmp_path: Path) -> None:
    f = tmp_path / "uncalibrated.toml"
    f.write_text('preset = "proposed-esprit"\nmodel_error_db = -10\n')
    cfg = load_pipeline(str(f))
    assert (cfg.method, cfg.model_error_db) == ("esprit", -10.0)
    assert preset("proposed").model_error_db is None
