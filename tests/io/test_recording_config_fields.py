"""A /radar/config with missing or mistyped fields is an error naming the field (issue 12).

Each recording is written by RecordingWriter, then its config message is rewritten
(re-muxed with mcap's Writer: same schemas, channels and other messages).
"""

from __future__ import annotations

import dataclasses
import json

import pytest
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap.writer import Writer

from radarcli.cli import main
from radarcli.errors import RecordingError
from radarcli.io import mcap_codec
from radarcli.io.recording import CONFIG_TOPIC, open_recording
from radarcli.radar import RadarConfig


def remux(src, dst, *, config=None, adc=None):
    """Copy the recording ``src`` to ``dst``, passing the config / adc payloads through
    ``config(dict) -> dict`` and ``adc(list_of_dicts) -> list_of_dicts``."""
    with src.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        items = list(reader.iter_messages())
        metadata = list(reader.iter_metadata())
    with dst.open("wb") as out:
        w = Writer(out)
        w.start()
        ids = {}
        for sid, schema in sorted(summary.schemas.items()):
            ids[("s", sid)] = w.register_schema(schema.name, schema.encoding, schema.data)
        for cid, channel in sorted(summary.channels.items()):
            ids[cid] = w.register_channel(
                channel.topic, channel.message_encoding, ids[("s", channel.schema_id)]
            )
        adc_items = [(ch, m) for _, ch, m in items if ch.topic == "/radar/adc"]
        adc_payloads = [json.loads(m.data) for _, m in adc_items]
        if adc is not None:
            adc_payloads = adc(adc_payloads)
        new_adc = iter(adc_payloads)
        for _, channel, message in items:
            data = message.data
            if channel.topic == CONFIG_TOPIC and config is not None:
                data = json.dumps(config(json.loads(data))).encode()
            elif channel.topic == "/radar/adc":
                data = json.dumps(next(new_adc)).encode()
            w.add_message(ids[channel.id], message.log_time, data, message.publish_time)
        for record in metadata:
            w.add_metadata(record.name, record.metadata)
        w.finish()
    return dst


def _without(name):
    def edit(cfg):
        del cfg[name]
        return cfg

    return edit


def _with(**fields):
    return lambda cfg: cfg | fields


def test_field_types_list_every_dataclass_field():
    names = {f.name for f in dataclasses.fields(RadarConfig)}
    assert set(mcap_codec.CONFIG_FIELD_TYPES) == names
    assert set(mcap_codec.OPTIONAL_CONFIG_FIELDS) == {"field_of_view_deg", "array_model_error_db"}


def test_missing_bandwidth_is_an_error_not_a_default(make_recording, tmp_path):
    # before: the 200 MHz default (ranges 27 m instead of 3 m for a TI capture)
    rec = make_recording(
        cycles=3,
        config=RadarConfig(
            samples_per_chirp=32,
            num_channels=4,
            chirps_per_cycle=3,
            adc_bits=12,
            bandwidth_hz=4e9,
            chirp_duration_s=40e-6,
            chirp_period_s=60e-6,
        ),
    )
    bad = remux(rec.path, tmp_path / "nobw.mcap", config=_without("bandwidth_hz"))
    with pytest.raises(RecordingError) as info:
        open_recording(bad)
    assert str(info.value) == f"{bad}: {CONFIG_TOPIC}: required field 'bandwidth_hz' is missing"


@pytest.mark.parametrize(
    "name", sorted(set(mcap_codec.CONFIG_FIELD_TYPES) - set(mcap_codec.OPTIONAL_CONFIG_FIELDS))
)
def test_every_field_but_the_optional_ones_is_required(make_recording, tmp_path, name):
    rec = make_recording(cycles=1)
    bad = remux(rec.path, tmp_path / "cut.mcap", config=_without(name))
    with pytest.raises(RecordingError, match=f"required field '{name}' is missing"):
        open_recording(bad)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"bandwidth_hz": [1, 2]}, "field 'bandwidth_hz' = [1, 2] must be a finite number"),
        ({"adc_full_scale_v": True}, "field 'adc_full_scale_v' = True must be a finite number"),
        ({"samples_per_chirp": "32"}, "field 'samples_per_chirp' = '32' must be an integer"),
        ({"num_channels": 4.5}, "field 'num_channels' = 4.5 must be an integer"),
        ({"adc_kind": 1}, "field 'adc_kind' = 1 must be a string"),
        ({"carrier_hz": float("inf")}, "field 'carrier_hz' = inf must be a finite number"),
        ({"noise_figure_db": "x"}, "field 'noise_figure_db' = 'x' must be a finite number or null"),
    ],
)
def test_wrongly_typed_fields_are_errors_naming_the_field(
    make_recording, tmp_path, fields, message
):
    rec = make_recording(cycles=1)
    bad = remux(rec.path, tmp_path / "typed.mcap", config=_with(**fields))
    with pytest.raises(RecordingError) as info:
        open_recording(bad)
    assert str(info.value) == f"{bad}: {CONFIG_TOPIC}: {message}"


@pytest.mark.parametrize("name", ["field_of_view_deg", "array_model_error_db"])
def test_old_recording_without_an_optional_field_still_loads(make_recording, tmp_path, name):
    rec = make_recording(cycles=4)
    old = remux(rec.path, tmp_path / "old.mcap", config=_without(name))
    with open_recording(old) as r:
        assert r.config == rec.config and getattr(r.config, name) is None
        assert [c.index for c in r.cycles()] == rec.indices


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        (
            {"samples_per_chirp": 10**9, "sample_rate_hz": 1e15},
            "'samples_per_chirp' = 1000000000 exceeds the limit 65536",
        ),
        ({"num_channels": 20_000}, "'num_channels' = 20000 exceeds the limit 1024"),
        (
            {"num_channels": 1000, "samples_per_chirp": 8192, "sample_rate_hz": 1e12},
            "3 * 1000 * 8192 = 24576000 samples per cycle exceeds the limit 4194304",
        ),
    ],
)
def test_dimensions_beyond_the_limits_are_refused(make_recording, tmp_path, fields, message):
    rec = make_recording(cycles=1)
    bad = remux(rec.path, tmp_path / "huge.mcap", config=_with(**fields))
    with pytest.raises(RecordingError) as info:
        open_recording(bad)
    assert str(info.value).startswith(f"{bad}: {CONFIG_TOPIC}: ")
    assert message in str(info.value)


def test_deeply_nested_config_is_one_line():
    with pytest.raises(RecordingError, match="nested too deeply"):
        mcap_codec.decode_config(b"[" * 100_000 + b"]" * 100_000, source="f.mcap: /radar/config")


def test_cli_process_and_info_exit_1_with_one_line(make_recording, tmp_path):
    rec = make_recording(cycles=2)
    bad = remux(rec.path, tmp_path / "nobw.mcap", config=_without("bandwidth_hz"))
    for args in (["info", str(bad)], ["process", str(bad), "-o", str(tmp_path / "o.h5")]):
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 1, result.output
        assert result.stderr.strip() == (
            f"radarcli: error: {bad}: {CONFIG_TOPIC}: required field 'bandwidth_hz' is missing"
        )
    assert not (tmp_path / "o.h5").exists()
