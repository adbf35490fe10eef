"""RadarConfig: the azimuth field of view (validation, resolved limit, round trips)."""

from __future__ import annotations

import math

import pytest

from radarcli.errors import ConfigError
from radarcli.radar import GratingLobeWarning, RadarConfig

_BAD_FIELDS = [
    *(
        ("field_of_view_deg", bad, "0 < field_of_view_deg <= 90")
        for bad in [0, 0.0, -1, -1.0, 91, 90.0001, math.nan, math.inf, "60", True]
    ),
    *(
        ("array_model_error_db", bad, "-100 < array_model_error_db < 0")
        for bad in [0, 0.0, 3.0, -100, -150.0, math.nan, -math.inf, "-10", True]
    ),
]


@pytest.mark.parametrize(("field", "bad", "rule"), _BAD_FIELDS)
def test_out_of_range_or_not_a_number_names_field_value_and_rule(
    field: str, bad: object, rule: str
) -> None:
    with pytest.raises(ConfigError) as info:
        RadarConfig(**{field: bad})
    msg = str(info.value)
    assert f"{field} = {bad!r} is invalid" in msg
    assert rule in msg


def test_field_of_view_error_from_dict_names_source_and_field() -> None:
    with pytest.raises(ConfigError) as info:
        RadarConfig.from_dict({"field_of_view_deg": "wide"}, source="radar.toml")
    assert str(info.value).startswith("radar.toml: field_of_view_deg = 'wide' is invalid")


@pytest.mark.parametrize("fov", [1e-3, 36.0, 60, 60.0, 90.0])
def test_valid_field_of_view_is_the_azimuth_limit(fov: float) -> None:
    cfg = RadarConfig(field_of_view_deg=fov)
    assert cfg.azimuth_limit_deg == fov
    assert isinstance(cfg.azimuth_limit_deg, float)


def test_default_field_of_view_is_none_and_limit_is_unambiguous_region() -> None:
    cfg = RadarConfig()
    assert cfg.field_of_view_deg is None
    assert cfg.element_spacing_wavelengths == 0.5
    assert cfg.azimuth_limit_deg == 90.0  # asin(min(1, 1 / (2 * 0.5)))
    assert RadarConfig(element_spacing_wavelengths=0.25).azimuth_limit_deg == 90.0


def test_unambiguous_region_of_a_sparse_array() -> None:
    with pytest.warns(GratingLobeWarning, match=r"\+-45\.6 deg"):
        cfg = RadarConfig(element_spacing_wavelengths=0.7)
    assert cfg.azimuth_limit_deg == pytest.approx(math.degrees(math.asin(1 / 1.4)))
    assert cfg.azimuth_limit_deg == pytest.approx(45.58, abs=0.005)
    with pytest.warns(GratingLobeWarning):
        narrow = RadarConfig(element_spacing_wavelengths=0.7, field_of_view_deg=30.0)
    assert narrow.azimuth_limit_deg == 30.0


def test_derived_values_include_the_azimuth_limit() -> None:
    assert RadarConfig().derived()["azimuth_limit_deg"] == 90.0
    assert RadarConfig(field_of_view_deg=60.0).derived()["azimuth_limit_deg"] == 60.0


def test_round_trip_with_and_without_field_of_view() -> None:
    for cfg in (RadarConfig(), RadarConfig(field_of_view_deg=60.0)):
        data = cfg.to_dict()
        assert data["field_of_view_deg"] == cfg.field_of_view_deg
        assert RadarConfig.from_dict(data) == cfg


def test_missing_field_of_view_reads_as_none_and_unknown_keys_still_fail() -> None:
    old = RadarConfig().to_dict()
    del old["field_of_view_deg"]
    assert RadarConfig.from_dict(old).field_of_view_deg is None
    with pytest.raises(ConfigError, match=r"x\.json: unknown field 'fov_deg' \(known: "):
        RadarConfig.from_dict(old | {"fov_deg": 60.0}, source="x.json")


_FLOAT_FIELDS = [
    "carrier_hz",
    "bandwidth_hz",
    "chirp_duration_s",
    "chirp_period_s",
    "sample_rate_hz",
    "cycle_period_s",
    "element_spacing_wavelengths",
    "adc_full_scale_v",
    "snr_ref_db",
    "ref_range_m",
    "ref_rcs_dbsm",
    "noise_figure_db",
]


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan, True, "1e9"])
@pytest.mark.parametrize("field", _FLOAT_FIELDS)
def test_every_float_field_must_be_a_finite_number(field: str, bad: object) -> None:
    """Issue 12: carrier_hz = Infinity reached the MCAP writer (NaN samples)."""
    with pytest.raises(ConfigError) as info:
        RadarConfig.from_dict({field: bad}, source="radar.toml")
    assert str(info.value) == f"radar.toml: {field} = {bad!r} is invalid: must be a finite number"


def test_numpy_and_int_values_still_accepted() -> None:
    import numpy as np

    cfg = RadarConfig(carrier_hz=np.float32(77e9), adc_full_scale_v=2, noise_figure_db=None)  # type: ignore[arg-type]
    assert cfg.wavelength_m == pytest.approx(299_792_458.0 / 77e9)


def test_array_model_error_round_trips_and_reads_as_none_when_missing() -> None:
    cfg = RadarConfig(array_model_error_db=-10.0)
    assert RadarConfig.from_dict(cfg.to_dict()) == cfg
    old = cfg.to_dict()
    del old["array_model_error_db"]
    assert RadarConfig.from_dict(old).array_model_error_db is None
    assert RadarConfig().array_model_error_db is None  # an exact (simulated) array
