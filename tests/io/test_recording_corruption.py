"""A damaged chunk is a one-line RecordingError, or, in an indexed file, a skipped chunk."""

from __future__ import annotations

import base64
import json
import struct
import warnings

import numpy as np
import pytest
from click.testing import CliRunner
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer

from radarcli.cli import main
from radarcli.errors import RecordingError
from radarcli.io.mcap_codec import encode_config
from radarcli.io.recording import (
    ADC_TOPIC,
    CorruptChunkWarning,
    TruncatedRecordingWarning,
    open_recording,
)
from radarcli.io.schemas import schema_bytes
from radarcli.radar import RadarConfig

# chunk record: opcode (1) + length (8), then start, end, uncompressed size (8 each), crc (4),
# compression (4 + n), records length (8), records
_CRC_AT = 1 + 8 + 8 + 8 + 8


def _chunks(path):
    """Chunk indexes in file order, and the /radar/adc cycle indices of every chunk."""
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        adc_id = next(c.id for c in summary.channels.values() if c.topic == ADC_TOPIC)
        chunks = sorted(summary.chunk_indexes, key=lambda ci: ci.chunk_start_offset)
        cycles = []
        for ci in chunks:
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            cycles.append(
                [
                    int(r.sequence)
                    for r in breakup_chunk(chunk)
                    if isinstance(r, Message) and r.channel_id == adc_id
                ]
            )
    return chunks, cycles


def _records_start(ci, compression="zstd"):
    return ci.chunk_start_offset + _CRC_AT + 4 + 4 + len(compression) + 8


def _damage(src, dst, offset, count=50, data=None):
    raw = bytearray(src.read_bytes())
    if data is None:
        for i in range(count):
            raw[offset + i] ^= 0xFF
    else:
        raw[offset : offset + len(data)] = data
    dst.write_bytes(bytes(raw))
    return dst


@pytest.fixture
def chunked(make_recording):
    # ~1.1 kB per cycle, 4 kB chunks: about 4 cycles per chunk, 10 chunks
    return make_recording(cycles=40, chunk_size_bytes=4096, seed=5)


def test_zstd_failure_in_a_chunk_is_skipped_with_a_warning(chunked, tmp_path):
    chunks, cycles = _chunks(chunked.path)
    assert len(chunks) >= 5 and cycles[2]
    # 50 bytes flipped from the zstd frame header on: the frame cannot be decoded
    bad = _damage(chunked.path, tmp_path / "bad.mcap", _records_start(chunks[2]))
    with open_recording(bad) as rec:
        assert rec.config == chunked.config and rec.num_cycles == 40
        with pytest.warns(CorruptChunkWarning) as caught:
            got = list(rec.cycles())
    lost = cycles[2]
    messages = [str(w.message) for w in caught if w.category is CorruptChunkWarning]
    assert len(messages) == 1
    msg = messages[0]
    assert "\n" not in msg
    assert f"bad.mcap: chunk 2 at byte {chunks[2].chunk_start_offset} is corrupt" in msg
    assert "zstd decompression failed" in msg
    assert f"{len(lost)} cycles lost" in msg
    assert [c.index for c in got] == [i for i in chunked.indices if i not in lost]
    # only an ADC message whose ground truth sat in the lost chunk comes without it
    assert sum(c.truth is None for c in got) <= 1


def test_crc_mismatch_is_skipped_with_a_warning(chunked, tmp_path):
    chunks, cycles = _chunks(chunked.path)
    off = chunks[3].chunk_start_offset + _CRC_AT
    (crc,) = struct.unpack_from("<I", chunked.path.read_bytes(), off)
    bad = _damage(chunked.path, tmp_path / "crc.mcap", off, data=struct.pack("<I", crc ^ 1))
    with open_recording(bad) as rec, pytest.warns(CorruptChunkWarning, match="CRC") as caught:
        got = list(rec.cycles())
    assert f"chunk 3 at byte {chunks[3].chunk_start_offset}" in str(caught[0].message)
    assert len(got) == 40 - len(cycles[3])


def test_several_damaged_chunks_each_warn(chunked, tmp_path):
    chunks, cycles = _chunks(chunked.path)
    bad = _damage(chunked.path, tmp_path / "two.mcap", _records_start(chunks[1]))
    _damage(bad, bad, _records_start(chunks[-1]))
    with open_recording(bad) as rec, pytest.warns(CorruptChunkWarning) as caught:
        got = list(rec.cycles())
    assert sum(w.category is CorruptChunkWarning for w in caught) == 2
    assert len(got) == 40 - len(cycles[1]) - len(cycles[-1])


def test_damaged_config_chunk_reads_the_config_copy(make_recording, tmp_path):
    # /radar/config is the first message of chunk 0, with the first cycles; its copy in a
    # metadata record (outside the chunks) keeps the other chunks' cycles readable
    rec16 = make_recording(cycles=40, chunk_size_bytes=16384, seed=5)
    chunks, cycles = _chunks(rec16.path)
    assert len(cycles[0]) >= 3 and len(chunks) >= 3
    bad = _damage(rec16.path, tmp_path / "cfg.mcap", _records_start(chunks[0]))
    with pytest.warns(CorruptChunkWarning, match="read from its copy") as opened:
        rec = open_recording(bad)
    msg = str(opened[0].message)
    assert msg.startswith(f"{bad}: cannot read /radar/config: chunk 0 at byte ")
    assert "is corrupt: zstd decompression failed" in msg and "\n" not in msg
    with rec, pytest.warns(CorruptChunkWarning, match=f"{len(cycles[0])} cycles lost"):
        got = list(rec.cycles())
    assert rec.config == rec16.config
    assert [c.index for c in got] == [i for i in rec16.indices if i not in cycles[0]]


def test_damaged_config_chunk_without_a_copy_is_an_error(tmp_path):
    # files written before the copy: the configuration is lost with chunk 0
    path = _uncompressed(tmp_path / "plain.mcap", crc=True)
    chunks, _ = _chunks(path)
    off = chunks[0].chunk_start_offset + _CRC_AT
    (crc,) = struct.unpack_from("<I", path.read_bytes(), off)
    bad = _damage(path, tmp_path / "cfg.mcap", off, data=struct.pack("<I", crc ^ 1))
    with pytest.raises(RecordingError) as info:
        open_recording(bad)
    msg = str(info.value)
    assert msg.startswith(f"{bad}: cannot read /radar/config: chunk 0 at byte ")
    assert "CRC" in msg and "\n" not in msg


def test_strict_refuses_a_damaged_chunk(chunked, tmp_path):
    chunks, cycles = _chunks(chunked.path)
    bad = _damage(chunked.path, tmp_path / "bad.mcap", _records_start(chunks[2]))
    seen = []
    with open_recording(bad, strict=True) as rec, pytest.raises(RecordingError) as info:
        seen.extend(c.index for c in rec.cycles())
    assert f"chunk 2 at byte {chunks[2].chunk_start_offset} is corrupt" in str(info.value)
    assert f"{len(cycles[2])} cycles lost" in str(info.value) and "strict" in str(info.value)
    before = [i for i in chunked.indices if i < min(cycles[2])]
    assert seen == before[: len(seen)]  # the last may wait for its truth in the lost chunk


def test_damaged_chunk_without_summary_is_an_error(chunked, tmp_path):
    chunks, _ = _chunks(chunked.path)
    bad = _damage(chunked.path, tmp_path / "bad.mcap", _records_start(chunks[4]))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bad.read_bytes()[: chunks[-1].chunk_start_offset])  # no summary
    with pytest.raises(RecordingError) as info:
        open_recording(cut)
    msg = str(info.value)
    assert f"cut.mcap: chunk 4 at byte {chunks[4].chunk_start_offset} is corrupt" in msg
    assert "zstd decompression failed" in msg


def _uncompressed(path, *, crc: bool):
    """A hand-made MCAP file with uncompressed chunks (one cycle's worth each)."""
    cfg = RadarConfig(samples_per_chirp=32, num_channels=4, chirps_per_cycle=3, adc_bits=12)
    with path.open("wb") as f:
        w = Writer(f, chunk_size=2048, compression=CompressionType.NONE, enable_crcs=crc)
        w.start()
        ids = {}
        for topic, name in (
            ("/radar/config", "radarcli.RadarConfig"),
            (ADC_TOPIC, "radarcli.AdcCycle"),
        ):
            sid = w.register_schema(name, "jsonschema", schema_bytes(name))
            ids[topic] = w.register_channel(topic, "json", sid)
        w.add_message(ids["/radar/config"], 0, encode_config(cfg), 0)
        codes = np.zeros((3, 4, 32, 2), "<i2")
        for i in range(6):
            t = i * 50_000_000
            msg = {
                "cycle_index": i,
                "timestamp": {"sec": 0, "nsec": t},
                "shape": [3, 4, 32],
                "sample_format": "ci16_le",
                "data": base64.b64encode(codes.tobytes()).decode(),
            }
            w.add_message(ids[ADC_TOPIC], t, json.dumps(msg).encode(), t, sequence=i)
        w.finish()
    return path


def test_malformed_record_inside_a_chunk_is_reported(tmp_path):
    path = _uncompressed(tmp_path / "plain.mcap", crc=False)
    chunks, cycles = _chunks(path)
    target = next(i for i, c in enumerate(cycles) if c and i > 0)
    # the first record's length field of that chunk: claim more bytes than the chunk holds
    at = _records_start(chunks[target], compression="") + 1
    bad = _damage(path, tmp_path / "rec.mcap", at, data=struct.pack("<Q", 10**9))
    with open_recording(bad) as rec, pytest.warns(CorruptChunkWarning) as caught:
        got = list(rec.cycles())
    msg = str(caught[0].message)
    assert f"chunk {target} at byte {chunks[target].chunk_start_offset} is corrupt" in msg
    assert "claims 1000000000 bytes" in msg
    assert len(got) == 6 - len(cycles[target])


def test_info_and_process_on_damaged_files_print_one_line(chunked, tmp_path):
    chunks, cycles = _chunks(chunked.path)
    plain = _uncompressed(tmp_path / "plain.mcap", crc=True)  # no copy of the config
    off = _chunks(plain)[0][0].chunk_start_offset + _CRC_AT
    (crc,) = struct.unpack_from("<I", plain.read_bytes(), off)
    cfg_bad = _damage(plain, tmp_path / "cfg.mcap", off, data=struct.pack("<I", crc ^ 1))
    runner = CliRunner()
    result = runner.invoke(main, ["info", str(cfg_bad)])
    assert result.exit_code == 1, result.output
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"radarcli: error: {cfg_bad}: cannot read")
    assert "chunk 0 at byte" in lines[0] and "Traceback" not in result.stderr

    bad = _damage(chunked.path, tmp_path / "bad.mcap", _records_start(chunks[1]) + 4)
    out = tmp_path / "x.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("default", TruncatedRecordingWarning)
        result = runner.invoke(main, ["process", str(bad), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "internal error" not in result.output
    assert f"radarcli: warning: {bad}: chunk 1 at byte" in result.stderr
    assert f"{len(cycles[1])} cycles lost" in result.stderr
    assert f"{40 - len(cycles[1])} cycles" in result.stdout + result.stderr
    assert out.exists()


def test_info_verify_counts_the_readable_cycles(chunked, tmp_path):
    chunks, cycles = _chunks(chunked.path)
    bad = _damage(chunked.path, tmp_path / "bad.mcap", _records_start(chunks[2]))
    runner = CliRunner()
    plain = runner.invoke(main, ["info", "--json", str(bad)])  # indexes only: looks whole
    assert plain.exit_code == 0 and json.loads(plain.stdout)["cycles"] == 40
    assert "cycles_readable" not in json.loads(plain.stdout)
    ok = runner.invoke(main, ["info", "--verify", str(chunked.path)])
    assert ok.exit_code == 0, ok.output
    assert "cycles      40  (40 readable)" in ok.stdout
    res = runner.invoke(main, ["info", "--verify", "--json", str(bad)])
    assert res.exit_code == 1, res.output
    assert json.loads(res.stdout)["cycles_readable"] == 40 - len(cycles[2])
    lines = res.stderr.strip().splitlines()
    assert lines[0].startswith(f"radarcli: warning: {bad}: chunk 2 at byte")
    assert lines[-1] == (
        f"radarcli: error: {bad}: {len(cycles[2])} of 40 cycles are not readable "
        "(see the warnings above)"
    )


def test_damaged_length_in_a_whole_file_is_not_called_truncated(chunked, tmp_path):
    # the record after the header (the metadata) gets a wrong length field: the summary is
    # not used and the linear scan meets a length past the end of a file that has its footer
    raw = chunked.path.read_bytes()
    (header_len,) = struct.unpack_from("<Q", raw, 9)
    second = 8 + 9 + header_len
    bad = _damage(chunked.path, tmp_path / "len.mcap", second + 1, count=1)
    runner = CliRunner()
    res = runner.invoke(main, ["process", str(bad), "-o", str(tmp_path / "o.h5")])
    assert res.exit_code == 1, res.output
    line = res.stderr.strip().splitlines()[-1]
    assert line.startswith(f"radarcli: error: {bad}: damaged: the record read at byte "), line
    assert f"claims more bytes than the file's {len(raw)}" in line and "truncated" not in line
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: second + 4])  # really cut short: still "truncated"
    res = runner.invoke(main, ["info", str(cut)])
    assert res.exit_code == 1 and f"{cut}: truncated at byte {second + 4}" in res.stderr
