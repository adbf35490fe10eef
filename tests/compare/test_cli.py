import json
import re
import sys
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from radarcli.cli import main

DOC = Path(__file__).parents[2] / "docs" / "compare-json.md"


def _run(*args: str) -> Any:
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def _keys(obj: Any, out: set[str]) -> set[str]:
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.add(k)
            if k != "config" or "trials" in v:  # the pipeline config is documented elsewhere
                _keys(v, out)
    elif isinstance(obj, list):
        for v in obj:
            _keys(v, out)
    return out


def _documented() -> set[str]:
    return set(re.findall(r"`([a-z_]+)`", DOC.read_text(encoding="utf-8")))


def test_table_marks_the_better_value(side_by_side: Path) -> None:
    r = _run("compare", str(side_by_side), "--pipeline", "conventional", "--pipeline", "proposed")
    assert r.exit_code == 0, r.output
    row = next(line for line in r.output.splitlines() if line.startswith("pairs at same range"))
    conv, prop = row.split()[-2:]
    assert prop.endswith("*") and not conv.endswith("*")
    assert "vehicle2" in r.output and "agreement" in r.output
    assert "radial velocity RMSE (m/s)" in r.output
    assert "radial velocity RMSE vehicle1 (m/s)" in r.output
    assert "duplicates" in r.output


def test_json_is_documented_and_versioned(side_by_side: Path) -> None:
    r = _run("compare", str(side_by_side), "--json")
    assert r.exit_code == 0
    obj = json.loads(r.output)
    assert obj["schema_version"] == 1 and obj["kind"] == "recording"
    assert [p["name"] for p in obj["pipelines"]] == ["conventional", "proposed"]
    assert obj["pipelines"][1]["config"]["alpha"] == 0.9
    assert set(obj["pipelines"][0]["truth"]) == {
        "detection_rate",
        "azimuth_bias_deg",
        "azimuth_rmse_deg",
        "common_object_cycles",
        "azimuth_rmse_common_deg",
        "range_rmse_m",
        "false_targets_per_cycle",
        "pair_cycles",
        "pair_resolution_rate",
        "duplicate_targets_per_cycle",
        "radial_velocity_rmse_mps",
        "objects",
    }
    for p in obj["pipelines"]:
        t = p["truth"]
        assert 0.0 <= t["duplicate_targets_per_cycle"] <= t["false_targets_per_cycle"]
        v = t["radial_velocity_rmse_mps"]
        assert v is None or (isinstance(v, float) and v >= 0.0)  # null: no velocity estimated
        for o in t["objects"]:
            assert {"duplicate_targets_per_cycle", "radial_velocity_rmse_mps"} <= set(o)
            assert o["duplicate_targets_per_cycle"] >= 0.0
    missing = _keys(obj, set()) - _documented()
    assert not missing, f"keys not documented in {DOC.name}: {sorted(missing)}"
    # stable: the same input gives the same numbers (timing aside)
    again = json.loads(_run("compare", str(side_by_side), "--json").output)
    for p in (obj, again):
        for q in p["pipelines"]:
            q.pop("seconds_per_cycle")
    assert obj == again


def test_json_without_truth_has_null_truth_and_agreement(no_truth: Path) -> None:
    obj = json.loads(_run("compare", str(no_truth), "--json").output)
    assert obj["ground_truth"] is False
    assert all(p["truth"] is None for p in obj["pipelines"])
    assert obj["agreement"][0]["a"] == "conventional" and obj["agreement"][0]["matched"] > 0


@pytest.mark.parametrize("study", ["snapshots", "snr"])
def test_study_json_is_documented(study: str) -> None:
    r = _run(
        "compare", "--study", study, "--trials", "20", "--cycles", "5", "--method", "esprit",
        "--json",
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    obj = json.loads(r.output)
    assert obj["schema_version"] == 1 and obj["study"] == study and obj["config"]["trials"] == 20
    assert obj["config"]["method"] == "esprit"
    missing = _keys(obj, set()) - _documented()
    assert not missing, sorted(missing)


def test_study_table_options() -> None:
    r = _run(
        "compare", "--study", "snapshots", "--trials", "50", "--snapshots", "3,15",
        "--alpha", "0.9", "-K", "6", "--angles", "0,3", "--seed", "4",
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "K=6" in r.output and "0, 3 deg" in r.output and "alpha=0.9" in r.output


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_plot_writes_readable_pngs(side_by_side: Path, tmp_path: Path) -> None:
    out = tmp_path / "figs"
    r = _run("compare", str(side_by_side), "--plot", str(out), "--plot-cycle", "11")
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "side-by-side_fig8.png",
        "side-by-side_image.png",
        "side-by-side_spectra.png",
        "side-by-side_tracks.png",
    ]
    assert sorted(r.stderr.splitlines()[-4:]) == [f"wrote {out / n}" for n in names]
    assert _png_size(out / "side-by-side_spectra.png") == (1350, 630)  # 9 x 4.2 in at 150 dpi
    w, h = _png_size(out / "side-by-side_image.png")
    assert (w, h) == (2 * 540 + 120, 690)
    for p in out.iterdir():
        assert 10_000 < p.stat().st_size < 400_000
    again = _run("compare", str(side_by_side), "--plot", str(out))
    assert again.exit_code == 2 and "--force" in again.output
    r = _run("compare", "--study", "snr", "--trials", "10", "--cycles", "3", "--plot", str(out))
    assert r.exit_code == 0 and _png_size(out / "study_snr.png") == (975, 630)
    assert f"wrote {out / 'study_snr.png'}" in r.stderr


@pytest.mark.parametrize("fmt", ["svg", "pdf"])
def test_plot_vector_formats(side_by_side: Path, tmp_path: Path, fmt: str) -> None:
    out = tmp_path / "figs"
    r = _run("compare", str(side_by_side), "--plot", str(out), "--plot-format", fmt)
    assert r.exit_code == 0, r.output
    files = sorted(out.iterdir())
    assert [p.suffix for p in files] == [f".{fmt}"] * 4
    head = {"svg": b"<?xml", "pdf": b"%PDF-"}[fmt]
    assert all(p.read_bytes().startswith(head) for p in files)
    assert sorted(r.stderr.splitlines()[-4:]) == [f"wrote {p}" for p in files]


@pytest.mark.parametrize(
    ("args", "code", "text"),
    [
        (["--pipeline", "fancy"], 2, "unknown pipeline 'fancy'"),
        (["--gate-range-m", "0"], 2, "range_m = 0.0"),
        (["--plot-cycle", "500", "--plot", "{tmp}"], 2, "--plot-cycle = 500"),
    ],
)
def test_bad_input_is_one_line(
    side_by_side: Path, tmp_path: Path, args: list, code: int, text: str
) -> None:
    r = _run("compare", str(side_by_side), *[a.format(tmp=tmp_path) for a in args])
    assert r.exit_code == code
    assert text in r.output and len(r.output.strip().splitlines()) == 1
    assert "Traceback" not in r.output


@pytest.mark.parametrize(
    ("args", "text"),
    [
        # the option as the user typed it, and a bound before any memory is asked for
        (["--study", "snapshots", "-K", "0"], "-K/--channels = 0 is invalid"),
        (["--study", "snr", "--trials", "99999999999999"], "--trials = 99999999999999"),
        (["--study", "snr", "-K", "100000"], "-K/--channels = 100000 is invalid"),
        (["--study", "detection", "--trials", "0"], "--trials = 0 is invalid"),
    ],
)
def test_bad_study_option_is_one_line_naming_it(args: list, text: str) -> None:
    r = _run("compare", *args)
    assert r.exit_code == 2, r.output
    assert text in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "memory" not in r.stderr and r.stdout == ""


def test_bad_pipeline_file_and_unprocessable_recording(side_by_side: Path, tmp_path: Path) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text("alpha = [\n")
    r = _run("compare", str(side_by_side), "--pipeline", str(broken))
    assert r.exit_code == 2 and "malformed TOML" in r.output
    wide = tmp_path / "wide.toml"
    wide.write_text("sources = 9\n")
    r = _run("compare", str(side_by_side), "--pipeline", str(wide))
    assert r.exit_code == 2 and "side-by-side.mcap" in r.output and "sources" in r.output
    r = _run("compare", str(tmp_path / "missing.mcap"))
    assert r.exit_code == 1 and len(r.output.strip().splitlines()) == 1
    r = _run("compare")
    assert r.exit_code == 2 and "--study" in r.output
    r = _run("compare", "--study", "snr", "--alpha", "1.5")
    assert r.exit_code == 2 and "alpha" in r.output
    r = _run("compare", "--study", "detection", "--method", "esprit")
    assert r.exit_code == 2 and "--method" in r.output


def test_plot_without_matplotlib(
    side_by_side: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)  # import raises ImportError
    r = _run("compare", str(side_by_side), "--plot", str(tmp_path / "f"))
    assert r.exit_code == 1
    assert "pip install 'radarcli[plot]'" in r.output and len(r.output.strip().splitlines()) == 1


def _state(folder: Path) -> dict[str, tuple[int, bytes]]:
    """Every file in ``folder``: its mtime (ns) and bytes."""
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(folder.iterdir())}


def test_plot_existing_figure_is_refused_before_the_work(
    side_by_side: Path, tmp_path: Path
) -> None:
    out = tmp_path / "figs"
    assert _run("compare", str(side_by_side), "--plot", str(out)).exit_code == 0
    (out / "side-by-side_spectra.png").unlink()
    before = _state(out)
    r = _run("compare", str(side_by_side), "--plot", str(out))
    assert r.exit_code == 2 and r.stdout == ""  # no table: refused before the comparison ran
    assert r.output.strip() == (
        f"radarcli: error: {out / 'side-by-side_image.png'}: output exists "
        "(use --force to overwrite)"
    )
    assert _state(out) == before  # the absent figure is still absent, the others untouched
    r = _run("compare", str(side_by_side), "--plot", str(out), "--force")
    assert r.exit_code == 0 and len(_state(out)) == 4


def test_study_plot_existing_figure_is_refused_before_the_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from radarcli.compare import studies

    def not_run(*args: Any, **kwargs: Any) -> Any:
        pytest.fail("the study ran although its figure exists")

    monkeypatch.setattr(studies, "snr_study", not_run)
    (tmp_path / "study_snr.png").write_bytes(b"old")
    before = _state(tmp_path)
    r = _run("compare", "--study", "snr", "--trials", "5", "--cycles", "2", "--plot", str(tmp_path))
    assert r.exit_code == 2 and r.stdout == "" and "study_snr.png: output exists" in r.output
    assert _state(tmp_path) == before


def test_plot_figure_appearing_during_the_work_writes_none(
    side_by_side: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from radarcli.compare import run

    out = tmp_path / "figs"
    compare_recording = run.compare_recording

    def racing(*args: Any, **kwargs: Any) -> Any:
        result = compare_recording(*args, **kwargs)
        out.mkdir()
        (out / "side-by-side_fig8.png").write_bytes(b"another run's")  # the last one written
        return result

    monkeypatch.setattr(run, "compare_recording", racing)
    r = _run("compare", str(side_by_side), "--plot", str(out))
    assert r.exit_code == 2 and r.stdout == "" and "side-by-side_fig8.png" in r.output
    assert [p.name for p in out.iterdir()] == ["side-by-side_fig8.png"]
    assert (out / "side-by-side_fig8.png").read_bytes() == b"another run's"


def test_plot_failing_figure_writes_none(
    side_by_side: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from matplotlib.figure import Figure

    savefig, calls = Figure.savefig, []

    def third_fails(self: Any, *args: Any, **kwargs: Any) -> Any:
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("drawing failed")
        return savefig(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", third_fails)
    out = tmp_path / "figs"
    with pytest.raises(RuntimeError, match="drawing failed"):
        _run("compare", str(side_by_side), "--plot", str(out))
    assert not out.exists() or not list(out.iterdir())  # no figure, no temporary
