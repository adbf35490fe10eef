"""`radarcli simulate` on a bad scenario file: one line naming file, line, key and value, exit 2.

Values beyond the recording's dimension limits, beyond the scenario's own run limits and
physically absurd magnitudes are refused when the scenario is loaded, before any output is
opened, and never reach numpy (no overflow warnings, no NaN samples).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from click.testing import CliRunner

from radarcli.cli import main
from radarcli.sim.scenario import builtin_scenarios, load_scenario
from radarcli.sim.scene import BOUNDS, MAX_POSITION_M, MAX_RCS_DBSM, MAX_SPEED_MPS

# line numbers: 1 name, 2 cycles, 3 [radar], 4 a radar key, 5 [host], 6 speed_mps,
# 7 [[vehicle]], 8 id, 9 x_m, 10 y_m, 11 vx_mps, 12 rcs_dbsm
BASE = """\
name = "t"
cycles = 3
[radar]
num_channels = 8
[host]
speed_mps = 0.0
[[vehicle]]
id = "a"
x_m = 30.0
y_m = 0.0
vx_mps = 0.0
rcs_dbsm = 10.0
"""


def run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.stdout, res.stderr


def error_line(tmp_path: Path, scenario: Path) -> str:
    """The one stderr line of a failed ``simulate``; checks exit 2 and that nothing was written."""
    out = tmp_path / "o.mcap"
    code, _, err = run("simulate", str(scenario), "-o", str(out))
    lines = err.splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert not any("warning" in line for line in lines), err
    assert lines[0].startswith("radarcli: error: "), err
    assert not out.exists()
    return lines[0].removeprefix("radarcli: error: ")


@pytest.mark.parametrize(
    ("old", "new", "line", "key", "value"),
    [
        # [radar] beyond a recording's limits: the file, not the output, exit 2
        ("num_channels = 8", "num_channels = 100000", 4, "'num_channels'", "100000"),
        (
            "num_channels = 8",
            "cycle_period_s = 10.0\nchirps_per_cycle = 100000",
            5,
            "'chirps_per_cycle'",
            "100000",
        ),
        (
            "num_channels = 8",
            "sample_rate_hz = 1e12\nsamples_per_chirp = 20000000",
            5,
            "'samples_per_chirp'",
            "20000000",
        ),
        (
            "num_channels = 8",
            "num_channels = 1024\nsamples_per_chirp = 4096\nsample_rate_hz = 1e12",
            5,
            "samples per cycle",
            "12582912",
        ),
        # positive-only radar fields have physical upper bounds: no overflow, no traceback
        ("num_channels = 8", "cycle_period_s = 1e300", 4, "cycle_period_s", "1e+300"),
        ("num_channels = 8", "adc_full_scale_v = 1e300", 4, "adc_full_scale_v", "1e+300"),
        ("num_channels = 8", "ref_range_m = 1e300", 4, "ref_range_m", "1e+300"),
        # the scenario's own cycles, not --cycles
        ("cycles = 3", "cycles = 2000000", 2, "key 'cycles'", "2000000"),
        # absurd magnitudes
        ("rcs_dbsm = 10.0", "rcs_dbsm = 1e308", 12, "key 'rcs_dbsm'", "1e+308"),
        ("rcs_dbsm = 10.0", "rcs_dbsm = -1e308", 12, "key 'rcs_dbsm'", "-1e+308"),
        ("vx_mps = 0.0", "vx_mps = 1e308", 11, "key 'vx_mps'", "1e+308"),
        ("vx_mps = 0.0", "vy_mps = -2000.0", 11, "key 'vy_mps'", "-2000.0"),
        ("x_m = 30.0", "x_m = 1e308", 9, "key 'x_m'", "1e+308"),
        ("speed_mps = 0.0", "speed_mps = 1e308", 6, "key 'speed_mps'", "1e+308"),
        (
            "vx_mps = 0.0",
            "lane_change = { to_y_m = 3.5, start_s = 0.0, duration_s = 1e-300 }",
            11,
            "duration_s",
            "1e-300",
        ),
        ("rcs_dbsm = 10.0", "points = [{ dx_m = 1e9 }]", 12, "key 'dx_m'", "1000000000.0"),
        # one prefix, with the line
        ("speed_mps = 0.0", "speed_mps = [1]", 6, "key 'speed_mps'", "[1]"),
        ("speed_mps = 0.0", "speed_mps = nan", 6, "key 'speed_mps'", "nan"),
        ("rcs_dbsm = 10.0", "min_gap_m = 40.0", 12, "min_gap_m", "40.0"),
    ],
)
def test_bad_value_is_one_line_with_file_line_key_and_value(
    tmp_path: Path, old: str, new: str, line: int, key: str, value: str
) -> None:
    scen = tmp_path / "bad.toml"
    assert old in BASE
    scen.write_text(BASE.replace(old, new, 1))
    msg = error_line(tmp_path, scen)
    assert msg.startswith(f"{scen}:{line}: "), msg
    assert msg.count(str(scen)) == 1, msg  # no doubled prefix
    assert f" {value} " in f" {msg} " or f"= {value}" in msg, msg
    assert key in msg, msg
    assert ("top level" in msg) == (key == "key 'cycles'"), msg


def test_directory_is_not_a_scenario(tmp_path: Path) -> None:
    d = tmp_path / "dirin"
    d.mkdir()
    assert error_line(tmp_path, d) == f"{d}: is a directory, not a scenario file"


def test_binary_file_is_not_a_scenario(tmp_path: Path) -> None:
    b = tmp_path / "x.h5"
    b.write_bytes(b"\x89HDF\r\n\x1a\n\xff\xfe\x92\x00")
    assert error_line(tmp_path, b) == f"{b}: not a scenario TOML file (not UTF-8 text)"


def test_point_nearer_than_a_centimetre_is_silent_not_nan(tmp_path: Path) -> None:
    """A range of 1e-200 m would give an echo amplitude of 1e400: silent instead."""
    scen = tmp_path / "near.toml"
    scen.write_text('cycles = 2\n[[point]]\nid = "p"\nx_m = 1e-200\ny_m = 0.0\n')
    s = load_scenario(scen)
    assert len(s.scene.scatterers(0.0)) == 0 and s.scene.truth(0.0) == ()
    out = tmp_path / "near.mcap"
    code, _, err = run("simulate", str(scen), "-o", str(out))
    assert code == 0 and err == "", err


def test_builtins_are_within_the_bounds() -> None:
    """The bounds are generous: every built-in is far inside them."""
    assert set(BOUNDS) >= {"x_m", "vx_mps", "speed_mps", "rcs_dbsm", "min_gap_m"}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scenarios = builtin_scenarios()
    for s in scenarios:
        assert abs(s.scene.host_speed_mps) <= MAX_SPEED_MPS / 10
        for t in s.scene.targets:
            assert all(abs(v) <= MAX_POSITION_M / 100 for v in t.trajectory.state(0.0))
            assert all(abs(p.rcs_dbsm) <= MAX_RCS_DBSM / 2 for p in t.points)


def test_the_cycles_option_and_the_scenario_share_one_limit() -> None:
    """commands/simulate.py imports only click (a light CLI), so it spells the number out."""
    from radarcli.commands.simulate import command
    from radarcli.sim.scenario import MAX_CYCLES

    (opt,) = [p for p in command.params if p.name == "cycles"]
    assert opt.type.max == MAX_CYCLES  # type: ignore[attr-defined]
