"""Running scenarios: per-cycle determinism, range limits, and the written recording."""

from __future__ import annotations

import dataclasses
import math
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from radarcli.errors import OutputExistsError, UsageError
from radarcli.io.recording import open_recording
from radarcli.sim.run import SIM_EPOCH_S, parse_start_time, simulate_cycles, simulate_to_file
from radarcli.sim.scenario import load_scenario, parse_scenario

FAR = """\
name = "far"
cycles = 4
[host]
speed_mps = 0.0
[[vehicle]]
id = "leaver"
x_m = 190.0
y_m = 0.0
vx_mps = 60.0
"""


def test_same_seed_same_bytes_and_cycles_reproducible_alone() -> None:
    s = load_scenario("two-sources")
    a = [c.adc.tobytes() for c in simulate_cycles(s, 6, seed=3)]
    b = [c.adc.tobytes() for c in simulate_cycles(s, 6, seed=3)]
    c = [c.adc.tobytes() for c in simulate_cycles(s, 6, seed=4)]
    assert a == b
    assert all(x != y for x, y in zip(a, c, strict=True))
    (alone,) = simulate_cycles(s, 1, seed=3, start=4)
    assert alone.adc.tobytes() == a[4] and alone.index == 4
    assert alone.time_s == pytest.approx(4 * s.radar.cycle_period_s)


def test_two_sources_measured_snr_30_db() -> None:
    s = load_scenario("two-sources")
    cfg = s.radar
    b = round(30.0 / cfg.range_resolution_m)
    spec = np.array([np.fft.fft(c.adc, axis=-1) for c in simulate_cycles(s, 30)])
    p = np.abs(spec) ** 2  # (cycles, N, K, bins)
    noise = np.mean(np.delete(p, np.s_[b - 3 : b + 4], axis=-1))
    # two equal sources with independent unit-power gains: twice one source's power
    snr_each = (np.mean(p[..., b]) / noise - 1.0) / 2.0
    assert 10 * math.log10(snr_each) == pytest.approx(30.0, abs=1.0)


def test_side_by_side_echo_azimuths_in_truth() -> None:
    s = load_scenario("side-by-side")
    (cyc,) = simulate_cycles(s, 1)
    truth = {t.object_id: t for t in cyc.truth}
    assert truth["vehicle2"].azimuth_deg == pytest.approx(-4.0, abs=0.05)
    assert truth["vehicle1"].range_m == pytest.approx(50.0)


def test_target_beyond_max_range_is_silent_and_not_in_truth() -> None:
    s = parse_scenario(FAR, source="far.toml", default_name="far")
    r_max = s.radar.max_range_m  # 191.87 m: 190 m at cycle 0, 193 m at cycle 1
    c0, c1, *_ = simulate_cycles(s)
    assert [t.object_id for t in c0.truth] == ["leaver"] and c0.truth[0].range_m < r_max
    assert c1.truth == ()
    assert s.scene.states(c1.time_s)[0].range_m == pytest.approx(193.0)
    # no echo: the ADC of cycle 1 is that of the empty scene (same random draws, bit for bit)
    empty = dataclasses.replace(s, scene=dataclasses.replace(s.scene, targets=()))
    e0, e1 = simulate_cycles(empty, 2)
    assert c1.adc.tobytes() == e1.adc.tobytes()
    assert c0.adc.tobytes() != e0.adc.tobytes()


def test_empty_truth_is_recorded_as_an_empty_list(tmp_path: Path) -> None:
    s = parse_scenario(FAR, source="far.toml", default_name="far")
    simulate_to_file(s, tmp_path / "far.mcap")
    with open_recording(tmp_path / "far.mcap") as rec:
        assert rec.has_truth
        truth = [c.truth for c in rec.cycles()]
    assert truth[1:] == [(), (), ()] and truth[0] is not None and len(truth[0]) == 1


def test_bad_counts_are_usage_errors() -> None:
    s = load_scenario("two-sources")
    with pytest.raises(UsageError, match="--cycles = 0"):
        next(simulate_cycles(s, 0))
    with pytest.raises(UsageError, match="--seed = -1"):
        next(simulate_cycles(s, 1, seed=-1))


def test_recording_round_trip_with_truth(tmp_path: Path) -> None:
    s = load_scenario("side-by-side")
    out = tmp_path / "sbs.mcap"
    seen: list[int] = []
    res = simulate_to_file(s, out, cycles=5, seed=2, on_cycle=seen.append)
    assert seen == [0, 1, 2, 3, 4] and res.cycles == 5
    direct = list(simulate_cycles(s, 5, seed=2))
    with open_recording(out) as rec:
        assert rec.config == s.radar
        assert rec.metadata["scenario"] == "side-by-side" and rec.metadata["seed"] == "2"
        assert rec.has_truth and rec.num_cycles == 5
        got = list(rec.cycles())
    for g, d in zip(got, direct, strict=True):
        # stamped from the documented epoch, 2007-01-01T00:00:00Z (within float64 ns)
        assert g.index == d.index
        assert g.time_s == pytest.approx(SIM_EPOCH_S + d.time_s, abs=1e-6)
        np.testing.assert_array_equal(g.adc, d.adc)  # 16-bit codes round trip exactly
        assert g.truth is not None
        assert [t.object_id for t in g.truth] == ["vehicle1", "vehicle2"]
        assert g.truth[1].azimuth_deg == pytest.approx(d.truth[1].azimuth_deg)
    with pytest.raises(OutputExistsError):
        simulate_to_file(s, out, cycles=1)


def test_start_time_is_the_epoch_or_the_option(tmp_path: Path) -> None:
    """Simulated recordings start at 2007-01-01 (not 1970), or at --start-time; the same
    seed and start give the same bytes."""
    s = load_scenario("two-sources")
    assert datetime.fromtimestamp(SIM_EPOCH_S, UTC).isoformat() == "2007-01-01T00:00:00+00:00"
    a, b, c = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "c.mcap"
    simulate_to_file(s, a, cycles=3, seed=1)
    simulate_to_file(s, b, cycles=3, seed=1)
    assert a.read_bytes() == b.read_bytes()
    start = parse_start_time("2024-05-01T12:00:00.25+02:00")
    assert start == datetime(2024, 5, 1, 10, 0, 0, 250000, tzinfo=UTC).timestamp()
    assert parse_start_time("2024-05-01T10:00:00") == parse_start_time("2024-05-01T10:00:00Z")
    simulate_to_file(s, c, cycles=3, seed=1, start_time_s=start)
    with open_recording(a) as ra, open_recording(c) as rc:
        assert ra.start_time_s == SIM_EPOCH_S
        assert rc.start_time_s == pytest.approx(start, abs=1e-6)
        assert rc.metadata["start_time_s"] == repr(start)
        period = s.radar.cycle_period_s
        assert [x.time_s for x in rc.cycles()] == pytest.approx(
            [start, start + period, start + 2 * period], abs=1e-6
        )


@pytest.mark.parametrize("text", ["yesterday", "1969-12-31T23:59:59Z", "2101-01-01", ""])
def test_bad_start_time_names_the_option(text: str) -> None:
    with pytest.raises(UsageError, match=r"--start-time = .* is invalid"):
        parse_start_time(text)


def test_failed_run_leaves_no_file(tmp_path: Path) -> None:
    s = parse_scenario(FAR, source="far.toml", default_name="far")
    out = tmp_path / "far.mcap"

    def fail(index: int) -> None:
        if index == 2:
            raise OSError("disk gone")

    with pytest.raises(OSError, match="disk gone"):
        simulate_to_file(s, out, on_cycle=fail)
    assert list(tmp_path.iterdir()) == []


def test_side_by_side_measured_snr_at_least_20_db() -> None:
    s = load_scenario("side-by-side")
    spec = np.array([np.fft.fft(c.adc, axis=-1) for c in simulate_cycles(s, 40)])
    p = np.abs(spec) ** 2
    b = 67  # both cars: 50.0 m and 50.12 m with 0.75 m bins
    assert int(np.argmax(p.mean(axis=(0, 1, 2)))) == b
    noise = np.mean(np.delete(p, np.s_[b - 4 : b + 5], axis=-1))
    snr_each = (np.mean(p[..., b]) / noise - 1.0) / 2.0  # two equal Swerling-1 cars
    assert 10 * math.log10(snr_each) >= 20.0


def test_interrupted_run_leaves_nothing(tmp_path: Path) -> None:
    s = load_scenario("highway")
    out = tmp_path / "hw.mcap"

    def interrupt(index: int) -> None:
        if index == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        simulate_to_file(s, out, cycles=10, on_cycle=interrupt)
    assert list(tmp_path.iterdir()) == []


def test_scenarios_compare_by_value() -> None:
    assert load_scenario("highway") == load_scenario("highway")
    assert load_scenario("highway") != load_scenario("side-by-side")
