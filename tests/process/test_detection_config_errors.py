"""A detection or tracking section that cannot work: one line naming file, key and value, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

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
            "detection.training_cells = 200 (guard_cells = 2, every 2 bins for the 'hann' "
            "window) reaches +-401 bins, beyond a profile of 256 range bins",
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
            "empty grid in the radar's field of view of +-60 deg",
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
    # the file is named: the TOML for what it sets, or the pipeline (its stem) and the
    # recording for a value that only fails against this radar
    assert "bad.toml" in lines[0] or "pipeline 'bad'" in lines[0]
    assert not out.exists()
