"""Memory and time are bounded by the data, not by what a header claims (issue 12).

A chunk that decompresses to 1 GiB (a 222 kB file) cost 3.3 GB RSS; 50 MB of zeros after
a record boundary took 6.7 s to scan, 9 bytes at a time. Each file here is a recording
written by RecordingWriter, then damaged byte-wise.
"""

from __future__ import annotations

import struct
import subprocess
import sys
import time
import warnings

import pytest
import zstandard

from radarcli.errors import RecordingError
from radarcli.io import mcap_scan
from radarcli.io.recording import (
    CorruptChunkWarning,
    TruncatedRecordingWarning,
    open_recording,
)

CHUNK, CHUNK_INDEX, DATA_END = 0x06, 0x08, 0x0F
GIB = 1 << 30


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, body length) of every top-level record."""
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
    return make_recording(cycles=10, chunk_size_bytes=2048, seed=4)


@pytest.fixture(scope="module")
def gib_frame() -> bytes:
    """A zstd frame of 1 GiB: one message record claiming it all, then zeros (~40 kB)."""
    comp = zstandard.ZstdCompressor(level=1).compressobj()
    head = struct.pack("<BQ", 0x05, GIB - 9)
    parts = [comp.compress(head + bytes((1 << 20) - 9))]
    block = bytes(1 << 20)
    parts += [comp.compress(block) for _ in range(1023)]
    parts.append(comp.flush())
    return b"".join(parts)


def _chunk_record(records: bytes, uncompressed_size: int) -> bytes:
    body = struct.pack("<QQQI", 0, 0, uncompressed_size, 0)
    body += struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", len(records)) + records
    return struct.pack("<BQ", CHUNK, len(body)) + body


_LIMITED = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))
from radarcli.cli import main
main(sys.argv[1:])
"""


def _run_limited(*args: str) -> subprocess.CompletedProcess[str]:
    """``radarcli ARGS`` in a child whose address space is limited to 1 GiB."""
    return subprocess.run(
        [sys.executable, "-c", _LIMITED, *args], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize("declared", [GIB, 5000], ids=["honest-header", "lying-header"])
def test_gib_chunk_is_refused_in_bounded_memory(rec, tmp_path, gib_frame, declared):
    """A file cut after a 1 GiB chunk (no summary): one line, exit 1, under a 1 GiB limit."""
    data = rec.path.read_bytes()
    third, _ = of(data, CHUNK)[3]
    bad = tmp_path / "gib.mcap"
    bad.write_bytes(data[:third] + _chunk_record(gib_frame, declared))
    assert bad.stat().st_size < 300_000
    out = tmp_path / "o.h5"
    proc = _run_limited("process", str(bad), "-o", str(out))
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "MemoryError" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"radarcli: error: {bad}: chunk 3 at byte {third} is corrupt: ")
    if declared == GIB:
        assert (
            f"decompresses to {GIB} bytes, beyond the limit of {mcap_scan.MAX_CHUNK_BYTES}" in line
        )
    else:
        assert "decompresses to more than the 5000 bytes its header says" in line
    assert not out.exists()


def test_chunk_beyond_the_limit_in_an_indexed_file_is_skipped(rec, tmp_path):
    """Header and chunk index both say 1 GiB: skipped with a warning, nothing decompressed."""
    data = bytearray(rec.path.read_bytes())
    at, _ = of(data, CHUNK)[4]
    data[at + 9 + 16 : at + 9 + 24] = struct.pack("<Q", GIB)  # chunk header uncompressed_size
    for pos, length in of(data, CHUNK_INDEX):
        (start,) = struct.unpack_from("<Q", data, pos + 9 + 16)
        if start == at:  # uncompressed_size is the index record's last field
            data[pos + 9 + length - 8 : pos + 9 + length] = struct.pack("<Q", GIB)
    bad = tmp_path / "big.mcap"
    bad.write_bytes(bytes(data))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with open_recording(bad) as r:
            got = [c.index for c in r.cycles()]
    (warning,) = [w for w in caught if w.category is CorruptChunkWarning]
    assert f"chunk 4 at byte {at} is corrupt" in str(warning.message)
    assert "beyond the limit" in str(warning.message)
    assert 0 < len(got) < 10
    assert not [w for w in caught if w.category is mcap_scan.SummaryMismatchWarning]


def test_zeros_after_a_record_boundary_are_skipped_fast(rec, tmp_path):
    """Before: 6.7 s for 50 MB of zeros (read 9 bytes at a time)."""
    data = rec.path.read_bytes()
    ((end, _),) = of(data, DATA_END)
    bad = tmp_path / "zeros.mcap"
    bad.write_bytes(data[:end] + bytes(50_000_000))
    t0 = time.perf_counter()
    with open_recording(bad) as r, pytest.warns(TruncatedRecordingWarning, match="recovered 10"):
        got = [c.index for c in r.cycles()]
    elapsed = time.perf_counter() - t0
    assert got == rec.indices
    assert elapsed < 2.0, elapsed  # two passes over 50 MB in 1 MiB reads


def test_zeros_followed_by_data_are_one_line_error(rec, tmp_path):
    data = rec.path.read_bytes()
    chunks = of(data, CHUNK)
    at = chunks[2][0]
    bad = tmp_path / "hole.mcap"
    bad.write_bytes(data[:at] + bytes(1000) + data[at : chunks[5][0]])
    with pytest.raises(RecordingError) as info:
        open_recording(bad)
    assert str(info.value) == (
        f"{bad}: corrupt MCAP data: 1000 zero bytes at byte {at} (not a record)"
    )


def test_record_beyond_the_limit_is_refused_before_reading(rec, tmp_path):
    """A top-level message record claiming 200 MB (the file is sparse): refused, not read."""
    data = rec.path.read_bytes()
    at = of(data, CHUNK)[2][0]
    bad = tmp_path / "long.mcap"
    with bad.open("wb") as f:
        f.write(data[:at] + struct.pack("<BQ", 0x05, 200_000_000))
        f.truncate(at + 9 + 200_000_000)
    with pytest.raises(RecordingError) as info:
        open_recording(bad)
    msg = str(info.value)
    assert msg.startswith(f"{bad}: corrupt MCAP data at byte {at}: a record of 200000000 bytes")
    assert f"beyond the limit of {mcap_scan.MAX_RECORD_BYTES}" in msg
