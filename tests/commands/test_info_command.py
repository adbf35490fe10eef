"""``radarcli info`` through click's CliRunner: text, --json, exit codes, one-line errors."""

from __future__ import annotations

import json
import re
import warnings

import pytest
from click.testing import CliRunner

from radarcli.cli import main
from radarcli.io.recording import TruncatedRecordingWarning
from radarcli.radar import SPEED_OF_LIGHT_MPS


def _run(*args):
    return CliRunner().invoke(main, list(args))


def test_info_text(synthetic_recording):
    result = _run("info", str(synthetic_recording.path))
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "cycles      12" in out
    assert "/radar/adc" in out and "12 messages" in out and "radarcli.AdcCycle" in out
    assert "/ground_truth/targets" in out and "/radar/config" in out
    assert "duration_s  0.55" in out  # 11 cycle periods of 0.05 s
    assert "start       1970-01-01T00:00:00Z (not recorded)" in out  # a hand-made recording
    assert "scenario = synthetic-noise" in out
    assert "range_resolution_m = " in out and "bf_azimuth_resolution_deg = " in out


def test_info_json(synthetic_recording):
    result = _run("info", "--json", str(synthetic_recording.path))
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert {"radar", "derived", "cycles", "channels", "duration_s", "metadata", "truncated"} <= set(
        info
    )
    cfg = synthetic_recording.config
    assert info["kind"] == "recording"
    assert info["radar"] == cfg.to_dict()
    assert info["cycles"] == 12
    assert info["truncated"] is False
    assert info["duration_s"] == pytest.approx(11 * cfg.cycle_period_s)
    assert info["channels"]["/radar/adc"] == {"schema": "radarcli.AdcCycle", "messages": 12}
    assert info["channels"]["/radar/config"]["messages"] == 1
    assert info["channels"]["/ground_truth/targets"]["messages"] == 12
    assert info["metadata"]["seed"] == "0" and info["metadata"]["radarcli_version"]
    d = info["derived"]
    # S = 32 samples at 10 MHz over a 200 MHz / 25.6 us ramp sweep 25 MHz: c / (2 * 25 MHz) = 6 m
    assert d["range_resolution_m"] == pytest.approx(SPEED_OF_LIGHT_MPS / (2 * 25e6))
    assert d["max_range_m"] == pytest.approx(32 * d["range_resolution_m"])
    assert d["max_velocity_mps"] == pytest.approx(SPEED_OF_LIGHT_MPS / 76.5e9 / (4 * 40e-6))
    assert d["velocity_resolution_mps"] == pytest.approx(d["max_velocity_mps"] * 2 / 3)
    assert d["bf_azimuth_resolution_deg"] == pytest.approx(30.0)  # asin(1 / (4 * 0.5))


def test_info_truncated_warns_and_reports(synthetic_recording, tmp_path):
    data = synthetic_recording.path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) - 40])
    with warnings.catch_warnings():  # cli.main routes warnings to stderr; restore afterwards
        warnings.simplefilter("default", TruncatedRecordingWarning)
        result = _run("info", "--json", str(cut))
    assert result.exit_code == 0, result.output
    assert result.stderr == (
        f"radarcli: warning: {cut}: recording is truncated (no summary section): "
        "recovered 12 complete cycles\n"
    )
    info = json.loads(result.stdout)
    assert info["truncated"] is True and info["cycles"] == 12


def test_info_not_mcap_is_one_line_error(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("not a recording\n")
    result = _run("info", str(path))
    assert result.exit_code == 1
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("radarcli: error: ") and "notes.txt: not an MCAP file" in lines[0]
    assert "Traceback" not in result.output


def test_info_missing_file_is_a_recording_error(tmp_path):
    """Exit 1, as `process` and `compare` for a missing input (issue 12)."""
    result = _run("info", str(tmp_path / "nope.mcap"))
    assert result.exit_code == 1
    assert result.stderr.strip() == f"radarcli: error: {tmp_path / 'nope.mcap'}: no such file"


def test_info_empty_file(tmp_path):
    (tmp_path / "e.mcap").write_bytes(b"")
    result = _run("info", str(tmp_path / "e.mcap"))
    assert result.exit_code == 1
    assert "e.mcap: empty file (0 bytes)" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_info_help_mentions_units():
    result = _run("info", "--help")
    assert result.exit_code == 0
    assert "--json" in result.stdout and "(m/s)" in result.stdout and "(deg)" in result.stdout


def test_info_recovers_a_first_chunk_cut_short(make_recording, tmp_path):
    """Cut inside the only (1 MiB) chunk: its complete messages are summarised."""
    from radarcli.radar import RadarConfig

    big = RadarConfig(samples_per_chirp=256, num_channels=8, chirps_per_cycle=3, adc_bits=12)
    rec = make_recording(config=big, cycles=20)
    data = rec.path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.8)])
    with warnings.catch_warnings():
        warnings.simplefilter("default", TruncatedRecordingWarning)
        result = _run("info", "--json", str(cut))
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert info["truncated"] is True and info["radar"] == big.to_dict()
    assert 0 < info["cycles"] < 20
    assert result.stderr == (
        f"radarcli: warning: {cut}: recording is truncated (no summary section): "
        f"recovered {info['cycles']} complete cycles\n"
    )


@pytest.fixture
def process_output(synthetic_recording, tmp_path):
    out = tmp_path / "out.mcap"
    result = _run("process", str(synthetic_recording.path), "-o", str(out), "--alpha", "0.5")
    assert result.exit_code == 0, result.output
    return out


def test_info_process_output_json(process_output, synthetic_recording):
    result = _run("info", "--json", str(process_output))
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert info["kind"] == "process-output"
    assert info["source"] == synthetic_recording.path.name
    assert info["pipeline"]["name"] == "proposed"
    assert info["pipeline"]["method"] == "music"
    assert info["pipeline"]["alpha"] == 0.5
    assert info["radar"] == synthetic_recording.config.to_dict()
    assert info["cycles"] == 12 and info["truncated"] is False
    assert info["duration_s"] == pytest.approx(11 * synthetic_recording.config.cycle_period_s)
    channels = info["channels"]
    assert channels["/radar/pipeline"] == {"schema": "radarcli.Pipeline", "messages": 1}
    assert channels["/radar/targets"] == {"schema": "radarcli.TargetList", "messages": 12}
    assert channels["/radar/image"]["messages"] == 12
    assert channels["/ground_truth/targets"]["messages"] == 12
    image = info["image"]
    assert image["topic"] == "/radar/image" and image["units"] == "dB"
    assert image["range_bins"] > 0 and image["azimuth_bins"] > 0
    assert info["metadata"]["kind"] == "process"


def test_info_process_output_text(process_output, synthetic_recording):
    result = _run("info", str(process_output))
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert out.startswith(f"process output  {process_output} (")
    assert f"source      {synthetic_recording.path.name}" in out
    assert "pipeline    proposed (method music, alpha 0.5" in out
    assert "cycles      12" in out and "duration_s  0.55" in out
    assert "/radar/targets" in out and "12 messages" in out
    assert "not a radarcli recording" not in result.output


def test_process_refuses_a_process_output(process_output, tmp_path):
    result = _run("process", str(process_output), "-o", str(tmp_path / "again.h5"))
    assert result.exit_code == 1
    assert f"{process_output}: is a radarcli process output, not a recording" in result.stderr


@pytest.mark.parametrize("image", [True, False])
def test_info_hdf5_process_output(synthetic_recording, tmp_path, image):
    out = tmp_path / "out.h5"
    args = ["process", str(synthetic_recording.path), "-o", str(out), "--alpha", "0.5"]
    result = _run(*args, *([] if image else ["--no-image"]))
    assert result.exit_code == 0, result.output
    import h5py

    with h5py.File(out) as f:
        n_targets = f["targets/cycle"].shape[0]
        n_bins, n_az = f["range"].shape[0], f["azimuth"].shape[0]
    result = _run("info", "--json", str(out))
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert info["kind"] == "process-output" and info["format"] == "hdf5"
    assert info["source"] == synthetic_recording.path.name
    assert info["pipeline"]["name"] == "proposed" and info["pipeline"]["alpha"] == 0.5
    assert info["radar"] == synthetic_recording.config.to_dict()
    assert info["cycles"] == 12 and info["targets"] == n_targets
    assert info["duration_s"] == pytest.approx(11 * synthetic_recording.config.cycle_period_s)
    var = info["variables"]
    assert var["targets/azimuth"] == {
        "dims": ["target"],
        "shape": [n_targets],
        "dtype": "float64",
        "units": "degree",
    }
    assert var["time"]["dims"] == ["time"]
    assert var["time"]["units"] == "seconds since 1970-01-01T00:00:00Z"
    assert var["targets/radial_velocity"] == {
        "dims": ["target"],
        "shape": [n_targets],
        "dtype": "float64",
        "units": "m/s",
    }
    assert var["targets/cluster_size"]["dtype"] == "int64"
    assert var["targets/cluster_size"]["units"] == "1"
    if image:
        assert var["image"]["dims"] == ["time", "range", "azimuth"]
        assert var["image"]["shape"] == [12, n_bins, n_az]
        assert var["image"]["units"] == "0.1 lg(re 1)"  # dB re 1: MUSIC's pseudo-spectrum
        assert info["image"]["range_bins"] == n_bins and info["image"]["azimuth_bins"] == n_az
    else:
        assert "image" not in var and info["image"] is None
    text = _run("info", str(out)).stdout
    assert text.startswith(f"process output  {out} (") and "HDF5)" in text.splitlines()[0]
    assert f"targets     {n_targets}" in text and "cycles      12" in text
    assert re.search(rf"targets/radial_velocity +float64 \(target={n_targets}\) m/s$", text, re.M)
    assert re.search(rf"targets/cluster_size +int64 \(target={n_targets}\) 1$", text, re.M)
    assert "pipeline    proposed (method music, alpha 0.5" in text


def test_info_hdf5_that_is_not_a_process_output(tmp_path):
    import h5py

    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as f:
        f["x"] = [1, 2, 3]
    result = _run("info", str(plain))
    assert result.exit_code == 1
    assert result.stderr == (
        f"radarcli: error: {plain}: attribute 'pipeline_config' is missing; "
        "not a radarcli process output\n"
    )
    broken = tmp_path / "broken.h5"
    broken.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 64)
    result = _run("info", str(broken))
    assert result.exit_code == 1 and result.stderr.count("\n") == 1
    assert result.stderr.startswith(f"radarcli: error: {broken}: not a readable HDF5 file (")


def test_info_shows_the_field_of_view(make_recording):
    from radarcli.radar import RadarConfig

    cfg = RadarConfig(
        samples_per_chirp=32,
        num_channels=4,
        chirps_per_cycle=3,
        adc_bits=12,
        field_of_view_deg=60.0,
    )
    rec = make_recording("ti.mcap", config=cfg)
    result = _run("info", str(rec.path))
    assert result.exit_code == 0, result.output
    assert "azimuth     +-60 deg (field_of_view_deg)" in result.stdout
    assert "  field_of_view_deg = 60" in result.stdout
    info = json.loads(_run("info", "--json", str(rec.path)).stdout)
    assert info["radar"]["field_of_view_deg"] == 60.0
    assert info["derived"]["azimuth_limit_deg"] == 60.0


def test_info_without_field_of_view_shows_the_unambiguous_region(synthetic_recording):
    result = _run("info", str(synthetic_recording.path))
    assert result.exit_code == 0, result.output
    assert "azimuth     +-90 deg (unambiguous region; field_of_view_deg not set)" in result.stdout
    assert "  field_of_view_deg = None" in result.stdout
    info = json.loads(_run("info", "--json", str(synthetic_recording.path)).stdout)
    assert info["radar"]["field_of_view_deg"] is None
    assert info["derived"]["azimuth_limit_deg"] == 90.0  # d = lambda/2
