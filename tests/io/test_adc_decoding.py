"""decode_adc: the fast split of the samples' text gives what the whole-message JSON gives,
values and errors alike."""

from __future__ import annotations

import json

import numpy as np
import pytest

from radarcli.errors import RecordingError
from radarcli.io import mcap_codec
from radarcli.io.mcap_codec import decode_adc, encode_adc
from radarcli.radar import RadarConfig

CONFIG = RadarConfig(
    samples_per_chirp=32, num_channels=4, chirps_per_cycle=3, adc_bits=12, adc_full_scale_v=1.0
)
SHAPE = (CONFIG.chirps_per_cycle, CONFIG.num_channels, CONFIG.samples_per_chirp, 2)


def _message() -> bytes:
    codes = np.random.default_rng(3).integers(-2048, 2048, SHAPE).astype("<i2")
    return encode_adc(7, 1_500_000_000, codes, "ci16_le")


def _whole(data: bytes) -> object:
    """decode_adc through the whole-message JSON only (the reference)."""
    try:
        obj = mcap_codec._parse_json(data, source="m")
        index, time_ns, adc = mcap_codec._decode_adc(obj, None, CONFIG, source="m")
        return index, time_ns, adc.tobytes()
    except RecordingError as err:
        return str(err)


def _decoded(data: bytes) -> object:
    try:
        index, time_ns, adc = decode_adc(data, CONFIG, source="m")
        return index, time_ns, adc.tobytes()
    except RecordingError as err:
        return str(err)


def test_written_messages_are_split() -> None:
    data = _message()
    split = mcap_codec._split_data(data)
    assert split is not None and "data" not in split[0]
    assert _decoded(data) == _whole(data)
    assert isinstance(_decoded(data), tuple)


def _variants(data: bytes) -> list[bytes]:
    head, text = data.split(b', "data": "')
    obj = json.loads(data)
    return [
        data.replace(b'"data": "', b'"data": "A', 1),  # bad base64 length
        data[:-2] + b'=="}',  # padding
        head + b', "data": "' + text[:40] + b"\\n" + text[40:],  # an escape
        head + b', "data": "' + text[:40] + b"\x01" + text[40:],  # a control character
        head + b', "data": "' + text[:40] + "é".encode() + text[40:],  # not ASCII
        head + b', "data": "' + text[:40] + b"\xff" + text[40:],  # not UTF-8
        head + b', "data": "", "data": "' + text,  # the member twice
        head.replace(b'"shape": [3, 4, 32]', b'"shape": [3, 4, 31]') + b', "data": "' + text,
        head + b', "data": "' + text[:-2] + b'"} ',  # trailing space
        head + b', "data": "' + text[:-2],  # cut short
        b'{"data": "' + text,  # nothing but data
        b"[" + data + b"]",
        json.dumps(obj, indent=1).encode(),  # another writer's layout
        json.dumps({**obj, "data": obj["data"].replace("/", "\\/")}).encode(),
    ]


@pytest.mark.parametrize("case", range(14))
def test_damaged_or_foreign_messages_decode_as_the_whole_json_says(case: int) -> None:
    data = _variants(_message())[case]
    assert _decoded(data) == _whole(data)
