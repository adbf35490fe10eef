"""HDF5 tables written in whole chunks deflated by radarcli, and the low-level object makers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

import radarcli.io.hdf5_products as hp
from radarcli.io.hdf5_lowlevel import new_dataset, set_attrs
from radarcli.pipeline_config import preset
from radarcli.process import process_recording
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario


def _tables(path: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    with h5py.File(path) as f:
        for name in ("time", "cycle", "cycles_averaged"):
            out[name] = (f[name][()], f[name].dtype, dict(f[name].attrs.items()).keys())
        for group in ("targets", "tracks", "truth"):
            for name, ds in f[group].items():
                out[f"{group}/{name}"] = (ds[()], ds.dtype, dict(ds.attrs.items()).keys())
    return out


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rec = tmp_path_factory.mktemp("tables") / "sbs.mcap"
    simulate_to_file(load_scenario("side-by-side"), rec, cycles=30, seed=1)
    return rec


def test_short_tables_are_one_chunk_of_their_rows(recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "a.h5"
    process_recording(recording, out, preset("proposed"), image=False)
    with h5py.File(out) as f:
        for group in ("targets", "tracks", "truth"):
            rows = f[group]["cycle"].shape[0]
            assert 0 < rows < hp.TABLE_CHUNK_ROWS
            assert f[group]["x"].chunks == (rows,)
            # float columns without a filter, integer ones deflated; no chunk flagged
            # as skipping its dataset's filter (readers that ignore masks read it too)
            assert f[group]["x"].compression is None
            assert f[group]["cycle"].compression == "gzip"
            assert f[group]["x"].id.get_chunk_info(0).filter_mask == 0
            assert f[group]["cycle"].id.get_chunk_info(0).filter_mask == 0


def test_many_chunks_give_the_same_tables(
    recording: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Chunks of 7 rows, flushed every 4 cycles: whole chunks as they fill, a padded
    last one; the values equal those of the one-chunk tables."""
    one = tmp_path / "one.h5"
    process_recording(recording, one, preset("proposed"), image=False)
    monkeypatch.setattr(hp, "TABLE_CHUNK_ROWS", 7)
    monkeypatch.setattr(hp, "FLUSH_CYCLES", 4)
    monkeypatch.setattr(hp, "ROOT_CHUNK_ROWS", 5)
    many = tmp_path / "many.h5"
    process_recording(recording, many, preset("proposed"), image=False)
    a, b = _tables(one), _tables(many)
    assert a.keys() == b.keys()
    for key, (values, dtype, attrs) in a.items():
        np.testing.assert_array_equal(b[key][0], values, err_msg=key)
        assert b[key][1] == dtype and b[key][2] == attrs, key
    with h5py.File(many) as f:
        assert f["tracks/x"].chunks == f["tracks/track_point"].chunks == (7,)
        assert f["time"].chunks == (5,) and f["time"].shape == (30,)
        assert f["tracks/x"].id.get_num_chunks() == -(-f["tracks/x"].shape[0] // 7)
    netcdf4 = pytest.importorskip("netCDF4")
    with netcdf4.Dataset(many) as nc:  # the netCDF-C library reads the directly written chunks
        for key in ("tracks/x", "tracks/cycle", "targets/radial_velocity", "truth/range"):
            group, name = key.split("/")
            values = np.ma.filled(nc[group][name][:], np.nan)
            np.testing.assert_array_equal(values, a[key][0], err_msg=key)


def test_low_level_objects_equal_h5py_high_level(tmp_path: Path) -> None:
    with h5py.File(tmp_path / "x.h5", "w") as f:
        hi = f.create_dataset(
            "hi", shape=(0,), maxshape=(None,), dtype=np.int8, chunks=(5,),
            compression="gzip", compression_opts=1, fill_time="alloc",
        )  # fmt: skip
        lo = new_dataset(
            f, "lo", np.int8, shape=(0,), maxshape=(None,), chunks=(5,), deflate=1, fill_alloc=True
        )
        hp_, lp_ = hi.id.get_create_plist(), lo.id.get_create_plist()
        assert hp_ == lp_
        for get in ("get_fill_time", "get_obj_track_times", "get_attr_creation_order", "get_chunk"):
            assert getattr(hp_, get)() == getattr(lp_, get)(), get
        assert (hi.compression, hi.compression_opts, hi.shuffle) == ("gzip", 1, False)
        assert (lo.compression, lo.compression_opts, lo.shuffle) == ("gzip", 1, False)
        assert hi.id.get_type() == lo.id.get_type()
        values = {"s": "text é", "i": 3, "f": np.float32(np.nan), "a": np.array([0, 1], np.int8)}
        for key, value in values.items():
            hi.attrs[key] = value
        set_attrs(lo, values)
        for key in values:
            h, low = hi.attrs.get_id(key), lo.attrs.get_id(key)
            assert h.get_type() == low.get_type() and h.shape == low.shape, key
            np.testing.assert_array_equal(hi.attrs[key], lo.attrs[key])
        s = new_dataset(f, "s", h5py.string_dtype(), data=np.array(["a", "bc"], dtype=object))
        assert s.id.get_type() == f.create_dataset("s2", data=["a", "bc"]).id.get_type()
        assert list(s.asstr()[()]) == ["a", "bc"]
