"""HDF5 opens in xarray as specified; MCAP validates against its schemas and streams."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import h5py
import jsonschema
import numpy as np
import pytest
import xarray as xr
from mcap.reader import NonSeekingReader, make_reader

from radarcli.pipeline_config import preset
from radarcli.process import process_recording


@pytest.fixture(scope="module")
def outputs(scenes: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("outputs")
    out = {"h5": tmp / "sbs.h5", "mcap": tmp / "sbs.mcap", "h5-noimg": tmp / "noimg.h5"}
    process_recording(scenes["side-by-side"], out["h5"], preset("proposed"))
    process_recording(scenes["side-by-side"], out["mcap"], preset("proposed"))
    process_recording(scenes["side-by-side"], out["h5-noimg"], preset("proposed"), image=False)
    return out


def test_hdf5_in_xarray(outputs: dict[str, Path]) -> None:
    with xr.open_dataset(outputs["h5"], engine="h5netcdf") as ds:
        assert ds["image"].dims == ("time", "range", "azimuth")
        assert ds["image"].dtype == np.float32
        # The grid follows the scene's field of view, +-60 deg by 0.1 deg.
        assert ds.sizes == {"time": 60, "range": 256, "azimuth": 1201}
        # CF time: decoded to datetimes, seconds since the first cycle (t = 0 in a simulation)
        assert ds["time"].encoding["units"] == "seconds since 1970-01-01T00:00:00Z"
        assert ds["range"].attrs["units"] == "m"
        assert ds["azimuth"].attrs["units"] == "degree"
        assert ds["image"].attrs["units"] == "0.1 lg(re 1)"  # UDUNITS for dB re 1 (MUSIC)
        steps_s = np.diff(ds["time"].values) / np.timedelta64(1, "s")
        np.testing.assert_allclose(steps_s, 0.05, atol=1e-9)
        assert json.loads(ds.attrs["pipeline_config"])["alpha"] == 0.9
        assert json.loads(ds.attrs["radar_config"])["num_channels"] == 8
        assert ds.attrs["source"] == "side-by-side.mcap"
        assert "radarcli_version" in ds.attrs
        # The image of the last cycle peaks at the vehicles' range (50 m).
        last = ds["image"].isel(time=-1)
        peak = last.where(last == last.max(), drop=True)
        assert abs(float(peak["range"].values[0]) - 50.0) < 1.0
    with xr.open_dataset(outputs["h5"], group="targets", engine="h5netcdf") as tg:
        names = ["cycle", "time", "range", "azimuth", "x", "y", "power", "snr"]
        units = ["1", None, "m", "degree", "m", "m", "0.1 lg(re 1 V2)", "0.1 lg(re 1)"]
        for name, unit in zip(names, units, strict=True):
            assert tg[name].dims == ("target",)
            if unit is not None:
                assert tg[name].attrs["units"] == unit
        assert tg["time"].encoding["units"] == "seconds since 1970-01-01T00:00:00Z"
        near = np.abs(tg["range"].values - 50.0) < 1.0
        assert near.sum() >= 100  # two vehicles x ~50 cycles
        np.testing.assert_allclose(
            np.hypot(tg["x"].values, tg["y"].values),
            tg["range"].values,
            rtol=1e-6,  # float32 chain
        )


def test_hdf5_chunked_compressed(outputs: dict[str, Path]) -> None:
    with h5py.File(outputs["h5"]) as f:
        img = f["image"]
        assert img.chunks == (1, 256, 1201)
        assert img.compression == "gzip"
        assert img.maxshape[0] is None


def test_hdf5_without_image(outputs: dict[str, Path]) -> None:
    with xr.open_dataset(outputs["h5-noimg"], engine="h5netcdf") as ds:
        assert "image" not in ds
        assert ds.sizes["time"] == 60
    with (
        xr.open_dataset(outputs["h5-noimg"], group="targets", engine="h5netcdf") as a,
        xr.open_dataset(outputs["h5"], group="targets", engine="h5netcdf") as b,
    ):
        np.testing.assert_array_equal(a["azimuth"].values, b["azimuth"].values)


def test_mcap_validates_and_streams(outputs: dict[str, Path]) -> None:
    counts: dict[str, int] = {}
    with open(outputs["mcap"], "rb") as f:
        # Decode with the embedded schemas alone, as any MCAP reader would.
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            payload = json.loads(message.data)
            jsonschema.validate(payload, json.loads(schema.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/radar/image":
                assert schema.name == "foxglove.RawImage"
                assert payload["encoding"] == "32FC1"
                assert payload["step"] == 4 * payload["width"]
                img = np.frombuffer(base64.b64decode(payload["data"]), "<f4")
                assert img.size == payload["width"] * payload["height"] == 256 * 1201
            if channel.topic == "/radar/targets/points":
                assert schema.name == "foxglove.PointCloud"
                n = len(base64.b64decode(payload["data"])) // payload["point_stride"]
                assert {fl["name"] for fl in payload["fields"]} >= {"x", "y", "z"}
                assert n >= 0
            if channel.topic == "/radar/pipeline":
                assert len(payload["image_rows_range_m"]) == 256
                assert payload["image_cols_azimuth_deg"][0] == pytest.approx(60.0)
    assert counts == {
        "/radar/pipeline": 1,
        "/radar/image": 60,
        "/radar/targets": 60,
        "/radar/targets/points": 60,
        "/ground_truth/targets": 60,
    }
    with open(outputs["mcap"], "rb") as f:
        n = sum(1 for _ in NonSeekingReader(f).iter_messages())
    assert n == sum(counts.values())


def test_mcap_image_orientation(outputs: dict[str, Path]) -> None:
    """Row 0 is the farthest range, column 0 the leftmost azimuth: the peak pixel maps
    back to 50 m and one of the vehicles' azimuths through /radar/pipeline's axes."""
    rows = cols = None
    last = None
    with open(outputs["mcap"], "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(
            topics=["/radar/pipeline", "/radar/image"]
        ):
            d = json.loads(message.data)
            if channel.topic == "/radar/pipeline":
                rows, cols = d["image_rows_range_m"], d["image_cols_azimuth_deg"]
            else:
                last = d
    assert rows is not None and cols is not None and last is not None
    img = np.frombuffer(base64.b64decode(last["data"]), "<f4").reshape(last["height"], -1)
    r, c = np.unravel_index(np.argmax(img), img.shape)
    assert abs(rows[r] - 50.0) < 1.0
    assert min(abs(cols[c] - 0.0), abs(cols[c] + 4.0)) < 0.6


@pytest.mark.parametrize("ext", ["h5", "mcap"])
def test_interrupted_run_leaves_nothing(
    scenes: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, ext: str
) -> None:
    """A crash (or Ctrl-C) mid-recording leaves no file under the output name, no temp file."""
    import radarcli.process as proc

    real = proc.run_pipeline

    def dying(*args: object, **kwargs: object):  # type: ignore[no-untyped-def]
        for n, item in enumerate(real(*args, **kwargs)):  # type: ignore[arg-type]
            if n == 7:
                raise KeyboardInterrupt
            yield item

    monkeypatch.setattr(proc, "run_pipeline", dying)
    out = tmp_path / f"o.{ext}"
    with pytest.raises(KeyboardInterrupt):
        process_recording(scenes["two-sources"], out, preset("proposed"))
    assert list(tmp_path.iterdir()) == []
    # An existing output survives a failed --force run untouched.
    out.write_bytes(b"previous result")
    with pytest.raises(KeyboardInterrupt):
        process_recording(scenes["two-sources"], out, preset("proposed"), force=True)
    assert out.read_bytes() == b"previous result"
    assert [p.name for p in tmp_path.iterdir()] == [out.name]
