"""RadarConfig.field_of_view_deg in recordings: written, read back, absent in old files."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.writer import Writer

from radarcli.errors import RecordingError
from radarcli.io.mcap_codec import decode_config, encode_config
from radarcli.io.recording import open_recording
from radarcli.io.schemas import load_schema, schema_bytes
from radarcli.radar import RadarConfig

SMALL = {"samples_per_chirp": 32, "num_channels": 4, "chirps_per_cycle": 3, "adc_bits": 12}


def _old_recording(path: Path, config: RadarConfig) -> Path:
    """A recording as radarcli wrote it before field_of_view_deg: no key, no schema property."""
    old = config.to_dict()
    del old["field_of_view_deg"]
    schema = load_schema("radarcli.RadarConfig")
    del schema["properties"]["field_of_view_deg"]
    schema["required"].remove("field_of_view_deg")
    jsonschema.Draft202012Validator(schema).validate(old)
    codes = np.zeros((3, 4, 32, 2), "<i2")
    adc = {
        "cycle_index": 0,
        "timestamp": {"sec": 0, "nsec": 0},
        "shape": [3, 4, 32],
        "sample_format": "ci16_le",
        "data": base64.b64encode(codes.tobytes()).decode(),
    }
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("radarcli.RadarConfig", "jsonschema", json.dumps(schema).encode())
        cfg_ch = w.register_channel("/radar/config", "json", sid)
        sid = w.register_schema(
            "radarcli.AdcCycle", "jsonschema", schema_bytes("radarcli.AdcCycle")
        )
        adc_ch = w.register_channel("/radar/adc", "json", sid)
        w.add_message(cfg_ch, 0, json.dumps(old).encode(), 0)
        w.add_message(adc_ch, 0, json.dumps(adc).encode(), 0)
        w.finish()
    return path


def test_field_of_view_round_trips_through_a_recording(make_recording):
    cfg = RadarConfig(**SMALL, field_of_view_deg=60.0)
    rec = make_recording(config=cfg, cycles=2)
    with open_recording(rec.path) as r:
        assert r.config == cfg
        assert r.config.field_of_view_deg == 60.0
        assert r.config.azimuth_limit_deg == 60.0
    assert json.loads(encode_config(cfg))["field_of_view_deg"] == 60.0


def test_recording_written_without_the_field_reads_back_none(tmp_path):
    path = _old_recording(tmp_path / "old.mcap", RadarConfig(**SMALL))
    with open_recording(path) as r:
        assert r.config.field_of_view_deg is None
        assert r.config.azimuth_limit_deg == 90.0  # d = lambda/2: the whole half plane
        assert r.config == RadarConfig(**SMALL)
        (cycle,) = r.cycles()
    assert cycle.adc.shape == (3, 4, 32)


def test_invalid_field_of_view_in_a_config_message_names_file_and_field():
    data = RadarConfig(**SMALL).to_dict() | {"field_of_view_deg": 120.0}
    with pytest.raises(RecordingError) as info:
        decode_config(json.dumps(data).encode(), source="f.mcap: /radar/config")
    assert str(info.value).startswith("f.mcap: /radar/config: field_of_view_deg = 120.0 is invalid")


def test_schema_accepts_null_and_half_angles_only():
    validator = jsonschema.Draft202012Validator(load_schema("radarcli.RadarConfig"))
    base = RadarConfig().to_dict()
    assert base["field_of_view_deg"] is None
    validator.validate(base)
    validator.validate(base | {"field_of_view_deg": 60.0})
    validator.validate(base | {"field_of_view_deg": 90})
    for bad in (0, -1, 91, "60"):
        assert not validator.is_valid(base | {"field_of_view_deg": bad})
    without = dict(base)
    del without["field_of_view_deg"]
    assert not validator.is_valid(without)  # radarcli always writes it now
