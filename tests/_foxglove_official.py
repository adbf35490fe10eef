"""Decode Foxglove JSON messages with the official schema package, not radarcli's code.

``foxglove_schemas_protobuf`` (Foxglove's published schemas) defines every field, its type
and its enum values; :func:`official_decode` parses a JSON message into that message class
with protobuf's strict JSON parser, which refuses an unknown field, a wrong type or an enum
value out of range. Foxglove's JSON encoding differs from protobuf's in one point only:
times and durations are ``{"sec", "nsec"}`` objects, converted here first.
"""

from __future__ import annotations

import importlib
from typing import Any

from google.protobuf import json_format
from google.protobuf.duration_pb2 import Duration
from google.protobuf.message import Message
from google.protobuf.timestamp_pb2 import Timestamp


def _time_string(value: dict[str, int], kind: str) -> str:
    assert set(value) == {"sec", "nsec"}, value
    ns = value["sec"] * 1_000_000_000 + value["nsec"]
    t = Timestamp() if kind == "google.protobuf.Timestamp" else Duration()
    t.FromNanoseconds(ns)
    return t.ToJsonString()


def _convert(value: Any, descriptor: Any) -> Any:
    """``value`` (a JSON object of message ``descriptor``) with times as protobuf strings."""
    out = {}
    for key, item in value.items():
        field = descriptor.fields_by_name.get(key)
        if field is None or field.message_type is None:
            out[key] = item  # unknown keys are left for the parser to refuse
            continue
        name = field.message_type.full_name
        if name in ("google.protobuf.Timestamp", "google.protobuf.Duration"):
            convert = lambda v, n=name: _time_string(v, n)  # noqa: E731
        else:
            convert = lambda v, d=field.message_type: _convert(v, d)  # noqa: E731
        is_list = field.is_repeated
        out[key] = [convert(v) for v in item] if is_list else convert(item)
    return out


def official_decode(schema_name: str, message: dict[str, Any]) -> Message:
    """``message`` (Foxglove JSON) as the official protobuf class ``schema_name``
    (e.g. ``"foxglove.Grid"``); raises ``json_format.ParseError`` if it does not fit."""
    short = schema_name.removeprefix("foxglove.")
    cls = getattr(importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2"), short)
    return json_format.ParseDict(_convert(message, cls.DESCRIPTOR), cls())


def decode_file(path: Any) -> list[tuple[str, str, dict[str, Any]]]:
    """``(topic, schema name, message)`` of every message of an MCAP file, decoded from the
    file alone by readers that are not radarcli's, each checked against its schema:

    - ``protobuf`` channels: ``mcap-protobuf-support`` builds the classes from the
      embedded ``FileDescriptorSet``; the message must also parse, byte for byte, as the
      official ``foxglove_schemas_protobuf`` class of its name;
    - ``json`` channels: validated against the embedded JSON Schema, and a ``foxglove.*``
      one parsed by :func:`official_decode` too.

    Protobuf messages are returned as JSON-like dicts (``MessageToDict``, field names kept:
    bytes as base64, times as RFC 3339 strings).
    """
    import json

    import jsonschema
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out = []
    decoders = DecoderFactory()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f, validate_crcs=True).iter_messages():
            assert schema is not None
            if channel.message_encoding == "protobuf":
                assert schema.encoding == "protobuf"
                decoder = decoders.decoder_for(channel.message_encoding, schema)
                assert decoder is not None
                decoded = decoder(message.data)
                assert decoded.DESCRIPTOR.full_name == schema.name
                short = schema.name.removeprefix("foxglove.")
                module = importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2")
                official = getattr(module, short).FromString(message.data)
                assert official.SerializeToString() == message.data  # no unknown fields
                payload = json_format.MessageToDict(
                    official,
                    preserving_proto_field_name=True,
                    always_print_fields_with_no_presence=True,
                )
            else:
                assert (channel.message_encoding, schema.encoding) == ("json", "jsonschema")
                payload = json.loads(message.data)
                jsonschema.Draft202012Validator(json.loads(schema.data)).validate(payload)
                if schema.name.startswith("foxglove."):
                    official_decode(schema.name, payload)
            out.append((channel.topic, schema.name, payload))
    return out
