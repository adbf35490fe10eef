"""Seeded fuzzing of a multi-chunk recording under a 1 GiB address-space limit (issue 12).

Mutants of a 10-cycle, ~12-chunk recording written by RecordingWriter (bit flips, zeroed
runs, 64-bit fields set to 0 / 2^31 / 2^32-1 / 2^63 / 2^64-1 / random, cuts, repeated
bytes) are read with open_recording + cycles(). Each must give the undamaged cycles, fewer
cycles with a warning, or a one-line RadarcliError: never another exception (MemoryError,
OverflowError, OSError, ...), duplicate or reversed cycles, or fewer cycles silently.
At 4f8e417 (before this work), 3,000 mutants (seed 7) gave 5 silent losses, 6 duplicated or reversed
readings and 17 crashes (13 MemoryError); now none.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
import traceback
import warnings
from pathlib import Path
from typing import Any

import pytest

_CHILD = """
import json, resource, sys
resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))
sys.path[:0] = [sys.argv[1], sys.argv[2]]
from test_recording_fuzz import run_mutants
print(json.dumps(run_mutants(sys.argv[3], int(sys.argv[4]), int(sys.argv[5]))))
"""


def _mutate(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    x = bytearray(data)
    kind = rng.choice(["flip", "zero", "u64", "cut", "repeat"])
    at = rng.randrange(8, len(x) - 8)
    if kind == "flip":
        for _ in range(rng.randint(1, 8)):
            x[rng.randrange(len(x))] ^= 1 << rng.randrange(8)
    elif kind == "zero":
        k = min(rng.randint(1, 64), len(x) - at)
        x[at : at + k] = bytes(k)
    elif kind == "u64":
        value = rng.choice([0, 2**31, 2**32 - 1, 2**63, 2**64 - 1, rng.randrange(2**64)])
        k = min(8, len(x) - at)
        x[at : at + k] = value.to_bytes(8, "little")[:k]
    elif kind == "cut":
        del x[at:]
    else:
        x[at:at] = x[at : at + rng.randint(9, 200)]
    return kind, bytes(x)


def run_mutants(folder: str, count: int, seed: int) -> dict[str, Any]:
    """Read ``count`` mutants; return outcome counts and the first few bad cases."""
    from conftest import write_synthetic_recording

    from radarcli.errors import RadarcliError
    from radarcli.io.mcap_scan import SummaryMismatchWarning
    from radarcli.io.recording import (
        CorruptChunkWarning,
        CycleOrderWarning,
        TruncatedRecordingWarning,
        open_recording,
    )

    ours = (
        SummaryMismatchWarning,
        CorruptChunkWarning,
        CycleOrderWarning,
        TruncatedRecordingWarning,
    )
    d = Path(folder)
    src = write_synthetic_recording(d / "src.mcap", cycles=10, chunk_size_bytes=2048, seed=3)
    data = src.path.read_bytes()
    rng = random.Random(seed)
    counts: dict[str, int] = {}
    bad: list[str] = []
    for i in range(count):
        kind, mutant = _mutate(data, rng)
        path = d / "mutant.mcap"
        path.write_bytes(mutant)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                with open_recording(path) as rec:
                    got = [c.index for c in rec.cycles()]
                warned = any(issubclass(w.category, ours) for w in caught)
                if len(set(got)) != len(got) or got != sorted(got):
                    outcome = "bad-order"
                elif got == src.indices:
                    outcome = "same"
                elif warned and set(got) < set(src.indices):
                    outcome = "fewer-warned"
                else:
                    outcome = "bad-silent"
            except RadarcliError as err:
                outcome = "error" if "\n" not in str(err) else "bad-multiline"
            except BaseException as err:
                outcome = f"bad-{type(err).__name__}"
                bad.append(f"{i} {kind}: {traceback.format_exc()[-400:]}")
        if outcome.startswith("bad") and len(bad) < 5:
            bad.append(f"{i} {kind}: {outcome}")
        counts[outcome] = counts.get(outcome, 0) + 1
    return {"counts": counts, "bad": bad}


def _fuzz(tmp_path: Path, count: int, seed: int) -> dict[str, Any]:
    here = Path(__file__).parent
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            _CHILD,
            str(here),
            str(here.parent),
            str(tmp_path),
            str(count),
            str(seed),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def test_fuzzed_recordings_never_crash_or_lie(tmp_path):
    result = _fuzz(tmp_path, 300, 1)
    counts = result["counts"]
    assert sum(counts.values()) == 300
    assert not [k for k in counts if k.startswith("bad")], result
    # every outcome occurs: the mutants reach the summary, the chunks and the end
    assert counts.get("same", 0) and counts.get("fewer-warned", 0) and counts.get("error", 0)


@pytest.mark.slow
def test_fuzzed_recordings_large_run(tmp_path):
    result = _fuzz(tmp_path, 3000, 7)
    assert not [k for k in result["counts"] if k.startswith("bad")], result
