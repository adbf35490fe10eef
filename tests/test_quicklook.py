"""``radarcli plot``: the quick look of a process output, its panels, formats and errors."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from radarcli.cli import main
from radarcli.quicklook import QuickLook, _view, draw, load
from tests._process_outputs import OUTPUT_CYCLES

pytest.importorskip("matplotlib")


def _run(*args: str):
    return CliRunner().invoke(main, ["plot", *args])


@pytest.mark.parametrize("fmt", ["h5", "mcap"])
def test_what_the_quick_look_shows(sbs_outputs, fmt):
    look = load(sbs_outputs[fmt], 15)
    assert look.image is not None and look.image.cycle == 15
    r, _ = np.unravel_index(np.nanargmax(look.image.image_db), look.image.image_db.shape)
    assert abs(look.image.range_m[r] - 50.0) < 1.0  # the cars' range
    assert look.targets["x"].size > 2 * (OUTPUT_CYCLES - 5)
    assert look.truth is not None and set(look.truth["cycle"].tolist()) == set(range(20))
    fig = draw(look, "sbs")
    image_ax, targets_ax, truth_ax = fig.axes[:3]
    assert image_ax.xaxis_inverted() and not image_ax.yaxis_inverted()  # left left, range up
    assert targets_ax.xaxis_inverted() and truth_ax.xaxis_inverted()
    assert image_ax.get_ylabel() == "range (m)"
    labels = [ax.get_ylabel() for ax in fig.axes[3:]]  # the colour bars
    assert labels == ["dB re 1", "time since the first cycle (s)"]
    assert "cycle 15 (t = 0.75 s)" in fig.get_suptitle()


@pytest.mark.parametrize(
    ("suffix", "head"), [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")]
)
def test_formats(sbs_outputs, tmp_path, suffix, head):
    out = tmp_path / f"look.{suffix}"
    res = _run(str(sbs_outputs["h5"]), "-o", str(out))
    assert res.exit_code == 0, res.output
    assert res.stderr == f"wrote {out}\n"
    assert out.read_bytes().startswith(head)


def test_without_image_two_panels(sbs_outputs, tmp_path):
    from radarcli.pipeline_config import preset
    from radarcli.process import process_recording

    noimg = tmp_path / "noimg.h5"
    process_recording(sbs_outputs["recording"], noimg, preset("bf"), image=False)
    look = load(noimg, None)
    assert look.image is None
    fig = draw(look, "noimg")
    assert len(fig.axes) == 3  # targets, truth, one colour bar
    assert "no radar image" in fig.get_suptitle()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-o", "{tmp}/f.jpg"], "figure extension '.jpg' is not .png, .svg or .pdf"),
        (["-o", "{tmp}/f.png", "--cycle", "40"], "--cycle 40: no such cycle (cycles 0..19)"),
        (["-o", "{tmp}/exists.png"], "exists"),
    ],
)
def test_errors_are_one_line_exit_2(sbs_outputs, tmp_path, args, message):
    (tmp_path / "exists.png").write_bytes(b"keep")
    res = _run(str(sbs_outputs["h5"]), *[a.format(tmp=tmp_path) for a in args])
    assert res.exit_code == 2 and message in res.stderr
    assert res.stderr.count("\n") == 1
    assert (tmp_path / "exists.png").read_bytes() == b"keep"
    assert not (tmp_path / "f.png").exists()


def test_an_existing_figure_is_refused_before_the_output_is_read(
    sbs_outputs, tmp_path, monkeypatch
):
    import radarcli.quicklook as quicklook

    def never(*_args):
        raise AssertionError("the output was read before the figure was checked")

    monkeypatch.setattr(quicklook, "load", never)
    (tmp_path / "exists.png").write_bytes(b"keep")
    res = _run(str(sbs_outputs["h5"]), "-o", str(tmp_path / "exists.png"))
    assert res.exit_code == 2 and "exists" in res.stderr and res.stderr.count("\n") == 1


def test_the_birds_eye_view_is_not_shrunk_by_a_stray_target():
    rng = np.random.default_rng(0)
    x = np.r_[50.0 + rng.normal(0, 1, 200), 130.0]  # a car at 50 m, and one post far off
    y = np.r_[-3.5 + rng.normal(0, 0.2, 200), 120.0]
    cols = {"x": x, "y": y, "time": np.zeros(201), "cycle": np.zeros(201, np.int64)}
    (left, right), (near, far) = _view(QuickLook(None, cols, None))
    assert left < 5.0 and right > -10.0 and far < 60.0 and near > 35.0
    truth = {"x": np.array([40.0, 60.0]), "y": np.array([0.0, -3.5])}
    (left, right), (near, far) = _view(QuickLook(None, cols, truth))
    assert (left, right, near, far) == (6.0, -9.5, 25.0, 75.0)  # the truth +-6 m, +-15 m
