"""``sample_data/side-by-side.mcap`` is what its documented command makes, byte for byte.

sample_data/README.md says rerunning the command gives the identical file; when the
simulator or the recording format changes on purpose, remake it with that command.
"""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from radarcli.cli import main

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "side-by-side.mcap"


def test_sample_recording_is_what_its_command_makes(tmp_path: Path) -> None:
    out = tmp_path / "side-by-side.mcap"
    args = ["simulate", "side-by-side", "-o", str(out), "--cycles", "40", "--seed", "0"]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    assert out.read_bytes() == SAMPLE.read_bytes(), (
        "remake it: radarcli simulate side-by-side -o sample_data/side-by-side.mcap "
        "--cycles 40 --seed 0 --force"
    )
