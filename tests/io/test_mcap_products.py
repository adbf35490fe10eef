"""The MCAP product writer's image message: valid foxglove.RawImage JSON, built without json."""

from __future__ import annotations

import base64
import json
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
