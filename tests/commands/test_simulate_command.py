"""`radarcli simulate` through click's CliRunner: output, listing, exit codes, error text."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from radarcli.cli import main
from radarcli.io.recording import open_recording
from radarcli.radar import GratingLobeWarning


def run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.stdout, res.stderr


def test_list_shows_each_builtin_on_one_line() -> None:
    code, out, _ = run("simulate", "--list")
    assert code == 0
    lines = out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == ["highway", "overtake", "side-by-side", "two-sources"]
    assert all(len(ln.split()) > 3 for ln in lines)


def test_help_names_units_and_defaults() -> None:
    code, out, _ = run("simulate", "--help")
    assert code == 0
    for text in ("--cycles", "--seed", "--force", "--list", "azimuth deg", "default"):
        assert text in out


def test_simulate_writes_recording_and_same_seed_same_bytes(tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    code, out, err = run("simulate", "two-sources", "-o", str(a), "--cycles", "3", "--seed", "7")
    assert code == 0, err
    assert f"wrote {a}" in out and "3 cycles" in out and "seed 7" in out
    assert run("simulate", "two-sources", "-o", str(b), "--cycles", "3", "--seed", "7")[0] == 0
    with open_recording(a) as ra, open_recording(b) as rb:
        assert ra.num_cycles == 3 and ra.metadata["seed"] == "7"
        for ca, cb in zip(ra.cycles(), rb.cycles(), strict=True):
            assert ca.adc.tobytes() == cb.adc.tobytes()
            assert ca.truth == cb.truth
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_existing_output_needs_force(tmp_path: Path) -> None:
    out = tmp_path / "x.mcap"
    out.write_bytes(b"keep me")
    code, _, err = run("simulate", "side-by-side", "-o", str(out), "--cycles", "1")
    assert code == 2
    assert err.strip() == f"radarcli: error: {out}: output exists (use --force to overwrite)"
    assert out.read_bytes() == b"keep me"
    code, _, err = run("simulate", "side-by-side", "-o", str(out), "--cycles", "2", "--force")
    assert code == 0, err
    with open_recording(out) as rec:
        assert rec.num_cycles == 2


def test_unknown_scenario_exit_2_one_line(tmp_path: Path) -> None:
    code, _, err = run("simulate", "nope", "-o", str(tmp_path / "n.mcap"))
    assert code == 2
    assert err.count("\n") == 1 and "unknown scenario 'nope'" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_malformed_toml_names_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "b"\n[[point]]\nid = "p"\nrange_m = 10.0\nazimuth_deg = "left"\n')
    code, _, err = run("simulate", str(bad), "-o", str(tmp_path / "b.mcap"))
    assert code == 2
    assert err.strip() == (
        f"radarcli: error: {bad}:5: [[point]] #1: key 'azimuth_deg' = 'left' is invalid: "
        "must be a number"
    )
    assert not (tmp_path / "b.mcap").exists()


def test_target_beyond_max_range_is_silent_not_an_error(tmp_path: Path) -> None:
    far = tmp_path / "far.toml"
    far.write_text(
        '[[point]]\nid = "far"\nrange_m = 250.0\nazimuth_deg = 0.0\n'
        '[[point]]\nid = "near"\nrange_m = 30.0\nazimuth_deg = 0.0\n'
    )
    code, _, err = run("simulate", str(far), "-o", str(tmp_path / "f.mcap"), "--cycles", "2")
    assert code == 0 and err == ""
    with open_recording(tmp_path / "f.mcap") as rec:
        assert rec.config.field_of_view_deg == 60.0  # the scene's fov_deg
        assert [[t.object_id for t in c.truth or ()] for c in rec.cycles()] == [["near"]] * 2


def test_highway_past_the_cycle_a_car_leaves_the_range(tmp_path: Path) -> None:
    """Until issue 11 this failed at cycle 1019 (left-lane beyond the maximum range)."""
    out = tmp_path / "hw.mcap"
    code, _, err = run("simulate", "highway", "-o", str(out), "--cycles", "1100")
    assert code == 0, err
    assert "warning" not in err  # no clipping: the car ahead keeps its 30 m gap
    present: dict[str, list[int]] = {}
    ahead: list[float] = []
    beam: list[np.ndarray] = []  # (bins,) power of a beam at left-lane's 1.04 deg
    mu = np.pi * np.sin(np.radians(1.04))  # d = lambda / 2
    steer = np.exp(1j * mu * np.arange(8)) / np.sqrt(8)  # unit noise gain, signal gain K
    with open_recording(out) as rec:
        assert rec.num_cycles == 1100
        for c in rec.cycles(980):
            for t in c.truth or ():
                present.setdefault(t.object_id, []).append(c.index)
                assert t.range_m > 0 and abs(t.azimuth_deg) <= 60.0
                if t.object_id == "ahead":
                    ahead.append(t.range_m)
            spec = np.fft.fft(c.adc.astype(np.complex128), axis=-1)  # (N, K, bins)
            beam.append(np.mean(np.abs(np.einsum("nkb,k->nb", spec, steer)) ** 2, axis=0))
    assert present["left-lane"] == list(range(980, 1019))
    assert "truck-right" not in present  # past the host, out of view from cycle 760
    assert present["ahead"] == list(range(980, 1100))
    assert min(ahead) == pytest.approx(30.0)
    # left-lane's echo in the last range bins (190-191.9 m) goes with it, and nothing aliases
    p = np.array(beam)  # (cycles, bins), cycle 980 first
    gone = 1019 - 980
    noise = p[gone:, 100:200].mean()
    assert p[:gone, 253:].mean() > 1.5 * noise  # -2 dB per element, +9 dB from the beam
    assert p[gone:, 253:].mean() == pytest.approx(noise, rel=0.15)
    assert p[gone:, :3].mean() == pytest.approx(noise, rel=0.15)


def test_clipping_summarised_once_with_the_cycles(tmp_path: Path) -> None:
    toml = tmp_path / "through.toml"
    toml.write_text(  # a 40 dBsm box in the host's lane, 1 m nearer each cycle, passed at 30
        '[host]\nspeed_mps = 20.0\n[[point]]\nid = "box"\nx_m = 30.0\ny_m = 0.0\nrcs_dbsm = 40.0\n'
    )
    with warnings.catch_warnings():  # as outside pytest: warnings shown, not raised
        warnings.simplefilter("always")
        res = CliRunner().invoke(
            main, ["simulate", str(toml), "-o", str(tmp_path / "t.mcap"), "--cycles", "40"]
        )
    assert res.exit_code == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("radarcli: warning: ADC clipping in 7 of 40 cycles (cycle 23-29): ")
    assert lines[0].endswith("sample components exceeded full scale 1 V (of 12288 per cycle)")


def test_grating_lobe_warning_on_stderr(tmp_path: Path) -> None:
    toml = tmp_path / "wide.toml"
    toml.write_text(
        "[radar]\nelement_spacing_wavelengths = 1.0\n"
        '[[point]]\nid = "p"\nrange_m = 20.0\nazimuth_deg = 10.0\n'
    )
    with warnings.catch_warnings():  # as outside pytest: warnings shown, not raised
        warnings.simplefilter("always", GratingLobeWarning)
        res = CliRunner().invoke(
            main, ["simulate", str(toml), "-o", str(tmp_path / "w.mcap"), "--cycles", "1"]
        )
    assert res.exit_code == 0, res.stderr
    assert "radarcli: warning:" in res.stderr and "grating lobes" in res.stderr


def test_usage_errors_exit_2(tmp_path: Path) -> None:
    assert run("simulate", "side-by-side")[0] == 2  # no -o
    assert run("simulate", "-o", str(tmp_path / "x.mcap"))[0] == 2  # no scenario
    code, _, err = run("simulate", "side-by-side", "-o", str(tmp_path / "x.mcap"), "--cycles", "0")
    assert code == 2 and "--cycles" in err
    assert run("simulate", "side-by-side", "-o", str(tmp_path / "x.mcap"), "--seed", "-3")[0] == 2
    code, _, err = run(
        "simulate", "side-by-side", "-o", str(tmp_path / "x.mcap"), "--start-time", "noon"
    )
    assert code == 2 and "--start-time = 'noon' is invalid" in err
    assert len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_start_time_option(tmp_path: Path) -> None:
    out = tmp_path / "x.mcap"
    code, _, err = run(
        "simulate",
        "two-sources",
        "-o",
        str(out),
        "--cycles",
        "2",
        "--start-time",
        "2024-05-01T12:00Z",
    )
    assert code == 0, err
    with open_recording(out) as rec:
        assert rec.start_time_s == 1714564800.0  # 2024-05-01T12:00:00Z


def test_real_adc_scenario_records_float_real_samples(tmp_path: Path) -> None:
    toml = tmp_path / "real.toml"
    toml.write_text(
        '[radar]\nadc_kind = "real"\n[[point]]\nid = "p"\nrange_m = 30.0\nazimuth_deg = 0.0\n'
    )
    out = tmp_path / "r.mcap"
    assert run("simulate", str(toml), "-o", str(out), "--cycles", "2")[0] == 0
    with open_recording(out) as rec:
        cyc = next(rec.cycles())
    assert cyc.adc.dtype == np.float32 and cyc.adc.shape == (3, 8, 256)
    peak = np.argmax(np.abs(np.fft.rfft(cyc.adc, axis=-1)).mean(axis=(0, 1))[:128])
    assert peak == 40


def test_progress_bar_on_stderr_for_long_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import radarcli.commands.simulate as sim_cmd

    monkeypatch.setattr(sim_cmd, "LONG_RUN_CYCLES", 2)
    code, out, err = run("simulate", "two-sources", "-o", str(tmp_path / "p.mcap"), "--cycles", "3")
    assert code == 0 and "simulating two-sources" in err and "simulating" not in out
    code, _, err = run("simulate", "two-sources", "-o", str(tmp_path / "q.mcap"), "--cycles", "1")
    assert code == 0 and err == ""


def test_output_must_be_mcap(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from radarcli.cli import main

    r = CliRunner().invoke(main, ["simulate", "two-sources", "-o", str(tmp_path / "a.h5")])
    assert r.exit_code == 2 and ".mcap" in r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE semantics")
def test_recording_that_cannot_be_written_is_one_line_and_nothing_left(tmp_path: Path) -> None:
    """A full disk (here a file-size limit): one line naming the recording, exit 1, no file."""
    import resource
    import subprocess

    out = tmp_path / "out" / "s.mcap"
    out.parent.mkdir()

    def small_files() -> None:  # in the child; Python ignores SIGXFSZ, so writes fail
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "from radarcli.cli import main; main()",
            *("simulate", "side-by-side", "-o", str(out), "--cycles", "60"),
        ],
        capture_output=True,
        text=True,
        preexec_fn=small_files,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip() == (
        f"radarcli: error: {out}: cannot write the recording: File too large"
    )
    assert list(out.parent.iterdir()) == []


@pytest.mark.parametrize("link", ["same", "symlink"])
def test_scenario_file_as_output_is_refused_even_with_force(tmp_path: Path, link: str) -> None:
    """Issue 12: a scenario TOML (whatever its name) is an input, never the output."""
    from importlib import resources

    text = resources.files("radarcli.sim").joinpath("scenarios", "two-sources.toml").read_text()
    scen = tmp_path / "scene.mcap"  # an odd name for a TOML, but load_scenario reads it
    scen.write_text(text)
    out = scen
    if link == "symlink":
        out = tmp_path / "out.mcap"
        out.symlink_to(scen.name)
    code, stdout, err = run("simulate", str(scen), "-o", str(out), "--cycles", "2", "--force")
    assert code == 2 and stdout == ""
    assert err.strip() == (
        f"radarcli: error: {out}: output is an input ({scen}: the same file); choose another name"
    )
    assert scen.read_text() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted({scen.name, out.name})
