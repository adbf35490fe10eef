"""The MCAP product writer: every channel decodes with Foxglove's official schema package,
the colour image is the float image through the documented colour map, the grid is its
bird's-eye resampling."""

from __future__ import annotations

import base64
import io
import json
import math
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from _foxglove_official import decode_file
from mcap.reader import NonSeekingReader, make_reader
from PIL import Image

from radarcli.io.foxglove_image import TURBO_PALETTE, ColourScale, db_to_levels, levels_to_db
from radarcli.io.foxglove_json import FRAME_ID, with_data
from radarcli.io.mcap_products import McapProductWriter
from radarcli.io.schemas import schema_bytes
from radarcli.products import CycleResult, TargetList

BINS, ANGLES = 16, 9
RANGE_M = np.linspace(0.0, 75.0, BINS)
AZIMUTH_DEG = np.linspace(-20.0, 20.0, ANGLES)
SCALE = ColourScale(-10.0, 40.0)


def _image(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = (rng.normal(size=(BINS, ANGLES)) * 20.0).astype(np.float32)
    img[0, 0], img[1, 1] = -np.inf, np.inf  # clipped to the first and last level
    return img


@pytest.mark.parametrize("data", [b"", b"\x00\xff" * 7, bytes(range(256))])
def test_with_data_is_the_json_encoding(data: bytes) -> None:
    head = {"timestamp": {"sec": 12, "nsec": 5}, "frame_id": FRAME_ID, "format": "png"}
    got = b"".join(with_data(head, data))
    want = {**head, "data": base64.b64encode(data).decode()}
    assert got == json.dumps(want, separators=(",", ":")).encode()


@pytest.mark.parametrize("n", [0, 1, 17])
def test_points_message_is_the_json_encoding(n: int) -> None:
    from radarcli.io.foxglove_json import points_message

    pts = np.random.default_rng(n).normal(size=(n, 6)).astype("<f4")
    stamp = {"sec": 1_167_609_600, "nsec": 50_000_000}
    got = b"".join(points_message(stamp, pts))
    want = {
        "timestamp": stamp,
        "frame_id": "radar",
        "pose": {
            "position": {"x": 0.0, "y": 0.0, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        },
        "point_stride": 24,
        "fields": [
            {"name": name, "offset": 4 * i, "type": 7}
            for i, name in enumerate(["x", "y", "z", "power", "snr", "radial_velocity"])
        ],
        "data": base64.b64encode(pts.tobytes()).decode(),
    }
    assert got == json.dumps(want, separators=(",", ":")).encode()


@pytest.mark.parametrize("lifetime_ns", [0, 75_000_000, 1_500_000_000, 271_828_182])
def test_truth_scene_and_tf_templates_are_the_json_encoding(lifetime_ns: int) -> None:
    """The templates give json's bytes, for odd ids, negative and integer coordinates;
    a lifetime that collides with a sentinel falls back to json."""
    from radarcli.io.foxglove_json import (
        dumps,
        host_transform,
        host_transform_json,
        truth_entity_template,
        truth_scene,
        truth_scene_json,
    )
    from radarcli.products import TruthObject

    truth = (
        TruthObject("car", 40.0, 2.0, 40.05, 2.86, 0.5),
        TruthObject('tr"uck\\é', -0.0, -3, 3.0, -90.0, -1.0),
        TruthObject("x", 1e-9, 123456.789, 123456.789, 90.0, 0.0),
    )
    stamp = {"sec": 1_167_609_600, "nsec": 50_000_000}
    template = truth_entity_template(lifetime_ns)
    if lifetime_ns == 271_828_182:  # the nsec sentinel
        assert template is None
        return
    assert template is not None
    for objs in (truth, truth[:1], ()):
        want = dumps(truth_scene(stamp, objs, lifetime_ns))
        assert truth_scene_json(stamp, objs, template) == want
    for x in (0.0, 22.0 * 0.05, -1.5e-7, 1234567.125):
        assert host_transform_json(stamp, x) == dumps(host_transform(stamp, x))


def _messages(path: Path, schema_name: str, topic: str | None = None) -> list[dict[str, Any]]:
    """The messages of ``schema_name`` (on ``topic``), decoded and checked by the official
    readers."""
    return [p for t, name, p in decode_file(path) if name == schema_name and topic in (None, t)]


def _write(path: Path, cycles: int, truth: Any = None) -> list[np.ndarray]:
    images = [_image(i) for i in range(cycles)]
    with McapProductWriter(
        path,
        range_m=RANGE_M,
        azimuth_deg=AZIMUTH_DEG,
        radar_config={"num_channels": 8, "cycle_period_s": 0.05},
        pipeline_config={"name": "proposed"},
        source="in.mcap",
        image=True,
        colour_scale=SCALE,
    ) as w:
        for i, img in enumerate(images):
            result = CycleResult(
                index=i,
                time_s=0.05 * i,
                image_db=img,
                targets=TargetList.empty(),
                detected_bins=np.zeros(0, dtype=np.int64),
                num_sources=np.zeros(0, dtype=np.int64),
                reset=False,
            )
            w.write(result, truth)
    return images


def test_colour_image_is_the_float_image_through_the_colour_map(tmp_path: Path) -> None:
    """Pillow decodes the PNG; its palette index is the documented level of each pixel of
    the flipped float image (range up, left first), and its RGB is the turbo palette."""
    path = tmp_path / "out.mcap"
    images = _write(path, 4)
    pngs = _messages(path, "foxglove.CompressedImage")
    assert len(pngs) == 4
    for img, msg in zip(images, pngs, strict=True):
        assert msg["format"] == "png" and msg["frame_id"] == "radar"
        png = Image.open(io.BytesIO(base64.b64decode(msg["data"])))
        assert png.mode == "P" and png.size == (ANGLES, BINS)
        index = np.asarray(png)
        flipped = img[::-1, ::-1]
        # the documented formula, written out here
        want = np.clip(np.floor((flipped - SCALE.low_db) / SCALE.step_db + 0.5), 0, 255)
        np.testing.assert_array_equal(index, want.astype(np.uint8))
        assert index[-1, -1] == 0 and index[-2, -2] == 255  # -inf and +inf
        finite = np.isfinite(flipped) & (flipped > SCALE.low_db) & (flipped < SCALE.high_db)
        err = np.abs(levels_to_db(index, SCALE) - flipped)[finite]
        assert err.max() <= SCALE.step_db / 2 + 1e-5
        np.testing.assert_array_equal(np.asarray(png.convert("RGB")), TURBO_PALETTE[index])
    # turbo's ends: near black at low_db, dark red at high_db, green in the middle
    assert TURBO_PALETTE[0].tolist() == [35, 23, 27]
    assert TURBO_PALETTE[255].tolist() == [144, 13, 0]
    assert TURBO_PALETTE[128].argmax() == 1


def test_pipeline_message_documents_the_colour_scale_and_grid(tmp_path: Path) -> None:
    path = tmp_path / "out.mcap"
    _write(path, 2)
    (pipe,) = _messages(path, "radarcli.Pipeline")
    assert pipe["image_colour_scale"] == {
        "low_db": -10.0,
        "high_db": 40.0,
        "levels": 256,
        "step_db": 50.0 / 255,
        "colour_map": "turbo",
    }
    grid = pipe["grid"]
    assert grid["cell_m"] == pytest.approx(5.0)  # the range bin spacing
    assert grid["y_min_m"] == pytest.approx(-75.0 * math.sin(math.radians(20.0)))
    assert (grid["columns"], grid["rows"]) == (15, 11)
    assert grid["z_m"] == -0.05


def test_grid_cells_are_the_image_levels(tmp_path: Path) -> None:
    """Every cell holds the level of a pixel of the image or 0; the cell of each pixel
    holds at least that pixel's level (the maximum of its pixels)."""
    path = tmp_path / "out.mcap"
    images = _write(path, 2)
    grids = _messages(path, "foxglove.Grid")
    assert len(grids) == 2
    for img, g in zip(images, grids, strict=True):
        assert g["frame_id"] == "radar" and g["cell_stride"] == 1
        assert g["row_stride"] == g["column_count"]
        assert g["fields"] == [{"name": "level", "offset": 0, "type": "UINT8"}]
        cols, cell = g["column_count"], g["cell_size"]["x"]
        level = np.frombuffer(base64.b64decode(g["data"]), np.uint8).reshape(-1, cols)
        levels = db_to_levels(img, SCALE)
        y0 = g["pose"]["position"]["y"]
        az = np.radians(AZIMUTH_DEG)
        for i, r in enumerate(RANGE_M):
            for j in range(ANGLES):
                x, y = r * math.cos(az[j]), r * math.sin(az[j])
                cx, cy = int(x // cell), int((y - y0) // cell)
                if cx < cols and cy < level.shape[0]:
                    assert level[cy, cx] >= levels[i, j]
        assert set(np.unique(level)) <= set(np.unique(levels)) | {0}
        assert level[0, 0] == 0  # the corner (0, y_min) lies outside the +-20 deg wedge
        assert level[level.shape[0] // 2, cols // 2] > 0  # boresight, mid range


def test_same_bytes_run_to_run(tmp_path: Path) -> None:
    _write(tmp_path / "a.mcap", 3)
    _write(tmp_path / "b.mcap", 3)
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_truth_scene_has_a_box_and_a_label_per_object(tmp_path: Path) -> None:
    from radarcli.products import TruthObject

    truth = (
        TruthObject("car", 40.0, 2.0, math.hypot(40.0, 2.0), math.degrees(math.atan2(2, 40)), 0.5),
        TruthObject("truck", 20.0, -3.0, math.hypot(20.0, 3.0), -8.53, -1.0),
    )
    path = tmp_path / "out.mcap"
    _write(path, 2, truth)
    scenes = _messages(path, "foxglove.SceneUpdate", "/ground_truth/scene")
    assert len(scenes) == 2
    for msg in scenes:
        ents = {e["id"]: e for e in msg["entities"]}
        assert set(ents) == {"truth/car", "truth/truck"}
        for o in truth:
            e = ents[f"truth/{o.object_id}"]
            (box,) = e["cubes"]
            assert (box["pose"]["position"]["x"], box["pose"]["position"]["y"]) == (o.x_m, o.y_m)
            assert e["texts"][0]["text"].startswith(o.object_id)
            assert e["lifetime"] == {"sec": 0, "nsec": 75_000_000}  # 1.5 cycles of 50 ms
    with open(path, "rb") as f:
        topics = [c.topic for _, c, _ in NonSeekingReader(f, validate_crcs=True).iter_messages()]
    assert topics.count("/ground_truth/scene") == 2 and topics[0] == "/radar/pipeline"


def test_ground_truth_channels_only_with_ground_truth(tmp_path: Path) -> None:
    """A real recording's output has no empty ground-truth channels; a simulated one's has
    both, registered with the first truth and listed in the summary (seeking reader)."""
    from radarcli.products import TruthObject

    _write(tmp_path / "real.mcap", 2)
    car = (TruthObject("car", 40.0, 2.0, math.hypot(40.0, 2.0), 2.86, 0.5),)
    _write(tmp_path / "sim.mcap", 2, car)
    truth_topics = {"/ground_truth/targets", "/ground_truth/scene"}
    for name, want in (("real.mcap", set()), ("sim.mcap", truth_topics)):
        with open(tmp_path / name, "rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        topics = {c.topic for c in summary.channels.values()}
        assert topics & truth_topics == want, name
        assert "/radar/tracks" in topics and "/radar/targets" in topics
        counts = summary.statistics.channel_message_counts
        assert {summary.channels[k].topic: v for k, v in counts.items()}.keys() == topics


def _targets(cycle: int, velocity: list[float], cluster: list[int]) -> TargetList:
    n = len(velocity)
    rng = np.arange(n, dtype=np.float64)
    az = np.linspace(-10.0, 10.0, n) if n > 1 else np.zeros(n)
    r = 20.0 + 5.0 * rng
    return TargetList(
        cycle=np.full(n, cycle, dtype=np.int64),
        time=np.full(n, 0.05 * cycle),
        range=r,
        azimuth=az,
        x=r * np.cos(np.radians(az)),
        y=r * np.sin(np.radians(az)),
        power=-40.0 + rng,
        snr=20.0 + rng,
        radial_velocity=np.asarray(velocity, dtype=np.float64),
        cluster_size=np.asarray(cluster, dtype=np.int64),
        track_id=np.arange(n, dtype=np.int64) - 1,
    )


_VELOCITIES = [[-3.25, math.nan, 12.5], [], [math.nan]]
_CLUSTERS = [[1, 4, 2], [], [1]]


def _write_targets(path: Path) -> None:
    with McapProductWriter(
        path,
        range_m=np.linspace(0.0, 75.0, BINS),
        azimuth_deg=np.linspace(-20.0, 20.0, ANGLES),
        radar_config={"num_channels": 8},
        pipeline_config={"name": "proposed"},
        source="in.mcap",
        image=False,
    ) as w:
        for i, (v, c) in enumerate(zip(_VELOCITIES, _CLUSTERS, strict=True)):
            result = CycleResult(
                index=i,
                time_s=0.05 * i,
                image_db=None,
                targets=_targets(i, v, c),
                detected_bins=np.zeros(0, dtype=np.int64),
                num_sources=np.zeros(0, dtype=np.int64),
                reset=False,
            )
            w.write(result, None)


def test_targets_carry_radial_velocity_and_cluster_size(tmp_path: Path) -> None:
    """NaN velocity is null in the target list (valid JSON and schema-valid) and NaN in
    the point cloud; finite velocities and cluster sizes come back exactly."""
    path = tmp_path / "targets.mcap"
    _write_targets(path)
    lists, clouds = [], []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f, validate_crcs=True).iter_messages(
            topics=["/radar/targets", "/radar/targets/points"]
        ):
            assert schema is not None
            assert schema.data == schema_bytes(schema.name)
            text = message.data.decode()
            assert "NaN" not in text
            payload = json.loads(text)
            jsonschema.Draft202012Validator(json.loads(schema.data)).validate(payload)
            (lists if channel.topic == "/radar/targets" else clouds).append(payload)
    assert len(lists) == len(clouds) == 3
    for msg, v, c in zip(lists, _VELOCITIES, _CLUSTERS, strict=True):
        got_v = [t["radial_velocity_mps"] for t in msg["targets"]]
        assert got_v == [None if math.isnan(x) else x for x in v]
        assert [t["cluster_size"] for t in msg["targets"]] == c
        assert all(type(t["cluster_size"]) is int for t in msg["targets"])
    for cloud, msg, v in zip(clouds, lists, _VELOCITIES, strict=True):
        fields = {fl["name"]: fl for fl in cloud["fields"]}
        assert list(fields) == ["x", "y", "z", "power", "snr", "radial_velocity"]
        assert all(fl["type"] == 7 for fl in fields.values())  # FLOAT32
        assert cloud["point_stride"] == 24
        raw = base64.b64decode(cloud["data"])
        assert len(raw) == 24 * len(v)
        pts = np.frombuffer(raw, "<f4").reshape(-1, 6)
        col = fields["radial_velocity"]["offset"] // 4
        np.testing.assert_array_equal(pts[:, col], np.asarray(v, dtype=np.float32))
        x = fields["x"]["offset"] // 4
        np.testing.assert_allclose(pts[:, x], [t["x_m"] for t in msg["targets"]], rtol=1e-6)


def test_target_schema_requires_the_new_fields_and_rejects_bad_values() -> None:
    schema = json.loads(schema_bytes("radarcli.TargetList"))
    item = schema["properties"]["targets"]["items"]
    assert set(item["required"]) == set(item["properties"])
    assert all(spec.get("description") for spec in item["properties"].values())
    validator = jsonschema.Draft202012Validator(schema)
    target = {
        "range_m": 20.0,
        "azimuth_deg": 1.0,
        "x_m": 20.0,
        "y_m": 0.3,
        "power_db": -40.0,
        "snr_db": 20.0,
        "radial_velocity_mps": None,
        "cluster_size": 1,
        "track_id": -1,
    }

    def msg(**change: object) -> dict:
        t = {k: v for k, v in (target | change).items() if v is not ...}
        return {
            "cycle_index": 0,
            "timestamp": {"sec": 0, "nsec": 0},
            "frame_id": "radar",
            "target_count": 1,
            "targets": [t],
        }

    assert validator.is_valid(msg())
    assert validator.is_valid(msg(radial_velocity_mps=-7.5))
    assert not validator.is_valid(msg(radial_velocity_mps="NaN"))
    assert not validator.is_valid(msg(radial_velocity_mps=...))  # required
    assert not validator.is_valid(msg(cluster_size=0))
    assert not validator.is_valid(msg(cluster_size=1.5))
    assert not validator.is_valid(msg(cluster_size=...))
    assert validator.is_valid(msg(track_id=17))
    assert not validator.is_valid(msg(track_id=-2))
    assert not validator.is_valid(msg(track_id=...))
