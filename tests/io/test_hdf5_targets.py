"""Target variables of the HDF5 output: radial velocity (NaN kept) and cluster size, with units,
read back by h5py, xarray and ``radarcli info``."""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np
import xarray as xr

from radarcli.io.hdf5_info import hdf5_output_info
from radarcli.io.hdf5_products import Hdf5ProductWriter
from radarcli.products import TARGET_FIELDS, CycleResult, TargetList

VELOCITIES = [[-3.25, math.nan, 12.5], [], [math.nan, 0.0]]
CLUSTERS = [[1, 4, 2], [], [1, 7]]


def _targets(cycle: int, velocity: list[float], cluster: list[int]) -> TargetList:
    n = len(velocity)
    r = 20.0 + 5.0 * np.arange(n, dtype=np.float64)
    z = np.zeros(n)
    return TargetList(
        cycle=np.full(n, cycle, dtype=np.int64),
        time=np.full(n, 0.05 * cycle),
        range=r,
        azimuth=z,
        x=r,
        y=z,
        power=z - 40.0,
        snr=z + 20.0,
        radial_velocity=np.asarray(velocity, dtype=np.float64),
        cluster_size=np.asarray(cluster, dtype=np.int64),
        track_id=np.arange(n, dtype=np.int64) - 1,
    )


def _write(path: Path) -> None:
    with Hdf5ProductWriter(
        path,
        range_m=np.linspace(0.0, 75.0, 16),
        azimuth_deg=np.linspace(-20.0, 20.0, 9),
        radar_config={"num_channels": 8},
        pipeline_config={"name": "proposed"},
        source="in.mcap",
        image=False,
    ) as w:
        for i, (v, c) in enumerate(zip(VELOCITIES, CLUSTERS, strict=True)):
            w.write(
                CycleResult(
                    index=i,
                    time_s=0.05 * i,
                    image_db=None,
                    targets=_targets(i, v, c),
                    detected_bins=np.zeros(0, dtype=np.int64),
                    num_sources=np.zeros(0, dtype=np.int64),
                    reset=False,
                )
            )


def test_velocity_and_cluster_size_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "t.h5"
    _write(path)
    want_v = np.concatenate([np.asarray(v, dtype=np.float64) for v in VELOCITIES])
    want_c = np.concatenate([np.asarray(c, dtype=np.int64) for c in CLUSTERS])
    with h5py.File(path) as f:
        g = f["targets"]
        assert list(g) == ["target", *TARGET_FIELDS]
        assert g["radial_velocity"].dtype == np.float64
        assert g["radial_velocity"].attrs["units"] == "m/s"
        assert g["cluster_size"].dtype == np.int64 and g["cluster_size"].attrs["units"] == "1"
        np.testing.assert_array_equal(g["radial_velocity"][()], want_v)  # NaN where NaN
        np.testing.assert_array_equal(g["cluster_size"][()], want_c)
    with xr.open_dataset(path, group="targets", engine="h5netcdf") as ds:
        assert ds["radial_velocity"].dims == ("target",)
        assert ds["radial_velocity"].attrs["units"] == "m/s"
        np.testing.assert_array_equal(ds["radial_velocity"].values, want_v)
        np.testing.assert_array_equal(ds["cluster_size"].values, want_c)


def test_info_lists_the_new_variables(tmp_path: Path) -> None:
    path = tmp_path / "t.h5"
    _write(path)
    info = hdf5_output_info(path)
    var = info["variables"]
    assert info["targets"] == 5
    assert var["targets/radial_velocity"] == {
        "dims": ["target"],
        "shape": [5],
        "dtype": "float64",
        "units": "m/s",
    }
    assert var["targets/cluster_size"] == {
        "dims": ["target"],
        "shape": [5],
        "dtype": "int64",
        "units": "1",
    }
