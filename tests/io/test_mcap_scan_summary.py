"""A damaged summary section is checked against the data, not trusted (issue 12).

Each file is a recording written by RecordingWriter (10 cycles, ~12 small chunks),
damaged byte-wise in its summary section (chunk indexes, statistics, footer). Before,
``process`` skipped a chunk (9 of 10 cycles), read one twice (duplicate indices) or saw
none, and ``info`` printed the Statistics record's counts, all with exit 0.
"""

from __future__ import annotations

import base64
import itertools
import json
import struct
import warnings

import numpy as np
import pytest
from click.testing import CliRunner
from mcap.writer import IndexType, Writer

from radarcli.cli import main
from radarcli.errors import RecordingError
from radarcli.io import mcap_scan
from radarcli.io.mcap_codec import encode_config
from radarcli.io.mcap_info import recording_info
from radarcli.io.recording import CorruptChunkWarning, open_recording
from radarcli.io.schemas import schema_bytes
from radarcli.radar import RadarConfig

CHUNK, MESSAGE_INDEX, CHUNK_INDEX, STATISTICS, FOOTER = 0x06, 0x07, 0x08, 0x0B, 0x02


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, body length) of every top-level record, magic to magic."""
    out, pos = [], 8
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, opcode, length))
        pos += 9 + length
    return out


def of(data: bytes, opcode: int) -> list[tuple[int, int]]:
    return [(pos, length) for pos, op, length in records(data) if op == opcode]


@pytest.fixture
def rec(make_recording):
    return make_recording(cycles=10, chunk_size_bytes=2048, seed=3)


def _write(tmp_path, data, name="bad.mcap"):
    path = tmp_path / name
    path.write_bytes(bytes(data))
    return path


def _read(path):
    """(cycle indices, warnings) of open_recording + cycles()."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with open_recording(path) as r:
            indices = [c.index for c in r.cycles()]
    return indices, caught


def _one_mismatch(caught, path, reason):
    found = [w for w in caught if w.category is mcap_scan.SummaryMismatchWarning]
    assert len(found) == 1, [str(w.message) for w in caught]
    msg = str(found[0].message)
    assert msg.startswith(f"{path}: MCAP summary section not used: ")
    assert msg.endswith("; read by a linear scan instead")
    assert reason in msg and "\n" not in msg
    return msg


def test_undamaged_recording_verifies(rec):
    indices, caught = _read(rec.path)
    assert indices == rec.indices and not caught
    view = mcap_scan.overview(rec.path)
    assert view.summary is not None and view.counts_verified


def test_chunk_index_dropped_is_noticed(rec, tmp_path):
    """Before: 9 of 10 cycles, exit 0 (mcap skips a record of unknown opcode 0x80)."""
    data = bytearray(rec.path.read_bytes())
    pos, _ = of(data, CHUNK_INDEX)[4]
    data[pos] = 0x80
    bad = _write(tmp_path, data)
    indices, caught = _read(bad)
    assert indices == rec.indices
    _one_mismatch(caught, bad, "is not in its chunk indexes")


def test_chunk_index_repeated_is_noticed(rec, tmp_path):
    """Before: a chunk read twice (duplicate cycle indices)."""
    data = bytearray(rec.path.read_bytes())
    idx = of(data, CHUNK_INDEX)
    (a, la), (b, lb) = next((x, y) for x, y in itertools.pairwise(idx[1:]) if x[1] == y[1])
    data[b : b + 9 + lb] = data[a : a + 9 + la]
    bad = _write(tmp_path, data)
    indices, caught = _read(bad)
    assert indices == rec.indices
    _one_mismatch(caught, bad, "two chunk indexes point at the chunk at byte")


def test_message_index_channels_damaged_is_noticed(rec, tmp_path):
    """Before: 0 cycles (no chunk seemed to hold /radar/adc)."""
    data = bytearray(rec.path.read_bytes())
    for pos, _ in of(data, CHUNK_INDEX):
        # message_index_offsets: u32 byte length, then (u16 channel id, u64 offset) pairs
        at = pos + 9 + 32
        (nbytes,) = struct.unpack_from("<I", data, at)
        for entry in range(at + 4, at + 4 + nbytes, 10):
            data[entry : entry + 2] = struct.pack("<H", 77)
    bad = _write(tmp_path, data)
    indices, caught = _read(bad)
    assert indices == rec.indices
    _one_mismatch(caught, bad, "points at a message index of channel 77")


def test_chunk_offset_beyond_the_file_is_noticed(rec, tmp_path):
    data = bytearray(rec.path.read_bytes())
    pos, _ = of(data, CHUNK_INDEX)[2]
    data[pos + 9 + 16 : pos + 9 + 24] = struct.pack("<Q", 2**64 - 1)  # chunk_start_offset
    bad = _write(tmp_path, data)
    indices, caught = _read(bad)
    assert indices == rec.indices
    _one_mismatch(caught, bad, f"byte {2**64 - 1}) points where no chunk record starts")


@pytest.mark.parametrize("garbage", [0, 18374686479671623690])
def test_info_reports_readable_cycles_not_the_statistics(rec, tmp_path, garbage):
    """Before: info printed 0 or 18374686479671623690 cycles while process read 10."""
    data = bytearray(rec.path.read_bytes())
    ((pos, _),) = of(data, STATISTICS)
    body = pos + 9
    # channel_message_counts: the last map of the record; set every count to ``garbage``
    (nbytes,) = struct.unpack_from("<I", data, body + 42)
    for entry in range(body + 46, body + 46 + nbytes, 10):
        data[entry + 2 : entry + 10] = struct.pack("<Q", garbage)
    data[body : body + 8] = struct.pack("<Q", garbage * (nbytes // 10) % 2**64)
    bad = _write(tmp_path, data)
    result = CliRunner().invoke(main, ["info", "--json", str(bad)])
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert info["cycles"] == 10 and info["channels"]["/radar/adc"]["messages"] == 10
    assert info["cycles_verified"] is True
    (line,) = [x for x in result.stderr.splitlines() if x]
    assert line.startswith(f"radarcli: warning: {bad}: MCAP summary section not used: ")
    assert "its statistics count" in line


def test_zeroed_chunk_header_is_a_skipped_chunk_not_an_empty_one(rec, tmp_path):
    """Before: a zeroed chunk header read as an empty chunk; its cycles vanished silently."""
    data = bytearray(rec.path.read_bytes())
    chunks = of(data, CHUNK)
    pos, _ = chunks[5]
    data[pos + 9 : pos + 9 + 44] = bytes(44)  # start, end, size, crc, compression, records length
    bad = _write(tmp_path, data)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with open_recording(bad) as r:
            got = [c.index for c in r.cycles()]
    (warning,) = [w for w in caught if w.category is CorruptChunkWarning]
    msg = str(warning.message)
    assert f"chunk 5 at byte {pos} is corrupt: its header claims 0 bytes of records" in msg
    lost = 10 - len(got)
    assert lost >= 1 and f"{lost} cycles lost" in msg
    # without the summary (file cut after the chunk): a one-line error
    cut = _write(tmp_path, data[: chunks[7][0]], "cut.mcap")
    with pytest.raises(RecordingError, match=f"chunk 5 at byte {pos} is corrupt"):
        _read(cut)


def test_footer_offset_overflow_is_a_warning_and_a_scan(rec, tmp_path):
    """Before: OverflowError from the MCAP summary (a traceback)."""
    data = bytearray(rec.path.read_bytes())
    ((pos, _),) = of(data, FOOTER)
    data[pos + 9 : pos + 17] = struct.pack("<Q", 2**63 + 5)
    bad = _write(tmp_path, data)
    indices, caught = _read(bad)
    assert indices == rec.indices
    _one_mismatch(caught, bad, f"summary_start = {2**63 + 5} is outside the file")


@pytest.mark.parametrize("length", [2**31 + 7, 2**32 - 1, 2**64 - 1])
def test_summary_record_length_beyond_the_section(rec, tmp_path, length):
    """Before: MemoryError (mcap reads a record of up to 4 GiB into memory)."""
    data = bytearray(rec.path.read_bytes())
    ((pos, _),) = of(data, STATISTICS)
    data[pos + 1 : pos + 9] = struct.pack("<Q", length)
    bad = _write(tmp_path, data)
    indices, caught = _read(bad)
    assert indices == rec.indices
    _one_mismatch(caught, bad, f"claims {length} bytes")


def test_process_after_a_summary_mismatch_reads_every_cycle_once(rec, tmp_path):
    data = bytearray(rec.path.read_bytes())
    pos, _ = of(data, CHUNK_INDEX)[4]
    data[pos] = 0x80
    bad = _write(tmp_path, data)
    out = tmp_path / "o.h5"
    result = CliRunner().invoke(main, ["process", str(bad), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert f"{bad} -> {out}: 10 cycles" in result.stdout + result.stderr
    warning_lines = [x for x in result.stderr.splitlines() if "radarcli: warning" in x]
    assert len(warning_lines) == 1 and "MCAP summary section not used" in warning_lines[0]


def test_info_text_says_when_the_counts_are_unverified(tmp_path):
    """A writer without message indexes: the summary cannot be checked; info says so."""
    cfg = RadarConfig(samples_per_chirp=32, num_channels=4, chirps_per_cycle=3, adc_bits=12)
    path = tmp_path / "noindex.mcap"
    with path.open("wb") as f:
        w = Writer(f, use_chunking=True, index_types=IndexType.CHUNK)
        w.start()
        ids = {}
        for topic, name in (
            ("/radar/config", "radarcli.RadarConfig"),
            ("/radar/adc", "radarcli.AdcCycle"),
        ):
            ids[topic] = w.register_channel(
                topic, "json", w.register_schema(name, "jsonschema", schema_bytes(name))
            )
        w.add_message(ids["/radar/config"], 0, encode_config(cfg), 0)
        codes = base64.b64encode(np.zeros((3, 4, 32, 2), "<i2").tobytes()).decode()
        msg = {
            "cycle_index": 0,
            "timestamp": {"sec": 0, "nsec": 0},
            "shape": [3, 4, 32],
            "sample_format": "ci16_le",
            "data": codes,
        }
        w.add_message(ids["/radar/adc"], 0, json.dumps(msg).encode(), 0)
        w.finish()
    info = recording_info(path)
    assert info["cycles"] == 1 and info["cycles_verified"] is False
    result = CliRunner().invoke(main, ["info", str(path)])
    assert "cycles      1  (unverified summary: no message indexes)" in result.stdout
