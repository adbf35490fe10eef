"""The HDF5 ``tracks`` group: named dimension, units, status flags, links to the targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from radarcli.pipeline_config import preset
from radarcli.process import process_recording
from radarcli.products import TRACK_FIELDS, TRACK_UNITS
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario


def test_tracks_group_opens_in_xarray_and_points_at_its_targets(tmp_path: Path) -> None:
    rec = tmp_path / "sbs.mcap"
    simulate_to_file(load_scenario("side-by-side"), rec, cycles=40, seed=1)
    out = tmp_path / "sbs.h5"
    process_recording(rec, out, preset("proposed"), image=False)
    tracks = xr.open_dataset(out, engine="h5netcdf", group="tracks")
    targets = xr.open_dataset(out, engine="h5netcdf", group="targets")
    assert set(tracks.data_vars) | set(tracks.coords) == {"track_point", *TRACK_FIELDS}
    for name in TRACK_FIELDS:
        assert tracks[name].dims == ("track_point",)
        if name == "time":  # a CF time, decoded by xarray: its units moved to the encoding
            assert tracks[name].encoding["units"] == "seconds since 2007-01-01T00:00:00Z"
        else:
            assert tracks[name].attrs["units"] == TRACK_UNITS[name]
    status = tracks["status"]
    assert status.dtype == np.int8
    assert list(status.attrs["flag_values"]) == [0, 1, 2]
    assert status.attrs["flag_meanings"] == "tentative confirmed coasting"
    # Two cars side by side at 50 m: two confirmed tracks at the end, near 50 m, 0 and -4 deg.
    last = tracks.where(tracks.cycle == tracks.cycle.max(), drop=True)
    conf = last.where(last.status == 1, drop=True)
    assert conf.sizes["track_point"] == 2
    np.testing.assert_allclose(conf.range.values, 50.0, atol=1.5)
    np.testing.assert_allclose(np.sort(conf.azimuth.values), [-4.0, 0.0], atol=0.5)
    # target_index is the row in /targets; that target carries the track's id and cycle.
    hit = tracks.target_index.values >= 0
    rows = tracks.target_index.values[hit]
    np.testing.assert_array_equal(targets.track_id.values[rows], tracks.track_id.values[hit])
    np.testing.assert_array_equal(targets.cycle.values[rows], tracks.cycle.values[hit])
