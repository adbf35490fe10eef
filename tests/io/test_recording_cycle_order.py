"""The reader applies the writer's rules (issue 12): cycle order, index range, data size."""

from __future__ import annotations

import subprocess
import sys
import warnings

import pytest
from click.testing import CliRunner
from test_recording_config_fields import remux

from radarcli.cli import main
from radarcli.errors import RecordingError
from radarcli.io.recording import (
    ADC_TOPIC,
    CycleOrderWarning,
    MalformedMessageWarning,
    open_recording,
)


def _read(path):
    with open_recording(path) as rec, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = list(rec.cycles())
    return got, [w for w in caught if w.category is CycleOrderWarning]


def test_duplicate_cycles_are_skipped_with_one_warning(make_recording, tmp_path):
    rec = make_recording(cycles=10)
    bad = remux(rec.path, tmp_path / "dup.mcap", adc=lambda m: m[:5] + m[3:5] + m[5:8])
    got, caught = _read(bad)
    assert [c.index for c in got] == rec.indices[:8]
    (warning,) = caught
    msg = str(warning.message)
    assert msg.startswith(f"{bad}: skipped 2 {ADC_TOPIC} messages out of order")
    assert "cycle 3 at 0.15 s after cycle 4 at 0.2 s and 1 more" in msg


def test_reversed_cycles_keep_only_the_increasing_ones(make_recording, tmp_path):
    rec = make_recording(cycles=6)
    bad = remux(rec.path, tmp_path / "rev.mcap", adc=lambda m: m[::-1])
    got, caught = _read(bad)
    assert [c.index for c in got] == [rec.indices[-1]]
    assert "skipped 5 " in str(caught[0].message)


def test_time_going_back_is_out_of_order(make_recording, tmp_path):
    rec = make_recording(cycles=4)

    def back(messages):
        messages[2]["timestamp"] = {"sec": 0, "nsec": 0}
        return messages

    got, caught = _read(remux(rec.path, tmp_path / "t.mcap", adc=back))
    assert [c.index for c in got] == [0, 1, 3]
    assert len(caught) == 1


def test_undamaged_recording_has_no_order_warning(make_recording):
    rec = make_recording(cycles=5, index_step=3)
    got, caught = _read(rec.path)
    assert [c.index for c in got] == rec.indices and not caught


def _index_beyond_int64(rec, path, position):
    """``rec`` remuxed to ``path`` with the cycle index of message ``position`` = 2**63."""

    def huge(messages):
        messages[position]["cycle_index"] = 2**63
        return messages

    return remux(rec.path, path, adc=huge)


def test_cycle_index_beyond_int64_is_one_line(make_recording, tmp_path):
    bad = _index_beyond_int64(make_recording(cycles=3), tmp_path / "big.mcap", 1)
    why = f"{bad}: {ADC_TOPIC}: field 'cycle_index' = {2**63} must be in 0..2**63-1"
    with pytest.raises(RecordingError) as info, open_recording(bad, strict=True) as r:
        list(r.cycles())
    assert str(info.value) == why
    # not strict: that message is skipped with one warning, the other cycles are read
    with open_recording(bad) as r, pytest.warns(MalformedMessageWarning) as caught:
        assert [c.index for c in r.cycles()] == [0, 2]
    assert str(caught[0].message) == f"skipped 1 malformed messages: {why}"
    out = tmp_path / "o.h5"
    result = CliRunner().invoke(main, ["process", str(bad), "-o", str(out), "--strict"])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert result.stderr.strip().splitlines()[-1] == f"radarcli: error: {why}"
    assert not out.exists()
    result = CliRunner().invoke(main, ["process", str(bad), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert f"radarcli: warning: skipped 1 malformed messages: {why}" in result.stderr
    assert out.exists()


def test_interleaved_passes_each_count_their_own_malformed_messages(make_recording, tmp_path):
    bad = _index_beyond_int64(make_recording(cycles=4), tmp_path / "big.mcap", 2)
    with open_recording(bad) as r, pytest.warns(MalformedMessageWarning) as caught:
        a, b = r.cycles(), r.cycles()
        got = [next(a).index, next(b).index]  # b starts after a: both are under way
        got += [c.index for c in a] + [c.index for c in b]
    assert got == [0, 0, 1, 3, 1, 3]
    assert [str(w.message).split(":")[0] for w in caught] == ["skipped 1 malformed messages"] * 2


def _claims(**fields):
    return lambda cfg: cfg | fields


@pytest.mark.parametrize("fields", [{"num_channels": 600}, {"chirps_per_cycle": 20_000}])
def test_config_larger_than_the_data_is_refused_at_open(make_recording, tmp_path, fields):
    rec = make_recording(cycles=3)
    if "chirps_per_cycle" in fields:
        fields |= {"cycle_period_s": 10.0}
    bad = remux(rec.path, tmp_path / "claims.mcap", config=_claims(**fields))
    with pytest.raises(RecordingError) as info:
        open_recording(bad)
    msg = str(info.value)
    assert msg.startswith(f"{bad}: {ADC_TOPIC} (cycle 0): field 'shape' = [3, 4, 32] does not")


def test_process_of_a_lying_config_stays_small(make_recording, tmp_path):
    """K = 600 with 4-channel data: refused before the pipeline allocates (was 6-8 GB)."""
    rec = make_recording(cycles=3)
    bad = remux(rec.path, tmp_path / "k600.mcap", config=_claims(num_channels=600))
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
        "from radarcli.cli import main\n"
        "main(['process', sys.argv[1], '-o', sys.argv[2]])\n"
    )
    out = tmp_path / "o.h5"
    proc = subprocess.run(
        [sys.executable, "-c", code, str(bad), str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "field 'shape'" in proc.stderr
    assert not out.exists()
