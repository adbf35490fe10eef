"""HDF5 opens in xarray as specified; MCAP validates against its schemas and streams."""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import xarray as xr
from _foxglove_official import decode_file
from mcap.reader import NonSeekingReader
from PIL import Image

from radarcli.io.foxglove_image import TURBO_PALETTE, ColourScale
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
        # CF time: decoded to datetimes, seconds since the first cycle (a simulation starts
        # at its epoch, 2007-01-01)
        assert ds["time"].encoding["units"] == "seconds since 2007-01-01T00:00:00Z"
        assert ds["time"].values[0] == np.datetime64("2007-01-01T00:00:00")
        assert ds["range"].attrs["units"] == "m"
        assert ds["azimuth"].attrs["units"] == "degree"
        assert ds["image"].attrs["units"] == "0.1 lg(re 1)"  # UDUNITS for dB re 1 (MUSIC)
        steps_s = np.diff(ds["time"].values) / np.timedelta64(1, "s")
        np.testing.assert_allclose(steps_s, 0.05, atol=1e-6)  # float64 epoch seconds: 0.24 us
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
        assert tg["time"].encoding["units"] == "seconds since 2007-01-01T00:00:00Z"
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


_DECODED: dict[Path, list[tuple[str, str, dict[str, Any]]]] = {}


def _mcap_messages(path: Path) -> list[tuple[str, str, dict[str, Any]]]:
    """(topic, schema name, payload) of every message, decoded from the file alone by the
    official readers (tests/_foxglove_official.py); once per file."""
    if path not in _DECODED:
        _DECODED[path] = decode_file(path)
    return _DECODED[path]


def test_mcap_validates_and_streams(outputs: dict[str, Path]) -> None:
    messages = _mcap_messages(outputs["mcap"])
    counts: dict[str, int] = {}
    for topic, _, _ in messages:
        counts[topic] = counts.get(topic, 0) + 1
    assert counts == {
        "/radar/pipeline": 1,
        "/radar/image": 60,
        "/radar/grid": 60,
        "/radar/targets": 60,
        "/radar/targets/points": 60,
        "/ground_truth/targets": 60,
        "/ground_truth/scene": 60,
        "/radar/tracks": 60,
        "/radar/tracks/scene": 60,
        "/tf": 60,  # the simulated host's motion
    }
    schemas = {topic: name for topic, name, _ in messages}
    assert schemas["/radar/image"] == "foxglove.CompressedImage"
    assert schemas["/radar/grid"] == "foxglove.Grid"
    assert schemas["/ground_truth/scene"] == "foxglove.SceneUpdate"
    assert schemas["/radar/targets/points"] == "foxglove.PointCloud"
    pipe = messages[0][2]
    assert len(pipe["image_rows_range_m"]) == 256
    assert pipe["image_cols_azimuth_deg"][0] == pytest.approx(60.0)
    with open(outputs["mcap"], "rb") as f:
        n = sum(1 for _ in NonSeekingReader(f).iter_messages())
    assert n == sum(counts.values())


def _last(messages: list[tuple[str, str, dict[str, Any]]], topic: str) -> dict[str, Any]:
    return [p for t, _, p in messages if t == topic][-1]


def test_mcap_colour_image_is_the_hdf5_image_through_the_colour_map(
    outputs: dict[str, Path],
) -> None:
    """Row 0 is the farthest range, column 0 the leftmost azimuth: the brightest pixel of
    the last PNG (Pillow decodes it) is at 50 m and one of the cars' azimuths, and every
    pixel's palette index is the documented level of the HDF5 float image."""
    messages = _mcap_messages(outputs["mcap"])
    pipe = messages[0][2]
    rows, cols = pipe["image_rows_range_m"], pipe["image_cols_azimuth_deg"]
    scale = ColourScale(pipe["image_colour_scale"]["low_db"], pipe["image_colour_scale"]["high_db"])
    assert (scale.low_db, scale.high_db) == (0.0, 50.0)  # the documented default
    png = Image.open(io.BytesIO(base64.b64decode(_last(messages, "/radar/image")["data"])))
    assert png.mode == "P" and png.size == (1201, 256)
    index = np.asarray(png)
    r, c = np.unravel_index(np.argmax(index), index.shape)
    assert abs(rows[r] - 50.0) < 1.0
    assert min(abs(cols[c] - 0.0), abs(cols[c] + 4.0)) < 0.6
    with h5py.File(outputs["h5"]) as f:
        float_db = f["image"][-1][::-1, ::-1]  # the same orientation
    # a bin with no wave is NaN in the HDF5 and MUSIC's 0 dB (within 1e-6 dB) in the MCAP
    float_db = np.nan_to_num(float_db, nan=0.0)
    want = np.clip(np.floor((float_db - scale.low_db) / scale.step_db + 0.5), 0, 255)
    # HDF5 keeps 12 mantissa bits: a pixel on a level boundary may round the other way
    diff = np.abs(index.astype(int) - want)
    assert diff.max() <= 1 and (diff == 0).mean() > 0.999
    np.testing.assert_array_equal(np.asarray(png.convert("RGB")), TURBO_PALETTE[index])


def test_mcap_grid_is_hot_at_the_cars(outputs: dict[str, Path]) -> None:
    """The grid cell at each simulated car's x, y (within one cell) holds the image's peak
    level over the car's range bin and azimuth; the empty road between the cars' range and
    the radar is cold."""
    messages = _mcap_messages(outputs["mcap"])
    pipe = messages[0][2]
    rows = np.asarray(pipe["image_rows_range_m"])
    cols = np.asarray(pipe["image_cols_azimuth_deg"])
    png = Image.open(io.BytesIO(base64.b64decode(_last(messages, "/radar/image")["data"])))
    index = np.asarray(png)
    grid = _last(messages, "/radar/grid")
    cell, y0 = grid["cell_size"]["x"], grid["pose"]["position"]["y"]
    assert cell == pytest.approx(rows[0] - rows[1])  # the range bin spacing
    assert (grid["frame_id"], grid["pose"]["position"]["x"]) == ("radar", 0.0)
    assert grid["pose"]["position"]["z"] == pytest.approx(-0.05)  # below the targets
    assert y0 == pytest.approx(-rows.max() * np.sin(np.radians(60.0)))
    cells = np.frombuffer(base64.b64decode(grid["data"]), np.uint8)
    assert [f["name"] for f in grid["fields"]] == ["level"] and grid["cell_stride"] == 1
    level = cells.reshape(-1, grid["column_count"])
    truth = _last(messages, "/ground_truth/targets")["objects"]
    assert {o["object_id"] for o in truth} == {"vehicle1", "vehicle2"}
    for o in truth:
        ri = np.abs(rows - o["range_m"]).argmin()
        ci = np.abs(cols - o["azimuth_deg"]) < 1.0
        peak = index[ri - 1 : ri + 2][:, ci].max()
        assert peak > 150  # a car: well above the noise (level 0-40)
        cx, cy = int(o["x_m"] // cell), int((o["y_m"] - y0) // cell)
        assert level[cy - 1 : cy + 2, cx - 1 : cx + 2].max() == peak
    road = level[int(-y0 // cell) - 1 : int(-y0 // cell) + 2, int(20 // cell) : int(40 // cell)]
    assert road.max() < 100  # 20-40 m ahead in the host lane: nothing there


def test_mcap_tf_moves_the_radar_at_the_host_speed(outputs: dict[str, Path]) -> None:
    """side-by-side: the host drives at 22 m/s, so map -> radar grows 22 m/s * 0.05 s a cycle."""
    tfs = [p for t, _, p in _mcap_messages(outputs["mcap"]) if t == "/tf"]
    assert (tfs[0]["parent_frame_id"], tfs[0]["child_frame_id"]) == ("map", "radar")
    xs = np.array([tf["translation"]["x"] for tf in tfs])
    np.testing.assert_allclose(xs, 22.0 * 0.05 * np.arange(60), atol=1e-4)


def test_layout_names_the_output_channels(outputs: dict[str, Path]) -> None:
    """Every topic of the shipped layout is a channel of the output, and the Plot's field is
    in the target list."""
    from radarcli.foxglove_layout import layout

    messages = _mcap_messages(outputs["mcap"])
    topics = {t for t, _, _ in messages}
    panels = layout()["configById"]
    scene = next(v for k, v in panels.items() if k.startswith("3D!"))
    image = next(v for k, v in panels.items() if k.startswith("Image!"))
    plot = next(v for k, v in panels.items() if k.startswith("Plot!"))
    assert set(scene["topics"]) <= topics
    assert image["imageMode"]["imageTopic"] in topics
    (path,) = plot["paths"]
    topic, field = path["value"].split(".")
    counts = [p[field] for t, _, p in messages if t == topic]
    lists = [len(p["targets"]) for t, _, p in messages if t == topic]
    assert counts == lists and max(counts) >= 2  # the two cars


def test_mcap_truth_scene_at_the_cars(outputs: dict[str, Path]) -> None:
    messages = _mcap_messages(outputs["mcap"])
    scene = _last(messages, "/ground_truth/scene")
    truth = _last(messages, "/ground_truth/targets")["objects"]
    boxes = {e["id"]: e["cubes"][0]["pose"]["position"] for e in scene["entities"]}
    assert boxes == {
        f"truth/{o['object_id']}": {"x": o["x_m"], "y": o["y_m"], "z": 0.75} for o in truth
    }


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


def test_mcap_tracks_and_their_scene_at_the_cars(outputs: dict[str, Path]) -> None:
    """/radar/tracks lists every live track; /radar/tracks/scene draws the confirmed ones
    (a box, a label, a velocity arrow) where the cars are, and targets carry the ids."""
    messages = _mcap_messages(outputs["mcap"])
    tracks = _last(messages, "/radar/tracks")["tracks"]
    confirmed = [t for t in tracks if t["status"] == "confirmed"]
    assert len(confirmed) == 2
    for t in confirmed:
        assert abs(t["range_m"] - 50.0) < 1.5 and t["target_index"] >= 0
    scene = _last(messages, "/radar/tracks/scene")
    assert scene["deletions"] and len(scene["entities"]) == 2
    ids = {f"track-{t['track_id']}" for t in confirmed}
    assert {e["id"] for e in scene["entities"]} == ids
    for e in scene["entities"]:
        (box,), (label,), (arrow,) = e["cubes"], e["texts"], e["arrows"]
        assert abs(box["pose"]["position"]["x"] - 50.0) < 1.5
        assert label["text"].startswith("track ")
        assert arrow["pose"]["position"]["x"] == box["pose"]["position"]["x"]
    targets = _last(messages, "/radar/targets")["targets"]
    assert sorted(t["track_id"] for t in targets if t["track_id"] >= 0) == sorted(
        t["track_id"] for t in tracks if t["target_index"] >= 0
    )
