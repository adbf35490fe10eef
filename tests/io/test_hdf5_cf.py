"""The HDF5 output is CF: UDUNITS units, a CF time axis, NaN fill, truth; both netCDF engines."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import xarray as xr

from radarcli.io.hdf5_products import time_units
from tests._process_outputs import OUTPUT_CYCLES

cf_units = pytest.importorskip("cf_units")


def _units(path) -> dict[str, str]:
    found: dict[str, str] = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and "units" in obj.attrs:
            value = obj.attrs["units"]
            found[name] = value.decode() if isinstance(value, bytes) else str(value)

    with h5py.File(path) as f:
        f.visititems(visit)
    return found


@pytest.mark.parametrize("name", ["h5", "bf.h5"])
def test_every_units_string_parses_in_udunits(sbs_outputs, name):
    units = _units(sbs_outputs[name])
    assert {"time", "range", "azimuth", "targets/azimuth", "truth/range"} <= set(units)
    for var, text in units.items():
        cf_units.Unit(text)  # raises ValueError for what UDUNITS-2 cannot parse
        assert text not in ("deg", "dB"), var
    assert cf_units.Unit(units["time"]).is_time_reference()
    assert cf_units.Unit(units["azimuth"]).convert(180.0, "radian") == pytest.approx(np.pi)


def test_time_units_name_the_first_cycle():
    assert time_units(0) == ("seconds since 1970-01-01T00:00:00Z", 0)
    text, origin = time_units(1_765_900_000_250_000_789)  # a real capture, 2025-12-16
    assert text == "seconds since 2025-12-16T15:46:40.250000Z"
    assert origin == 1_765_900_000_250_000_000  # down to the microsecond, exact
    assert cf_units.Unit(text).is_time_reference()


@pytest.mark.parametrize("engine", ["h5netcdf", "netcdf4"])
def test_both_netcdf_engines_decode_the_output(sbs_outputs, engine):
    pytest.importorskip(engine if engine != "netcdf4" else "netCDF4")
    with xr.open_dataset(sbs_outputs["h5"], engine=engine) as ds:
        assert ds["time"].dtype.kind == "M"  # decoded datetimes
        assert ds["time"].attrs["axis"] == "T" and ds["time"].attrs["standard_name"] == "time"
        # exact: the simulated log times are start + k * 50 ms in ns, and the stored
        # offsets are (log time - origin) / 1e9 from the integer ns
        ns = (ds["time"].values - ds["time"].values[0]).astype("timedelta64[ns]").astype(int)
        assert ns.tolist() == [50_000_000 * k for k in range(OUTPUT_CYCLES)]
        img = ds["image"].values
        assert img.shape == (OUTPUT_CYCLES, 256, 1201)
        # NaN where MUSIC found no wave; in cycles after the first most bins have none
        empty = np.isnan(img[1:]).mean()
        assert 0.8 < empty < 0.99
        assert np.isfinite(img[-1]).any(axis=1).sum() >= 3  # the cars' bins have a wave
        assert ds["image"].attrs["reference"].startswith("1: MUSIC pseudo-spectrum")
        assert ds["cycles_averaged"].values.tolist() == list(range(1, OUTPUT_CYCLES + 1))
    with xr.open_dataset(sbs_outputs["h5"], group="truth", engine=engine) as tr:
        assert set(tr["object_id"].values.tolist()) == {"vehicle1", "vehicle2"}
        np.testing.assert_allclose(tr["range"].values, 50.0, atol=0.5)
        assert tr["time"].dtype.kind == "M"
    with xr.open_dataset(sbs_outputs["h5"], group="targets", engine=engine) as tg:
        assert tg["power"].attrs["units"] == "0.1 lg(re 1 V2)"
        assert tg["power"].attrs["reference"] == "1 V^2"


def test_bartlett_images_have_no_fill(sbs_outputs):
    with h5py.File(sbs_outputs["bf.h5"]) as f:
        assert np.isfinite(f["image"][:]).all()
        assert f["image"].attrs["reference"] == "1 V^2 per source at the ADC input"
        assert f["image"].attrs["units"] == "0.1 lg(re 1 V2)"
        assert f["cycles_averaged"][:].tolist() == [1] * OUTPUT_CYCLES  # alpha = 0


@pytest.mark.parametrize("truth", [True, False])
def test_truth_group_only_with_truth(make_recording, tmp_path, truth):
    from radarcli.pipeline_config import preset
    from radarcli.process import process_recording

    rec = make_recording(truth=truth)
    out = tmp_path / "out.h5"
    process_recording(rec.path, out, preset("bf"), image=False)
    with h5py.File(out) as f:
        assert ("truth" in f) == truth
        if truth:  # 12 cycles x 2 objects; vehicle2 closes 0.5 m a cycle
            assert f["truth/object_id"].asstr()[:].tolist() == ["vehicle1", "vehicle2"] * 12
            np.testing.assert_array_equal(f["truth/x"][1::2], 50.0 - 0.5 * np.arange(12))
