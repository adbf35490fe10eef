"""Scenes valid for any length: visibility (range, field of view, behind), min_gap_m, clipping.

An object is visible while its reference point is ahead of the radar (x > 0), inside the
scene's field of view and nearer than the radar's maximum range; otherwise it is silent and
absent from the truth. A vehicle with ``min_gap_m`` never comes nearer than that.
"""

from __future__ import annotations

import hashlib
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from radarcli.errors import ScenarioError
from radarcli.sim.run import clipping_message, format_runs, simulate_cycles
from radarcli.sim.scenario import builtin_names, load_scenario, parse_scenario
from radarcli.sim.scene import GAP_ACCEL_MPS2, ConstantVelocity, Scene, Target
from radarcli.sim.synth import synthesize_cycle_counted

CYCLES = 10_000

# sha256 of the ADC bytes and of the truth (6 decimals) of cycles 0-199, seed 0, made with
# radarcli before scenes became valid for any length (commit 348beca): the first cycles of
# every built-in must stay bit-identical (the paper tests and benchmarks use them).
FIRST_200 = {
    "highway": (
        "e49c94567b077e5c9cbae0bb6129a31c85d08146384e57946afe03be8cf649e9",
        "175d5996df0285b899ffdb9cd2a12e8f054d291706da0326b5837d1da59d32e3",
    ),
    "overtake": (
        "43899a441b4aa8458032a8e27ebea9f17f50f1e269f506627ef93b61638cf3d4",
        "d9970dd8d740da5a1bc6c547841650479a3a0ff76759f94505be1d0f5b9ea661",
    ),
    "side-by-side": (
        "89412cb64f7b7eb135c6773e84d4ba2c394dd007b1bd4c56269c794bb8ea98e6",
        "ec001a838274857fcd8ac1ba3c476f4d8b472020ef7a6685e8feb6f865d59afd",
    ),
    "two-sources": (
        "c5ba597331d15617e4959456378d5994e5c93b589a53effd92405993e51d98c4",
        "d842cf11cc23ed4b5916d5046454b7ae4b360a394e48aeee8b06fa44baf1564d",
    ),
}


def _leave_cycle(period_s: float, t_s: float) -> int:
    """First cycle index at or after time ``t_s``."""
    return math.ceil(t_s / period_s - 1e-9)


@pytest.mark.parametrize("name", sorted(FIRST_200))
def test_first_200_cycles_of_builtins_unchanged(name: str) -> None:
    adc, truth = hashlib.sha256(), hashlib.sha256()
    for c in simulate_cycles(load_scenario(name), 200, seed=0):
        adc.update(c.adc.tobytes())
        for o in c.truth:
            truth.update(
                f"{c.index} {o.object_id} {o.x_m:.6f} {o.y_m:.6f} {o.range_m:.6f} "
                f"{o.azimuth_deg:.6f} {o.radial_velocity_mps:.6f}\n".encode()
            )
    assert (adc.hexdigest(), truth.hexdigest()) == FIRST_200[name]


@pytest.mark.parametrize("name", ["highway", "overtake", "side-by-side", "two-sources"])
def test_builtin_geometry_valid_for_10000_cycles(name: str) -> None:
    assert name in builtin_names()
    s = load_scenario(name)
    cfg, scene = s.radar, s.scene
    fov = math.radians(scene.fov_deg)
    present: dict[str, list[int]] = {t.object_id: [] for t in scene.targets}
    for i in range(CYCLES):
        t = i * cfg.cycle_period_s
        truth = scene.truth(t, max_range_m=cfg.max_range_m)
        for o in truth:
            assert 0 < o.x_m and 0 < o.range_m < cfg.max_range_m, (i, o)
            assert abs(o.azimuth_deg) <= scene.fov_deg and math.isfinite(o.radial_velocity_mps)
            present[o.object_id].append(i)
        scat = scene.scatterers(t, max_range_m=cfg.max_range_m)
        assert np.all((scat.range_m > 0) & (scat.range_m < cfg.max_range_m))
        assert np.all(np.abs(scat.azimuth_rad) <= fov)
        echoing = {scene.targets[k].object_id for k in np.unique(scat.owner[scat.owner >= 0])}
        assert echoing <= {o.object_id for o in truth}, i  # only visible objects echo
    # objects leave once and for good, at the cycle the geometry says
    last = {k: (v[-1] if v else -1) for k, v in present.items()}
    assert all(v == list(range(len(v))) for v in present.values())
    period, r_max = cfg.cycle_period_s, cfg.max_range_m
    if name == "highway":
        # left-lane: 90 m ahead, +2 m/s, 3.5 m left: hypot(90 + 2 t, 3.5) reaches max range
        assert last["left-lane"] + 1 == _leave_cycle(
            period, (math.sqrt(r_max**2 - 3.5**2) - 90) / 2
        )
        assert last["left-lane"] + 1 == 1019
        # truck-right: 40 m ahead, -1 m/s, 3.5 m right: leaves the 60 deg FOV at x = 2.02 m
        x_fov = 3.5 / math.tan(math.radians(60.0))
        assert last["truck-right"] + 1 == _leave_cycle(period, 40.0 - x_fov) == 760
        assert last["ahead"] == CYCLES - 1  # keeps its 30 m gap to the end
    elif name == "overtake":
        x_out = math.sqrt(r_max**2 - 3.5**2)
        assert last["vehicle2"] + 1 == _leave_cycle(period, (x_out - 35.0) / 3.0) == 1046
        assert last["vehicle1"] == CYCLES - 1
    else:
        assert all(v == CYCLES - 1 for v in last.values())
    # and the ADC of the last cycle synthesises
    (end,) = simulate_cycles(s, 1, start=CYCLES - 1)
    assert end.adc.shape == (cfg.chirps_per_cycle, cfg.num_channels, cfg.samples_per_chirp)
    assert end.clipped_components == 0


def test_highway_ahead_keeps_its_gap() -> None:
    s = load_scenario("highway")
    scene, host = s.scene, s.scene.host_speed_mps
    (ahead,) = [t for t in scene.targets if t.object_id == "ahead"]
    assert ahead.min_gap_m == 30.0
    closing = host - 20.0  # 2 m/s
    ramp_start = (60.0 - 30.0 - closing**2 / (2 * GAP_ACCEL_MPS2)) / closing  # 14 s
    assert ramp_start == pytest.approx(14.0)
    ts = np.arange(0.0, 60.0, 0.05)
    state = np.array([scene.target_state(ahead, t) for t in ts])
    gap = state[:, 0] - host * ts
    before = ts < ramp_start
    # unchanged before the ramp (bit for bit: the paper's cycles)
    assert np.array_equal(state[before, 0], 60.0 + 20.0 * ts[before])
    assert np.all(state[before, 2] == 20.0)
    assert gap.min() == pytest.approx(30.0) and np.all(gap >= 30.0 - 1e-12)
    after = ts >= ramp_start + closing / GAP_ACCEL_MPS2  # 16 s
    np.testing.assert_allclose(gap[after], 30.0)
    assert np.all(state[after, 2] == host)
    # velocity is the derivative of position and changes at 1 m/s^2 at most
    for t in (13.0, 14.5, 15.0, 15.9, 17.0):
        xa, xb = scene.target_state(ahead, t - 1e-5)[0], scene.target_state(ahead, t + 1e-5)[0]
        assert scene.target_state(ahead, t)[2] == pytest.approx((xb - xa) / 2e-5, abs=1e-6)
    assert np.max(np.abs(np.diff(state[:, 2]))) <= GAP_ACCEL_MPS2 * 0.05 + 1e-12
    # in the truth: radial velocity -2 m/s before, 0 after
    (t15,) = [o for o in scene.truth(15.0) if o.object_id == "ahead"]
    assert t15.radial_velocity_mps == pytest.approx(-1.0) and t15.range_m > 30.0
    (t20,) = [o for o in scene.truth(20.0) if o.object_id == "ahead"]
    assert (t20.range_m, t20.radial_velocity_mps) == (pytest.approx(30.0), 0.0)


def test_min_gap_too_close_at_start_ramps_from_zero_and_validation() -> None:
    car = Target("car", ConstantVelocity(12.0, 0.0, 10.0), min_gap_m=10.0)
    scene = Scene(host_speed_mps=20.0, targets=(car,))  # closing 10 m/s, 2 m to spare
    gaps = [scene.target_state(car, t)[0] - 20.0 * t for t in np.linspace(0, 5, 501)]
    assert min(gaps) == pytest.approx(10.0) and gaps[0] == 12.0
    receding = Target("r", ConstantVelocity(12.0, 0.0, 30.0), min_gap_m=10.0)
    s2 = Scene(host_speed_mps=20.0, targets=(receding,))
    assert s2.target_state(receding, 3.0) == receding.trajectory.state(3.0)
    with pytest.raises(ScenarioError, match=r"min_gap_m = 15\.0 is invalid"):
        Scene(
            host_speed_mps=20.0, targets=(Target("c", ConstantVelocity(12.0, 0.0), min_gap_m=15.0),)
        )
    with pytest.raises(ScenarioError, match=r"min_gap_m = 0\.0 is invalid"):
        Target("c", ConstantVelocity(12.0, 0.0), min_gap_m=0.0)
    bad = '[[vehicle]]\nid = "c"\nx_m = 20.0\ny_m = 0.0\nmin_gap_m = -1.0\n'
    with pytest.raises(ScenarioError, match=r"^b\.toml:5: \[\[vehicle\]\] #1: key 'min_gap_m'"):
        parse_scenario(bad, source="b.toml", default_name="b")
    ok = parse_scenario(bad.replace("-1.0", "8.0"), source="b.toml", default_name="b")
    assert ok.scene.targets[0].min_gap_m == 8.0


# a 40 dBsm point in the host's lane, no min_gap_m, closing at 20 m/s from 30 m: 1 m per cycle,
# x = 30 - i at cycle i; it clips the ADC when nearer than about 7 m and is behind at cycle 30
FAR = """\
name = "through"
cycles = 40
[host]
speed_mps = 20.0
[[point]]
id = "far"
x_m = 150.0
y_m = 0.0
vx_mps = 40.0
"""
DRIVEN_THROUGH = FAR + '[[point]]\nid = "box"\nx_m = 30.0\ny_m = 0.0\nrcs_dbsm = 40.0\n'


def test_object_driven_through_or_out_of_range_is_silent_and_absent() -> None:
    s = parse_scenario(DRIVEN_THROUGH, source="t.toml", default_name="t")
    cfg = s.radar
    cycles = list(simulate_cycles(s))
    ids = [[o.object_id for o in c.truth] for c in cycles]
    assert all("box" in v for v in ids[:30]) and not any("box" in v for v in ids[30:])
    assert s.scene.states(30 * cfg.cycle_period_s)[1].x_m == pytest.approx(0.0)
    # far: 150 m + 20 m/s relative; beyond max range (191.87 m) from t = 2.09 s, cycle 42 > 40
    far_out = _leave_cycle(cfg.cycle_period_s, (cfg.max_range_m - 150.0) / 20.0)
    assert all(("far" in v) == (i < far_out) for i, v in enumerate(ids))
    for c in cycles:
        for o in c.truth:
            assert o.range_m > 0 and o.x_m > 0 and abs(o.azimuth_deg) <= 60.0
    assert [o.range_m for o in cycles[29].truth if o.object_id == "box"] == [pytest.approx(1.0)]
    # it clips on the way in, not once it is behind
    clipped = [c.index for c in cycles if c.clipped_components]
    assert clipped == list(range(23, 30))
    # behind: the same ADC as a scene without it (same random draws: it is not there at all)
    alone = parse_scenario(FAR, source="f.toml", default_name="f")
    for c in (30, 35, 39):
        (ref,) = simulate_cycles(alone, 1, start=c)
        assert cycles[c].adc.tobytes() == ref.adc.tobytes()
    assert cycles[29].adc.tobytes() != next(simulate_cycles(alone, 1, start=29)).adc.tobytes()


def test_object_beyond_max_range_contributes_no_echo() -> None:
    s = parse_scenario(
        '[[point]]\nid = "p"\nrange_m = 100.0\nazimuth_deg = 0.0\nvx_mps = 40.0\nrcs_dbsm = 30.0\n',
        source="p.toml",
        default_name="p",
    )
    cfg = s.radar
    rng = np.random.default_rng
    # 2 m per cycle from 100 m: in range through cycle 45 (190 m), beyond from cycle 46
    out = _leave_cycle(cfg.cycle_period_s, (cfg.max_range_m - 100.0) / 40.0)
    assert out == 46
    inside = s.scene.scatterers(45 * 0.05, max_range_m=cfg.max_range_m)
    beyond = s.scene.scatterers(out * 0.05, max_range_m=cfg.max_range_m)
    assert len(inside) == 1 and len(beyond) == 0
    assert s.scene.truth(out * 0.05, max_range_m=cfg.max_range_m) == ()
    assert s.scene.states(out * 0.05)[0].range_m >= cfg.max_range_m  # still tracked, not seen
    adc, _ = synthesize_cycle_counted(cfg, inside, rng(0))
    power = np.abs(np.fft.fft(adc, axis=-1)).mean(axis=(0, 1)) ** 2
    assert abs(int(np.argmax(power)) - 190.0 / cfg.range_resolution_m) < 1.0  # bin 253.5
    adc, _ = synthesize_cycle_counted(cfg, beyond, rng(0))
    power = np.abs(np.fft.fft(adc, axis=-1)).mean(axis=(0, 1)) ** 2
    assert power.max() < 10 * np.median(power)  # noise only: nothing aliased into bin 0..2


def test_behind_and_outside_fov_never_range_zero_or_azimuth_180() -> None:
    # static posts 20 m ahead, 0, 1.2 and 10.3 m to the left; the host passes at 10 m/s
    lateral = (0.0, 1.2, 10.3)
    posts = tuple(Target(f"p{y}", ConstantVelocity(20.0, y)) for y in lateral)
    scene = Scene(host_speed_mps=10.0, targets=posts, fov_deg=45.0)
    last: dict[str, int] = {}
    for i in range(80):  # x = 20 - 0.5 i
        for o in scene.truth(i * 0.05):
            assert o.x_m > 0 and o.range_m > 0 and abs(o.azimuth_deg) <= 45.0
            last[o.object_id] = i
        assert all(math.isfinite(o.range_m) for o in scene.states(i * 0.05))
    # visible while x > 0 and |y| / x <= tan(45 deg), i.e. x >= |y|: the last such cycle
    for y in lateral:
        assert last[f"p{y}"] == max(i for i in range(80) if 20 - 0.5 * i > max(y, 0.0))
    # behind, the state (not the truth) has the azimuth of 180 deg
    assert scene.states(3.0)[0].azimuth_deg == pytest.approx(180.0)


def test_format_runs_and_clipping_message() -> None:
    assert format_runs([(3, 5), (9, 9), (12, 20)]) == "3-5, 9, 12-20"
    many = [(i * 10, i * 10 + 1) for i in range(20)]
    assert format_runs(many) == "0-1, 10-11, 20-21, 30-31, 40-41, 50-51, 60-61, ..., 190-191"
    msg = clipping_message(((23, 29), (40, 40)), 1234, 100, 12288, 1.0)
    assert msg == (
        "ADC clipping in 8 of 100 cycles (cycle 23-29, 40): 1234 sample components exceeded "
        "full scale 1 V (of 12288 per cycle)"
    )


def test_simulate_to_file_warns_clipping_once_naming_cycles(tmp_path: Path) -> None:
    from radarcli.io.recording import open_recording
    from radarcli.sim.run import simulate_to_file
    from radarcli.sim.synth import ClippingWarning

    s = parse_scenario(DRIVEN_THROUGH, source="t.toml", default_name="t")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate_to_file(s, tmp_path / "t.mcap")
    clip = [w for w in caught if issubclass(w.category, ClippingWarning)]
    assert len(clip) == 1
    msg = str(clip[0].message)
    assert msg.startswith("ADC clipping in 7 of 40 cycles (cycle 23-29): ")
    assert res.clipped_cycles == ((23, 29),) and f": {res.clipped_components} sample" in msg
    with open_recording(tmp_path / "t.mcap") as rec:
        truth = [c.truth for c in rec.cycles()]
    assert [len(t or ()) for t in truth] == [2] * 30 + [1] * 10
