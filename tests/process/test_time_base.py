"""The time base is exact: a cycle's log time (integer ns) goes from the recording to both
outputs unchanged, and simulated cycles are exactly ``cycle_period_s`` apart.

A float Unix time resolves only 0.24 us (2**-22 s at 1.2e9 s), so before this the periods
of a simulated recording alternated between 49_999_872 and 50_000_128 ns, and an output's
timestamps differed from its input's by up to 0.12 us (a join on log time failed).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from mcap.reader import make_reader

from radarcli.errors import RecordingError
from radarcli.io.mcap_codec import time_to_ns
from radarcli.io.recording import ADC_TOPIC, RecordingWriter, open_recording
from radarcli.pipeline_config import preset
from radarcli.process import process_recording
from radarcli.radar import RadarConfig
from radarcli.sim.run import SIM_EPOCH_S, simulate_to_file
from radarcli.sim.scenario import load_scenario

#: Capture-like log times: ns that no float64 Unix time holds (2025-12-16, odd ns, a gap).
CAPTURE_NS = [1_765_900_000_123_456_789 + k * 50_000_001 for k in range(6)] + [
    1_765_900_000_123_456_789 + 9 * 50_000_001 + 7
]


def _log_times(path: Path, topic: str) -> list[int]:
    with open(path, "rb") as f:
        return [m.log_time for _, ch, m in make_reader(f).iter_messages() if ch.topic == topic]


def test_time_to_ns_takes_datetime64_exactly() -> None:
    ns = CAPTURE_NS[0]
    assert time_to_ns(np.datetime64(ns, "ns"), source="x") == ns
    assert time_to_ns(np.datetime64(ns // 1000, "us"), source="x") == ns // 1000 * 1000
    assert time_to_ns(ns / 1e9, source="x") != ns  # the float is 0.24 us coarse here
    with pytest.raises(RecordingError, match=r"x: time = .* is not a time"):
        time_to_ns(np.datetime64("NaT", "ns"), source="x")
    with pytest.raises(RecordingError, match="1970"):
        time_to_ns(np.datetime64(-1, "ns"), source="x")
    # past int64 ns (2262) but within MCAP's uint64 log time: exact, not wrapped
    want = int(np.datetime64("2500-01-01", "s").astype(np.int64)) * 10**9
    assert time_to_ns(np.datetime64("2500-01-01", "s"), source="x") == want
    assert time_to_ns(np.datetime64("2500", "Y"), source="x") == want
    with pytest.raises(RecordingError, match=r"1970\.\.2554"):
        time_to_ns(np.datetime64("2600-01-01", "s"), source="x")


def test_simulated_cycles_are_exactly_one_period_apart(tmp_path: Path) -> None:
    scen = load_scenario("two-sources")
    out = simulate_to_file(scen, tmp_path / "s.mcap", cycles=25, seed=0)
    period_ns = round(scen.radar.cycle_period_s * 1e9)
    start_ns = round(SIM_EPOCH_S) * 10**9
    want = [start_ns + k * period_ns for k in range(25)]
    assert _log_times(out.path, ADC_TOPIC) == want
    with open_recording(out.path) as rec:
        assert [c.time_ns for c in rec.cycles()] == want


@pytest.mark.parametrize("suffix", [".h5", ".mcap"])
def test_outputs_carry_the_input_log_times_exactly(tmp_path: Path, suffix: str) -> None:
    cfg = RadarConfig.from_dict({"samples_per_chirp": 64, "num_channels": 8, "chirps_per_cycle": 3})
    rng = np.random.default_rng(0)
    rec = tmp_path / "capture.mcap"
    shape = (cfg.chirps_per_cycle, cfg.num_channels, cfg.samples_per_chirp)
    with RecordingWriter(rec, cfg) as w:
        for k, ns in enumerate(CAPTURE_NS):
            noise = rng.normal(size=shape) + 1j * rng.normal(size=shape)
            w.write_cycle(k if k < 6 else 9, np.datetime64(ns, "ns"), 1e-4 * noise)
    assert _log_times(rec, ADC_TOPIC) == CAPTURE_NS
    out = tmp_path / f"out{suffix}"
    process_recording(rec, out, preset("proposed"), image=False)
    if suffix == ".mcap":
        for topic in ("/radar/targets", "/radar/tracks", "/radar/targets/points"):
            assert _log_times(out, topic) == CAPTURE_NS, topic
        return
    with h5py.File(out) as f:
        units = f["time"].attrs["units"]
        offsets = f["time"][:]
    assert units == "seconds since 2025-12-16T15:46:40.123456Z"
    origin_ns = CAPTURE_NS[0] // 1000 * 1000
    # each offset is the float nearest (log time - origin) / 1e9: back to the same ns
    assert [origin_ns + round(t * 1e9) for t in offsets.tolist()] == CAPTURE_NS
    np.testing.assert_array_equal(offsets, [(ns - origin_ns) / 1e9 for ns in CAPTURE_NS])


def test_target_and_track_rows_carry_their_cycle_time_exactly(tmp_path: Path) -> None:
    # an odd start (to the us, as --start-time): the origin is the first cycle itself
    start_s = 1_765_900_000.123457
    out = simulate_to_file(
        load_scenario("side-by-side"), tmp_path / "s.mcap", cycles=12, start_time_s=start_s
    )
    h5 = tmp_path / "o.h5"
    process_recording(out.path, h5, preset("proposed"), image=False)
    with h5py.File(h5) as f:
        root = dict(zip(f["cycle"][:].tolist(), f["time"][:].tolist(), strict=True))
        assert f["time"].attrs["units"] == "seconds since 2025-12-16T15:46:40.123457Z"
        for group in ("targets", "tracks"):
            cycles, times = f[group]["cycle"][:].tolist(), f[group]["time"][:].tolist()
            assert len(cycles) > 12, group  # the cars, every cycle
            assert times == [root[c] for c in cycles], group  # bit for bit
    assert [round(t * 1e9) for t in root.values()] == [50_000_000 * k for k in range(12)]


def test_pipeline_refuses_times_in_s_and_ns_that_disagree(tmp_path: Path) -> None:
    from radarcli.pipeline import Pipeline

    out = simulate_to_file(load_scenario("two-sources"), tmp_path / "s.mcap", cycles=2)
    with open_recording(out.path) as rec:
        cycles = list(rec.cycles())
        pl = Pipeline(rec.config, preset("proposed"), image=False)
    adc = np.stack([c.adc for c in cycles])
    idx, ns = [c.index for c in cycles], [c.time_ns for c in cycles]
    results, _ = pl.step_block(idx, [c.time_s for c in cycles], adc, pl.initial_state(), ns)
    assert [r.time_ns for r in results] == ns
    with pytest.raises(ValueError, match="is not times_ns"):
        pl.step_block(idx, [c.time_s + 1e-3 for c in cycles], adc, pl.initial_state(), ns)
    with pytest.raises(ValueError, match="2 indices and 1 times_ns differ"):
        pl.step_block(idx, [c.time_s for c in cycles], adc, pl.initial_state(), ns[:1])
