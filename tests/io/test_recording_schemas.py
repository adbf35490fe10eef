"""The JSON Schemas in schemas/: well-formed, in sync with the code, and obeyed by every message."""

from __future__ import annotations

import base64
import dataclasses
import json

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from radarcli.errors import RecordingError
from radarcli.io.schemas import SCHEMA_NAMES, load_schema, schema_bytes, schema_dir
from radarcli.products import TruthObject
from radarcli.radar import RadarConfig

DRAFT = "https://json-schema.org/draft/2020-12/schema"


@pytest.mark.parametrize("name", SCHEMA_NAMES)
def test_schema_is_draft_2020_12_object_with_title(name):
    schema = load_schema(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == DRAFT
    assert schema["type"] == "object"
    assert schema["title"] == name
    assert set(schema["required"]) == set(schema["properties"])
    assert schema["additionalProperties"] is False
    for field, spec in schema["properties"].items():
        assert spec.get("description"), f"{name}.{field} has no description"


def test_schemas_found_in_repository_folder():
    assert (schema_dir() / "radarcli.AdcCycle.json").is_file()
    assert (
        schema_bytes("radarcli.AdcCycle") == (schema_dir() / "radarcli.AdcCycle.json").read_bytes()
    )


def test_unknown_schema_name_raises():
    with pytest.raises(RecordingError, match=r"no schema 'radarcli\.Nope'"):
        schema_bytes("radarcli.Nope")
    with pytest.raises(RecordingError, match="not a schema name"):
        schema_bytes("../etc/passwd")


def test_radar_config_schema_lists_every_dataclass_field():
    schema = load_schema("radarcli.RadarConfig")
    fields = {f.name for f in dataclasses.fields(RadarConfig)}
    assert set(schema["properties"]) == fields
    validator = jsonschema.Draft202012Validator(schema)
    validator.validate(RadarConfig().to_dict())
    bad = RadarConfig().to_dict() | {"num_channels": 2.5}
    assert not validator.is_valid(bad)
    assert not validator.is_valid(RadarConfig().to_dict() | {"adc_kind": "iq"})


def test_truth_schema_lists_every_truth_field():
    item = load_schema("radarcli.GroundTruth")["properties"]["objects"]["items"]
    assert set(item["properties"]) == {f.name for f in dataclasses.fields(TruthObject)}


def test_every_message_of_every_channel_validates(synthetic_recording):
    """Validate with the schema embedded in the file, and check it is the schemas/ file."""
    validated: dict[str, int] = {}
    with synthetic_recording.path.open("rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            assert schema is not None
            assert schema.data == schema_bytes(schema.name)
            payload = json.loads(message.data)
            jsonschema.Draft202012Validator(json.loads(schema.data)).validate(payload)
            validated[channel.topic] = validated.get(channel.topic, 0) + 1
            if schema.name == "radarcli.AdcCycle":
                raw = base64.b64decode(payload["data"], validate=True)
                assert len(raw) == int(np.prod(payload["shape"])) * 2 * 2  # ci16: I,Q x 2 bytes
    assert validated == {"/radar/config": 1, "/radar/adc": 12, "/ground_truth/targets": 12}


def test_schema_rejects_malformed_adc_message(synthetic_recording):
    validator = jsonschema.Draft202012Validator(load_schema("radarcli.AdcCycle"))
    good = {
        "cycle_index": 0,
        "timestamp": {"sec": 0, "nsec": 0},
        "shape": [3, 4, 32],
        "sample_format": "ci16_le",
        "data": "AAAA",
    }
    assert validator.is_valid(good)
    assert not validator.is_valid(good | {"sample_format": "ci8"})
    assert not validator.is_valid(good | {"shape": [3, 4]})
    assert not validator.is_valid(good | {"timestamp": {"sec": 0, "nsec": 10**9}})
    assert not validator.is_valid({k: v for k, v in good.items() if k != "data"})
