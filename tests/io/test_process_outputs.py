"""The lazy readers of process outputs: HDF5 and MCAP give the same targets, truth and image."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from radarcli.errors import RecordingError, UsageError
from radarcli.io import hdf5_outputs
from radarcli.io import process_outputs as po
from radarcli.io.recording import TruncatedRecordingWarning, open_recording
from tests._process_outputs import OUTPUT_CYCLES, TRACKS, write_mcap_tracks

ALL = po.CycleSelection()


def test_targets_are_the_same_in_both_formats_and_at_the_cars(sbs_outputs):
    a = po.concat(po.read_targets(sbs_outputs["h5"], ALL))
    b = po.concat(po.read_targets(sbs_outputs["mcap"], ALL))
    assert set(a) == {*po.TARGET_COLUMNS, "track_id"} == set(b)
    for name in a:  # times to the microsecond (float64 log times since 1970, 0.24 us apart)
        atol = 1e-6 if name == "time" else 1e-9
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=atol, err_msg=name)
    last = a["cycle"] == OUTPUT_CYCLES - 1
    assert last.sum() == 2  # the two cars side by side, 50 m ahead at 0 and -4 deg
    np.testing.assert_allclose(a["range"][last], 50.0, atol=0.4)
    np.testing.assert_allclose(np.sort(a["azimuth"][last]), [-4.0, 0.0], atol=0.3)
    np.testing.assert_allclose(a["time"][last], 0.05 * (OUTPUT_CYCLES - 1), atol=1e-6)


def test_selection_by_cycle_and_time(sbs_outputs):
    for fmt in ("h5", "mcap"):
        one = po.concat(po.read_targets(sbs_outputs[fmt], po.CycleSelection(cycle=7)))
        assert set(one["cycle"].tolist()) == {7}
        sel = po.CycleSelection.parse(None, "0.5:0.6")  # cycles 10, 11, 12 at 0.05 s
        span = po.concat(po.read_targets(sbs_outputs[fmt], sel))
        assert set(span["cycle"].tolist()) == {10, 11, 12}
        open_end = po.concat(po.read_targets(sbs_outputs[fmt], po.CycleSelection.parse(None, ":0")))
        assert set(open_end["cycle"].tolist()) == {0}


@pytest.mark.parametrize(
    ("cycle", "text", "message"),
    [
        (None, "1", "expected A:B"),
        (None, "a:2", "expected A:B"),
        (None, "3:1", "needs finite A <= B"),
        (2, "0:1", "exclude each other"),
        (-1, None, "must be >= 0"),
    ],
)
def test_bad_selection_is_a_usage_error(cycle, text, message):
    with pytest.raises(UsageError, match=message):
        po.CycleSelection.parse(cycle, text)


def test_truth_of_both_formats_is_the_recordings(sbs_outputs):
    with open_recording(sbs_outputs["recording"]) as rec:
        objs = [(c.index, o) for c in rec.cycles() for o in c.truth or ()]
    for fmt in ("h5", "mcap"):
        assert po.has_truth(sbs_outputs[fmt])
        t = po.concat(po.read_truth(sbs_outputs[fmt], ALL))
        assert t["cycle"].tolist() == [i for i, _ in objs]
        assert t["object_id"].tolist() == [o.object_id for _, o in objs]
        np.testing.assert_array_equal(t["range"], [o.range_m for _, o in objs])
        np.testing.assert_array_equal(t["azimuth"], [o.azimuth_deg for _, o in objs])
        np.testing.assert_array_equal(t["y"], [o.y_m for _, o in objs])


def test_image_is_the_same_in_both_formats(sbs_outputs):
    a = po.read_image(sbs_outputs["h5"], 12)
    b = po.read_image(sbs_outputs["mcap"], 12)  # colour levels of 50/255 dB, 0..50 dB
    assert a.cycle == b.cycle == 12 and a.time_s == pytest.approx(b.time_s, abs=1e-6) == 0.6
    np.testing.assert_array_equal(a.range_m, b.range_m)
    np.testing.assert_array_equal(a.azimuth_deg, b.azimuth_deg)
    assert np.all(np.diff(a.azimuth_deg) > 0) and np.all(np.diff(a.range_m) > 0)
    # NaN where MUSIC found no wave: in the HDF5 directly, in the MCAP as colour level 0
    empty = np.isnan(a.image_db)
    assert 0.5 < empty.mean() < 1.0
    assert np.isnan(b.image_db[empty]).all()
    both = ~empty & np.isfinite(b.image_db) & (a.image_db < 50.0)
    assert both.sum() > 1000
    # within half a colour level, plus the HDF5's 12 mantissa bits
    np.testing.assert_allclose(b.image_db[both], a.image_db[both], atol=25 / 255 + 0.01)
    r, az = np.unravel_index(np.nanargmax(a.image_db), a.image_db.shape)
    assert abs(a.range_m[r] - 50.0) < 1.0
    assert min(abs(a.azimuth_deg[az]), abs(a.azimuth_deg[az] + 4.0)) < 1.0
    last = po.read_image(sbs_outputs["mcap"], None)
    assert last.cycle == OUTPUT_CYCLES - 1


def test_png_filters(tmp_path):
    from radarcli.io.foxglove_image import indexed_png
    from radarcli.io.mcap_outputs import png_levels

    levels = np.random.default_rng(1).integers(0, 256, size=(5, 7), dtype=np.uint8)
    np.testing.assert_array_equal(png_levels(indexed_png(levels), source="x"), levels)
    with pytest.raises(RecordingError, match="x: image data is not a PNG"):
        png_levels(b"GIF89a", source="x")


def test_image_of_a_missing_cycle_names_the_span(sbs_outputs):
    with pytest.raises(UsageError, match=r"--cycle 99: no such cycle \(cycles 0\.\.19\)"):
        po.read_image(sbs_outputs["h5"], 99)
    with pytest.raises(UsageError, match="--cycle 99: no such cycle"):
        po.read_image(sbs_outputs["mcap"], 99)


def test_a_recording_is_not_a_process_output(sbs_outputs, tmp_path):
    with pytest.raises(RecordingError, match="not a radarcli process output"):
        list(po.read_targets(sbs_outputs["recording"], ALL))
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(RecordingError, match="not an HDF5 or MCAP file"):
        po.read_targets(text, ALL)


def test_tracks_of_a_real_hdf5_output(sbs_outputs):
    assert po.has_tracks(sbs_outputs["h5"])
    t = po.concat(po.read_tracks(sbs_outputs["h5"], po.CycleSelection(cycle=OUTPUT_CYCLES - 1)))
    confirmed = t["status"] == 1
    assert confirmed.sum() == 2  # the two cars, 50 m ahead at 0 and -4 deg
    np.testing.assert_allclose(t["range"][confirmed], 50.0, atol=1.0)
    np.testing.assert_allclose(np.sort(t["azimuth"][confirmed]), [-4.0, 0.0], atol=0.5)
    # each confirmed track's target (target_index, a row of /targets) carries its track_id
    targets = po.concat(po.read_targets(sbs_outputs["h5"], ALL))
    rows = t["target_index"][confirmed]
    np.testing.assert_array_equal(targets["track_id"][rows], t["track_id"][confirmed])
    np.testing.assert_allclose(t["time"], 0.05 * (OUTPUT_CYCLES - 1), atol=1e-6)


@pytest.mark.parametrize("style", ["schema", "arrays"])
def test_tracks_of_an_mcap_file_in_the_issue_14_layout(tmp_path, style):
    mc = tmp_path / "tracked.mcap"
    write_mcap_tracks(mc, style)
    assert po.has_tracks(mc)
    t = po.concat(po.read_tracks(mc, ALL))
    assert t["track_id"].tolist() == TRACKS["track_id"]
    assert t["status"].tolist() == TRACKS["status"]
    np.testing.assert_allclose(t["range"], TRACKS["range"])
    np.testing.assert_allclose(t["time"], [0, 0, 0.05])
    five = po.concat(po.read_tracks(mc, po.CycleSelection(cycle=5)))
    assert five["track_id"].tolist() == [0] and five["status"].tolist() == [2]


def test_tracks_of_mcap_and_hdf5_outputs_are_the_same(sbs_outputs):
    a = po.concat(po.read_tracks(sbs_outputs["h5"], ALL))
    b = po.concat(po.read_tracks(sbs_outputs["mcap"], ALL))
    assert a["track_id"].size > 2 * (OUTPUT_CYCLES - 5)
    for name in ("cycle", "track_id", "status", "target_index"):
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    for name in ("x", "y", "vx", "vy", "range", "azimuth", "radial_velocity"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-9, err_msg=name)


def test_no_tracks_is_a_usage_error(sbs_outputs):
    assert not po.has_tracks(sbs_outputs["untracked.h5"])  # tracker = "none": an empty group
    with pytest.raises(UsageError, match="has no tracks"):
        po.read_tracks(sbs_outputs["untracked.h5"], ALL)


def test_group_times_in_log_seconds_beside_a_cf_root_time(tmp_path):
    # a real capture's output: root time CF since its first cycle, a group in plain log time
    start = 1_765_900_000.25
    with h5py.File(tmp_path / "f.h5", "w") as f:
        f.create_dataset("time", data=[0.0, 0.05])
        f["time"].attrs["units"] = "seconds since 2025-12-16T15:46:40.250000Z"
        g = f.create_group("tracks")
        g.create_dataset("time", data=[start + 0.05])
        g["time"].attrs["units"] = "s"
        h = f.create_group("later")
        h.create_dataset("time", data=[0.05])
        h["time"].attrs["units"] = "seconds since 2025-12-16T15:46:40.200000Z"
        assert hdf5_outputs.time_origin_s(f) == 0.0
        assert g["time"][0] - hdf5_outputs.time_origin_s(f, g["time"]) == pytest.approx(
            0.05, abs=1e-6
        )
        assert h["time"][0] - hdf5_outputs.time_origin_s(f, h["time"]) == pytest.approx(
            0.0, abs=1e-6
        )  # float64 epoch: 0.24 us ulp


def test_a_truncated_mcap_output_is_read_to_its_last_complete_message(sbs_outputs, tmp_path):
    data = sbs_outputs["mcap"].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.warns(TruncatedRecordingWarning, match="process output is truncated"):
        got = po.concat(po.read_targets(cut, ALL))
    whole = po.concat(po.read_targets(sbs_outputs["mcap"], ALL))
    n = got["cycle"].size
    assert 0 < n < whole["cycle"].size
    np.testing.assert_array_equal(got["range"], whole["range"][:n])


def test_another_hdf5_file_is_refused(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(RecordingError, match="'pipeline_config' is missing; not a radarcli"):
        list(po.read_targets(other, ALL))
