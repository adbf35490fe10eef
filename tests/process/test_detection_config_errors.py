"""A detection or tracking section that cannot work: one line naming file, key and value, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner, Result

from radarcli.cli import main


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ("[detection]\npfa = 1.5\n", "detection: pfa = 1.5 is invalid: in (0, 1)"),
        ("[detection]\npfa = 0\n", "detection: pfa = 0.0 is invalid: in (0, 1)"),
        ("[detection]\nalpha = 1.0\n", "detection: alpha = 1.0 is invalid"),
        ('[detection]\nprofile = "bogus"\n', "detection: profile = 'bogus' is invalid"),
        ('[detection]\ncfar = "go"\n', "detection: cfar = 'go' is invalid"),
        ("[detection]\nbeam_oversampling = 0.5\n", "beam_oversampling = 0.5 is invalid"),
        ("[detection]\ncluster_lateral_m = -1\n", "cluster_lateral_m = -1.0 is invalid"),
        ("azimuth_max_deg = 100.0\n", "azimuth_max_deg = 100.0 is invalid"),
        ("azimuth_min_deg = -95\n", "azimuth_min_deg = -95.0 is invalid"),
        (
            "[detection]\ntraining_cells = 200\n",
            "detection: training_cells = 200 is invalid: the CFAR window (guard_cells = 2, then "
            "training_cells = 200 every 2 bins for the 'hann' window) reaches +-401 bins, "
            "beyond the 256 range bins of ",
        ),
        (
            "[tracking]\nconfirm_hits = 7\nconfirm_window = 6\n",
            "tracking: confirm_hits = 7 is invalid: an integer in 1..confirm_window (6)",
        ),
        ("[tracking]\nrange_std_m = -0.3\n", "tracking: range_std_m = -0.3 is invalid"),
        ("[tracking]\naccel_std_mps2 = -1\n", "tracking: accel_std_mps2 = -1.0 is invalid"),
        ('[tracking]\ntracker = "jpda"\n', "tracking: tracker = 'jpda' is invalid"),
        ("[tracking]\ngate_probability = 1\n", "tracking: gate_probability = 1.0 is invalid"),
        ("[tracking]\nbogus = 1\n", "unknown key tracking.bogus"),
        (
            "azimuth_min_deg = 70.0\n",
            "azimuth_min_deg = 70.0 is invalid: the azimuth grid starts at or beyond +60 deg, "
            "outside the field of view of ",
        ),
    ],
)
def test_bad_detection_section(
    scenes: dict[str, Path], tmp_path: Path, body: str, expected: str
) -> None:
    toml = tmp_path / "bad.toml"
    toml.write_text(body)
    out = tmp_path / "out.h5"
    r = CliRunner().invoke(
        main, ["process", str(scenes["side-by-side"]), "-o", str(out), "--pipeline", str(toml)]
    )
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert expected in lines[0]
    # the TOML file is named first, also for a value that only fails against this radar
    assert lines[0].startswith(f"radarcli: error: {toml}: ")
    assert not out.exists()


#: Values that only fail against the recording's radar (256 range bins of 0.75 m, the last
#: at 191.12 m, K = 8 channels, +-60 deg field of view): (TOML, key = value, the radar's limit).
RADAR_CASES = [
    (
        "[detection]\ntraining_cells = 500\n",
        "detection: training_cells = 500 is invalid",
        "beyond the 256 range bins of {rec}'s radar: at most 127 here",
    ),
    (
        "[detection]\nguard_cells = 300\n",
        "detection: guard_cells = 300 is invalid",
        "beyond the 256 range bins of {rec}'s radar: at most 232 with training_cells = 12",
    ),
    (
        "[detection]\nguard_cells = 240\n",  # fits alone, not with the 12 training cells
        "detection: guard_cells = 240 is invalid",
        "reaches +-263 bins, beyond the 256 range bins of {rec}'s radar",
    ),
    (
        "sources = 8\n",
        "sources = 8 is invalid",
        "the number of waves must be < the K = 8 channels of {rec}'s radar",
    ),
    (
        "spatial_smoothing = 20\n",
        "spatial_smoothing = 20 is invalid",
        "subarray size must be in 2..K = 8, the channels of {rec}'s radar",
    ),
    (
        "[detection]\nmin_range_m = 1000\n",
        "detection: min_range_m = 1000.0 is invalid",
        "the last of the 256 bins of {rec}'s radar is at 191.12 m (maximum range 191.87 m)",
    ),
    (
        "[detection]\nmin_range_m = 191.5\n",  # below the maximum range, beyond the last bin
        "detection: min_range_m = 191.5 is invalid",
        "no range bin is left to detect in",
    ),
    (
        "[detection]\nmin_range_m = inf\n",
        "detection: min_range_m = inf is invalid",
        "no range bin is left to detect in",
    ),
    (
        "azimuth_min_deg = 70\nazimuth_max_deg = 89\n",
        "azimuth_min_deg = 70.0 is invalid",
        "starts at or beyond +60 deg, outside the field of view of {rec}'s radar (+-60 deg)",
    ),
    (
        "azimuth_min_deg = -89\nazimuth_max_deg = -60\n",
        "azimuth_max_deg = -60.0 is invalid",
        "ends at or below -60 deg, outside the field of view of {rec}'s radar (+-60 deg)",
    ),
]


def _one_error_line(r: Result) -> str:
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


@pytest.mark.parametrize(("body", "key_value", "limit"), RADAR_CASES)
def test_a_value_the_recordings_radar_rules_out_names_the_toml_file(
    scenes: dict[str, Path], tmp_path: Path, body: str, key_value: str, limit: str
) -> None:
    """The TOML file, key and value first, then the radar's limit and whose radar it is."""
    rec = scenes["side-by-side"]
    toml = tmp_path / "t.toml"
    toml.write_text('preset = "proposed"\n' + body)
    out = tmp_path / "out.h5"
    r = CliRunner().invoke(main, ["process", str(rec), "-o", str(out), "--pipeline", str(toml)])
    line = _one_error_line(r)
    assert line.startswith(f"radarcli: error: {toml}: {key_value}: "), line
    assert limit.format(rec=rec) in line
    assert not out.exists()


@pytest.mark.parametrize(("body", "key_value", "limit"), RADAR_CASES[::3])
def test_compare_refuses_it_in_the_same_words(
    scenes: dict[str, Path], tmp_path: Path, body: str, key_value: str, limit: str
) -> None:
    rec = scenes["side-by-side"]
    toml = tmp_path / "t.toml"
    toml.write_text(body)
    r = CliRunner().invoke(
        main, ["compare", str(rec), "--pipeline", "proposed", "--pipeline", str(toml)]
    )
    line = _one_error_line(r)
    assert line.startswith(f"radarcli: error: {toml}: {key_value}: "), line
    assert limit.format(rec=rec) in line
    assert r.stdout == ""


@pytest.mark.parametrize(
    "body",
    [
        "azimuth_min_deg = 50\nazimuth_max_deg = 89\n",  # partly outside the field of view
        "azimuth_min_deg = -90\nazimuth_max_deg = 90\n",  # the whole half-plane
        "azimuth_max_deg = -59\n",  # a degree inside the field of view's edge
        "[detection]\nmin_range_m = 191.0\n",  # the last range bin is still tested
        "[detection]\ntraining_cells = 127\n",  # the widest CFAR window that fits
    ],
)
def test_a_grid_or_range_the_radar_only_partly_covers_is_accepted(
    scenes: dict[str, Path], tmp_path: Path, body: str
) -> None:
    toml = tmp_path / "ok.toml"
    toml.write_text(body)
    out = tmp_path / "out.h5"
    r = CliRunner().invoke(
        main,
        [
            "process",
            str(scenes["side-by-side"]),
            "-o",
            str(out),
            "--pipeline",
            str(toml),
            "--no-image",
        ],
    )
    assert r.exit_code == 0, r.output
    assert out.exists()
