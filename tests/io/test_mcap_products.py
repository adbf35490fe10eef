"""The MCAP product writer's image message: valid foxglove.RawImage JSON, built without json."""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader

from radarcli.io.mcap_products import FRAME_ID, McapProductWriter, image_message
from radarcli.io.precision import round_mantissa
from radarcli.io.schemas import schema_bytes
from radarcli.products import CycleResult, TargetList

BINS, ANGLES = 16, 9


def _image(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = (rng.normal(size=(BINS, ANGLES)) * 20.0).astype(np.float32)
    img[0, 0], img[1, 1] = -np.inf, np.inf  # carried bit for bit, not through json
    return img


def _json_way(stamp: dict[str, int], image: np.ndarray) -> bytes:
    """The message as the writer used to build it: the whole dict through json."""
    h, w = image.shape
    payload = {
        "timestamp": stamp,
        "frame_id": FRAME_ID,
        "width": w,
        "height": h,
        "encoding": "32FC1",
        "step": 4 * w,
        "data": base64.b64encode(image.tobytes()).decode("ascii"),
    }
    return json.dumps(payload, separators=(",", ":"), allow_nan=False).encode()


@pytest.mark.parametrize("shape", [(BINS, ANGLES), (256, 401), (1, 1), (3, 0)])
def test_image_message_is_the_json_encoding(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(1)
    image = rng.normal(size=shape).astype("<f4")
    stamp = {"sec": 12, "nsec": 50_000_000}
    data = b"".join(image_message(stamp, image))
    assert data == _json_way(stamp, image)
    payload = json.loads(data)
    jsonschema.validate(payload, json.loads(schema_bytes("foxglove.RawImage")))
    decoded = np.frombuffer(base64.b64decode(payload["data"]), "<f4").reshape(shape)
    np.testing.assert_array_equal(decoded, image)


def test_image_message_refuses_other_layouts() -> None:
    image = np.zeros((4, 6), dtype="<f4")
    for bad in (image[:, ::2], image.astype("<f8"), image.astype(">f4"), image.ravel()):
        with pytest.raises(ValueError, match="C-contiguous 2-D little-endian float32"):
            image_message({"sec": 0, "nsec": 0}, bad)


def _write(path: Path, cycles: int) -> list[np.ndarray]:
    images = [_image(i) for i in range(cycles)]
    with McapProductWriter(
        path,
        range_m=np.linspace(0.0, 75.0, BINS),
        azimuth_deg=np.linspace(-20.0, 20.0, ANGLES),
        radar_config={"num_channels": 8},
        pipeline_config={"name": "proposed"},
        source="in.mcap",
        image=True,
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
            w.write(result, None)
    return images


def test_written_images_decode_to_the_rounded_image(tmp_path: Path) -> None:
    """Through a real file: schema-valid, flipped as documented, 12 mantissa bits kept."""
    path = tmp_path / "out.mcap"
    images = _write(path, 5)
    got = []
    with open(path, "rb") as f:
        for schema, _, message in make_reader(f, validate_crcs=True).iter_messages(
            topics=["/radar/image"]
        ):
            assert schema is not None and schema.name == "foxglove.RawImage"
            payload = json.loads(message.data)
            jsonschema.validate(payload, json.loads(schema.data))
            assert (payload["width"], payload["height"]) == (ANGLES, BINS)
            assert message.data == _json_way(payload["timestamp"], _rounded(images[len(got)]))
            got.append(np.frombuffer(base64.b64decode(payload["data"]), "<f4").reshape(BINS, -1))
    assert len(got) == 5
    for img, back in zip(images, got, strict=True):
        np.testing.assert_array_equal(back, _rounded(img))
    with open(path, "rb") as f:
        topics = [c.topic for _, c, _ in NonSeekingReader(f, validate_crcs=True).iter_messages()]
    assert topics.count("/radar/image") == 5 and topics[0] == "/radar/pipeline"


def _rounded(img: np.ndarray) -> np.ndarray:
    return round_mantissa(img[::-1, ::-1])


def test_same_bytes_run_to_run(tmp_path: Path) -> None:
    _write(tmp_path / "a.mcap", 3)
    _write(tmp_path / "b.mcap", 3)
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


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
