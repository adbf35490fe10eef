"""`radarcli foxglove-layout`: the layout as JSON on stdout or in a file, atomically."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from radarcli.cli import main
from radarcli.foxglove_layout import layout


def test_prints_the_layout() -> None:
    r = CliRunner().invoke(main, ["foxglove-layout"])
    assert r.exit_code == 0, r.output
    got = json.loads(r.stdout)
    assert got == layout()
    # every panel the layout tree names is configured
    tree = got["layout"]
    names = {tree["second"], tree["first"]["first"], tree["first"]["second"]}
    assert names == set(got["configById"])


def test_writes_a_file_and_needs_force_to_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "radarcli.json"
    r = CliRunner().invoke(main, ["foxglove-layout", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text()) == layout()
    out.write_text("mine")
    r = CliRunner().invoke(main, ["foxglove-layout", "-o", str(out)])
    assert r.exit_code == 2 and "exists" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert out.read_text() == "mine"
    r = CliRunner().invoke(main, ["foxglove-layout", "-o", str(out), "--force"])
    assert r.exit_code == 0 and json.loads(out.read_text()) == layout()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["radarcli.json"]
