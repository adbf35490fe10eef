"""RecordingWriter / open_recording: round trip, file layout, writer contract."""

from __future__ import annotations

import inspect
import io
import json
import pathlib

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader

from radarcli.errors import OutputExistsError, RecordingError
from radarcli.io.mcap_codec import decode_config
from radarcli.io.recording import (
    ADC_TOPIC,
    CONFIG_TOPIC,
    TRUTH_TOPIC,
    RecordingWriter,
    TruthObject,
    open_recording,
)
from radarcli.radar import RadarConfig

SMALL = {"samples_per_chirp": 32, "num_channels": 4, "chirps_per_cycle": 3}


def _lsb(cfg: RadarConfig) -> float:
    return cfg.adc_full_scale_v / 2 ** (cfg.adc_bits - 1)


@pytest.mark.parametrize(
    ("adc_kind", "adc_bits", "sample_format"),
    [
        ("complex", 12, None),
        ("complex", 16, "ci16_le"),
        ("complex", 12, "cf32_le"),
        ("real", 10, None),
        ("real", 0, None),
    ],
)
def test_round_trip_volts_within_quantization(make_recording, adc_kind, adc_bits, sample_format):
    cfg = RadarConfig(**SMALL, adc_kind=adc_kind, adc_bits=adc_bits)
    rec = make_recording(config=cfg, cycles=7, sample_format=sample_format, seed=3)
    with open_recording(rec.path) as r:
        assert r.config == cfg
        assert r.num_cycles == 7
        cycles = list(r.cycles())
    assert [c.index for c in cycles] == rec.indices
    integer = sample_format != "cf32_le" and adc_bits > 0
    for cyc, written in zip(cycles, rec.adc, strict=True):
        assert cyc.adc.shape == (3, 4, 32)
        assert cyc.adc.dtype == (np.complex64 if adc_kind == "complex" else np.float32)
        err = np.abs(np.stack([cyc.adc.real - written.real, cyc.adc.imag - written.imag]))
        if integer:
            # rounding to the nearest code: at most half an LSB per I or Q component
            assert err.max() <= 0.5 * _lsb(cfg) * (1 + 1e-5)
            assert err.max() > 0.25 * _lsb(cfg)  # the data really went through quantization
            codes = cyc.adc.real / _lsb(cfg)
            np.testing.assert_allclose(codes, np.rint(codes), atol=1e-3)
        else:
            assert err.max() == 0.0


def test_quantization_clips_at_full_scale(tmp_path):
    cfg = RadarConfig(**SMALL, adc_bits=8, adc_full_scale_v=0.5)
    adc = np.full((3, 4, 32), 0.9 - 2.0j, dtype=np.complex64)
    with RecordingWriter(tmp_path / "c.mcap", cfg) as w:
        w.write_cycle(0, 0.0, adc)
    with open_recording(tmp_path / "c.mcap") as r:
        (cyc,) = r.cycles()
    lsb = 0.5 / 128
    np.testing.assert_array_equal(cyc.adc.real, np.float32(127 * lsb))
    np.testing.assert_array_equal(cyc.adc.imag, np.float32(-128 * lsb))


def test_integer_codes_are_written_as_is(tmp_path):
    cfg = RadarConfig(**SMALL, adc_bits=12, adc_full_scale_v=2.0)
    rng = np.random.default_rng(1)
    codes = rng.integers(-2048, 2048, size=(3, 4, 32, 2), dtype=np.int16)
    with RecordingWriter(tmp_path / "i.mcap", cfg) as w:
        w.write_cycle(5, 1.25, codes)
    with open_recording(tmp_path / "i.mcap") as r:
        (cyc,) = r.cycles()
    assert (cyc.index, cyc.time_s) == (5, 1.25)
    lsb = 2.0 / 2048
    np.testing.assert_array_equal(cyc.adc.real, codes[..., 0].astype(np.float32) * np.float32(lsb))
    np.testing.assert_array_equal(cyc.adc.imag, codes[..., 1].astype(np.float32) * np.float32(lsb))


def test_truth_metadata_gaps_and_slicing(make_recording):
    rec = make_recording(cycles=10, index_step=3)
    with open_recording(rec.path) as r:
        assert r.has_truth
        assert r.metadata == {**rec.metadata, "radarcli_version": r.metadata["radarcli_version"]}
        assert r.metadata["scenario"] == "synthetic-noise" and r.metadata["seed"] == "0"
        assert r.message_counts == {CONFIG_TOPIC: 1, ADC_TOPIC: 10, TRUTH_TOPIC: 10}
        assert r.duration_s == pytest.approx(27 * rec.config.cycle_period_s)
        gen = r.cycles(2, 5)
        assert inspect.isgenerator(gen)
        part = list(gen)
        every = list(r.cycles())
    assert [c.index for c in part] == [6, 9, 12]
    assert [c.index for c in every] == list(range(0, 30, 3))
    assert [c.time_s for c in every] == pytest.approx(rec.times_s)
    assert [c.truth for c in every] == rec.truth
    assert every[4].truth[1].x_m == 48.0


def test_truth_written_before_adc_and_missing_truth(tmp_path):
    cfg = RadarConfig(**SMALL, adc_bits=0)
    adc = np.ones((3, 4, 32), np.complex64)
    obj = TruthObject("a", 10.0, 1.0, float(np.hypot(10, 1)), 5.71, 1.0)
    with RecordingWriter(tmp_path / "t.mcap", cfg) as w:
        w.write_truth(0, 0.0, [obj])
        w.write_cycle(0, 0.0, adc)
        w.write_cycle(1, 0.05, adc)  # no truth for cycle 1
        w.write_cycle(2, 0.1, adc)
        w.write_truth(2, 0.1, [])
    with open_recording(tmp_path / "t.mcap") as r:
        truths = [c.truth for c in r.cycles()]
    assert truths == [(obj,), None, ()]


def test_file_layout_chunked_zstd_indexed_with_summary(synthetic_recording):
    with synthetic_recording.path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.chunk_indexes
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {"radarcli.RadarConfig", "radarcli.AdcCycle", "radarcli.GroundTruth"}
        assert {s.encoding for s in schemas.values()} == {"jsonschema"}
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        meta, copy = list(reader.iter_metadata())
        assert meta.name == "radarcli"
        assert {"radarcli_version", "scenario", "seed"} <= set(meta.metadata)
        # the /radar/config message again, outside the chunks (for a damaged chunk 0)
        assert copy.name == "radarcli.radar_config" and set(copy.metadata) == {"json"}
        copied = decode_config(copy.metadata["json"].encode(), source="copy")
        assert copied == synthetic_recording.config
        times = {}
        for _, channel, message in reader.iter_messages():
            assert message.publish_time == message.log_time
            if channel.topic == ADC_TOPIC:
                payload = json.loads(message.data)
                ts = payload["timestamp"]
                assert ts["sec"] * 10**9 + ts["nsec"] == message.log_time
                times[payload["cycle_index"]] = message.log_time
    expected = {
        i: round(t * 1e9)
        for i, t in zip(synthetic_recording.indices, synthetic_recording.times_s, strict=True)
    }
    assert times == expected  # log time = cycle time


class _Pipe(io.RawIOBase):
    """A non-seekable stream, like a pipe or socket."""

    def __init__(self, data: bytes) -> None:
        self._buf = io.BytesIO(data)

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def readinto(self, b) -> int:  # type: ignore[no-untyped-def]
        chunk = self._buf.read(len(b))
        b[: len(chunk)] = chunk
        return len(chunk)


def test_non_seeking_reader_reads_the_file(synthetic_recording):
    pipe = io.BufferedReader(_Pipe(synthetic_recording.path.read_bytes()))
    assert not pipe.seekable()
    reader = make_reader(pipe)
    assert isinstance(reader, NonSeekingReader)
    counts: dict[str, int] = {}
    indices = []
    for _, channel, message in reader.iter_messages(log_time_order=False):
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.topic == ADC_TOPIC:
            indices.append(json.loads(message.data)["cycle_index"])
    assert counts == {CONFIG_TOPIC: 1, ADC_TOPIC: 12, TRUTH_TOPIC: 12}
    assert indices == synthetic_recording.indices


def test_same_input_gives_identical_bytes(make_recording):
    a = make_recording(seed=7)
    b = make_recording(seed=7)
    assert a.path.read_bytes() == b.path.read_bytes()


def test_writer_is_atomic_and_refuses_overwrite(tmp_path):
    cfg = RadarConfig(**SMALL)
    target = tmp_path / "out.mcap"
    with pytest.raises(ZeroDivisionError), RecordingWriter(target, cfg) as w:
        w.write_cycle(0, 0.0, np.zeros((3, 4, 32), np.complex64))
        _ = 1 / 0
    assert list(tmp_path.iterdir()) == []
    target.write_bytes(b"keep")
    with pytest.raises(OutputExistsError, match=r"out\.mcap"):
        RecordingWriter(target, cfg)
    assert target.read_bytes() == b"keep"
    with RecordingWriter(target, cfg, force=True) as w:
        w.write_cycle(0, 0.0, np.zeros((3, 4, 32), np.complex64))
    assert open_recording(target).num_cycles == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mcap"]


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda w: w.write_cycle(0, 0.0, np.zeros((3, 4, 31), np.complex64)),
            r"shape \(3, 4, 31\)",
        ),
        (lambda w: w.write_cycle(0, 0.0, np.zeros((3, 4, 32), np.float32)), "adc_kind"),
        (lambda w: w.write_cycle(0, 0.0, np.full((3, 4, 32), np.nan, np.complex64)), "NaN"),
        (lambda w: w.write_cycle(0, -1.0, np.zeros((3, 4, 32), np.complex64)), "time_s = -1.0"),
        (lambda w: w.write_cycle(0, 0.0, np.full((3, 4, 32, 2), 2048, np.int16)), "code 2048"),
        (lambda w: w.write_truth(0, 0.0, ["car"]), r"objects\[0\] is a str"),
    ],
)
def test_writer_rejects_bad_cycles(tmp_path, call, match):
    cfg = RadarConfig(**SMALL, adc_bits=12)
    with pytest.raises(RecordingError, match=match), RecordingWriter(tmp_path / "x.mcap", cfg) as w:
        call(w)
    assert not (tmp_path / "x.mcap").exists()


def test_writer_rejects_decreasing_index(tmp_path):
    cfg = RadarConfig(**SMALL)
    adc = np.zeros((3, 4, 32), np.complex64)
    with pytest.raises(RecordingError, match=r"cycle 3 at 0\.2 s follows cycle 3"):
        with RecordingWriter(tmp_path / "x.mcap", cfg) as w:
            w.write_cycle(3, 0.1, adc)
            w.write_cycle(3, 0.2, adc)


def test_writer_rejects_inconsistent_sample_format(tmp_path):
    with pytest.raises(RecordingError, match="'ri16_le' does not match adc_kind = 'complex'"):
        RecordingWriter(tmp_path / "x.mcap", RadarConfig(**SMALL), sample_format="ri16_le")
    with pytest.raises(RecordingError, match=r"needs adc_bits in 1\.\.16"):
        RecordingWriter(
            tmp_path / "x.mcap", RadarConfig(**SMALL, adc_bits=0), sample_format="ci16_le"
        )
    with pytest.raises(RecordingError, match="metadata 'seed' = 3"):
        RecordingWriter(tmp_path / "x.mcap", RadarConfig(**SMALL), metadata={"seed": 3})  # type: ignore[dict-item]


def test_attachment_is_stored(tmp_path):
    cfg = RadarConfig(**SMALL)
    with RecordingWriter(tmp_path / "a.mcap", cfg) as w:
        w.add_attachment("scene.toml", b"[radar]\n", "application/toml")
        w.write_cycle(0, 0.0, np.zeros((3, 4, 32), np.complex64))
    with (tmp_path / "a.mcap").open("rb") as f:
        (att,) = list(make_reader(f).iter_attachments())
    assert (att.name, att.media_type, att.data) == ("scene.toml", "application/toml", b"[radar]\n")


def test_cycles_can_leave_the_truth_unread(tmp_path: pathlib.Path) -> None:
    from radarcli.sim.run import simulate_to_file
    from radarcli.sim.scenario import load_scenario

    path = tmp_path / "sbs.mcap"
    simulate_to_file(load_scenario("side-by-side"), path, cycles=5, seed=0)
    with open_recording(path) as rec:
        with_truth = list(rec.cycles())
        without = list(rec.cycles(truth=False))
    assert all(c.truth for c in with_truth) and all(c.truth is None for c in without)
    assert [c.index for c in without] == [c.index for c in with_truth] == list(range(5))
    for a, b in zip(with_truth, without, strict=True):
        np.testing.assert_array_equal(a.adc, b.adc)
