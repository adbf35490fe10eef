"""``radarcli record`` never loses an input, and never changes samples silently (issue 12).

- an output that is an input (the same file, a hard link, a symbolic link) is refused,
  with or without --force, before anything is read or written;
- an MCAP recording is not a capture, whatever --from says; other files known by their
  magic number (NumPy, zip/.npz, HDF5, pcap) are not taken as DCA1000 raw data;
- array samples in volts beyond full scale are clipped with one warning that counts them
  (--strict: an error, nothing written).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
from _capture_synth import TiSetup
from click.testing import CliRunner

from radarcli.capture.convert import record_capture
from radarcli.cli import main
from radarcli.errors import CaptureError, UsageError
from radarcli.io.recording import open_recording
from radarcli.sim.synth import ClippingWarning

ALREADY = (
    "is already an MCAP recording (radarcli info / process read it); record converts raw captures"
)


def _run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.stdout, result.stderr


def _one_line(stderr: str, kind: str = "error") -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"radarcli: {kind}: "), stderr
    return lines[0].removeprefix(f"radarcli: {kind}: ")


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file in ``folder`` (temporaries included) and its bytes; links as their target."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.exists()}


@pytest.fixture
def victim(tmp_path: Path, make_recording: Callable[..., object]) -> Path:
    """The issue's scene: a recording and a TI profile that would read any file as raw data."""
    make_recording("victim.mcap")
    setup = TiSetup(device="xwr18xx", chirp_tx=(0, 2), frames=0)  # numFrames 0: any length
    (tmp_path / "profile.cfg").write_text(setup.cfg_text())
    (tmp_path / "radar.toml").write_text(
        "samples_per_chirp = 32\nnum_channels = 4\nchirps_per_cycle = 3\nadc_bits = 12\n"
    )
    return tmp_path / "victim.mcap"


# --- output == input -------------------------------------------------------------------


@pytest.mark.parametrize("link", ["same", "hard", "symlink"])
@pytest.mark.parametrize("force", [True, False], ids=["force", "no-force"])
def test_output_that_is_the_input_is_refused(victim: Path, link: str, force: bool) -> None:
    folder = victim.parent
    out = victim
    if link == "hard":
        out = folder / "hard.mcap"
        os.link(victim, out)
    elif link == "symlink":
        out = folder / "sym.mcap"
        out.symlink_to(victim.name)
    before = _snapshot(folder)
    args = ["record", str(victim), "--config", str(folder / "profile.cfg"), "-o", str(out)]
    code, stdout, stderr = _run(*args, *(["--force"] if force else []))
    assert code == 2 and stdout == ""
    assert _one_line(stderr) == (
        f"{out}: output is an input ({victim}: the same file); choose another name"
    )
    assert _snapshot(folder) == before  # input byte-identical, nothing new, no temporary
    assert out.is_symlink() == (link == "symlink")


def test_output_that_is_the_configuration_is_refused(victim: Path) -> None:
    folder = victim.parent
    cfg = folder / "profile.mcap"  # an odd name, but a --config all the same
    (folder / "profile.cfg").rename(cfg)
    raw = folder / "adc_data.bin"
    raw.write_bytes(bytes(8192))
    before = _snapshot(folder)
    with pytest.raises(UsageError, match=r"output is an input \(.*profile.mcap: the same file\)"):
        record_capture([raw], cfg, config_path=cfg, force=True)
    assert _snapshot(folder) == before


# --- a recording given as a capture ----------------------------------------------------


@pytest.mark.parametrize("fmt", [None, "dca1000", "pcap", "array"])
@pytest.mark.parametrize("config", ["profile.cfg", "radar.toml"])
def test_recording_given_as_capture_is_refused(victim: Path, fmt: str | None, config: str) -> None:
    folder = victim.parent
    renamed = folder / "capture.bin"  # the content decides, not the name
    victim.rename(renamed)
    before = _snapshot(folder)
    args = ["record", str(renamed), "--config", str(folder / config), "-o", str(folder / "x.mcap")]
    code, stdout, stderr = _run(*args, *(["--from", fmt] if fmt else []))
    assert code == 2 and stdout == ""
    assert _one_line(stderr) == f"{renamed} {ALREADY}"
    assert _snapshot(folder) == before


def test_issue_scenario_recording_with_radar_toml(victim: Path) -> None:
    """`record sbs.mcap --config radar.toml` said "missing command 'channelCfg'"."""
    folder = victim.parent
    before = _snapshot(folder)
    code, _, stderr = _run(
        "record", str(victim), "--config", str(folder / "radar.toml"), "-o", str(folder / "x.mcap")
    )
    assert code == 2 and _one_line(stderr) == f"{victim} {ALREADY}"
    assert "channelCfg" not in stderr
    assert _snapshot(folder) == before


def _npz(path: Path) -> None:
    with path.open("wb") as fh:
        np.savez(fh, adc=np.zeros((3, 4, 32), np.complex64))


def _npy(path: Path) -> None:
    with path.open("wb") as fh:
        np.save(fh, np.zeros((3, 4, 32), np.complex64))


def _hdf5(path: Path) -> None:
    with h5py.File(path, "w") as f:
        f["adc"] = np.zeros((3, 4, 32), np.complex64)


@pytest.mark.parametrize(
    ("write", "kind"),
    [(_npz, "a zip (.npz)"), (_npy, "a NumPy .npy"), (_hdf5, "an HDF5")],
    ids=["npz", "npy", "hdf5"],
)
def test_known_formats_given_as_raw_data_are_refused(
    victim: Path, write: Callable[[Path], None], kind: str
) -> None:
    folder = victim.parent
    src = folder / "capture.bin"
    write(src)
    before = _snapshot(folder)
    code, _, stderr = _run(
        "record", str(src), "--config", str(folder / "profile.cfg"), "--from", "dca1000",
        "-o", str(folder / "x.mcap"),
    )  # fmt: skip
    assert code == 2
    assert _one_line(stderr) == f"{src}: looks like {kind} file; use --from array"
    assert _snapshot(folder) == before


# --- clipping of array samples in volts ------------------------------------------------

FULL_SCALE_V = 1.0
BITS = 12


def _volts_capture(tmp_path: Path, sigma_v: float) -> tuple[Path, Path, np.ndarray]:
    """4 frames of complex Gaussian volts, (N, K, S) = (3, 8, 256); frame 2 quiet."""
    rng = np.random.default_rng(12)
    shape = (4, 3, 8, 256)
    volts = sigma_v * (rng.normal(size=shape) + 1j * rng.normal(size=shape))
    volts[2] *= 1e-3
    src = tmp_path / "frames.npy"
    np.save(src, volts.astype(np.complex64))
    toml = tmp_path / "radar.toml"
    toml.write_text(
        "samples_per_chirp = 256\nnum_channels = 8\nchirps_per_cycle = 3\n"
        f"adc_bits = {BITS}\nadc_full_scale_v = {FULL_SCALE_V}\n"
    )
    return src, toml, volts.astype(np.complex64)


def _expected_clipped(volts: np.ndarray) -> np.ndarray:
    """Components per frame beyond the 12-bit full scale after rounding (the oracle)."""
    codes = np.rint(np.stack([volts.real, volts.imag], -1) * (2 ** (BITS - 1) / FULL_SCALE_V))
    beyond = (codes < -(2 ** (BITS - 1))) | (codes > 2 ** (BITS - 1) - 1)
    return beyond.reshape(len(volts), -1).sum(axis=1)


def test_clipped_array_samples_are_counted_in_one_warning(tmp_path: Path) -> None:
    src, toml, volts = _volts_capture(tmp_path, sigma_v=3.0)  # the issue: most components clip
    per_frame = _expected_clipped(volts)
    assert per_frame[2] == 0 and per_frame.sum() > 0.7 * 3 * 12288  # 74 % of the loud frames
    out = tmp_path / "f.mcap"
    before = src.read_bytes()
    code, stdout, stderr = _run(
        "record", str(src), "--from", "array", "--config", str(toml), "-o", str(out)
    )
    assert code == 0, stderr
    assert stdout.startswith(f"{out}: 4 cycles")
    assert _one_line(stderr, "warning") == (
        f"{src}: ADC clipping in 3 of 4 cycles (cycle 0-1, 3): {per_frame.sum()} sample "
        f"components exceeded full scale 1 V (of 12288 per cycle); "
        f"check adc_full_scale_v in {toml} or --units"
    )
    assert src.read_bytes() == before
    with open_recording(out) as rec:
        stored = np.stack([c.adc for c in rec.cycles()])
    np.testing.assert_allclose(np.abs(stored.real).max(), FULL_SCALE_V, rtol=1e-3)
    assert np.count_nonzero(np.abs(stored[2]) > 0.1) == 0  # the quiet frame is untouched
    with pytest.warns(ClippingWarning, match=r"ADC clipping in 3 of 4 cycles"):
        record_capture([src], tmp_path / "api.mcap", config_path=toml, source_format="array")


def test_strict_makes_clipping_an_error_and_writes_nothing(tmp_path: Path) -> None:
    src, toml, _ = _volts_capture(tmp_path, sigma_v=3.0)
    out = tmp_path / "f.mcap"
    before = _snapshot(tmp_path)
    args = ["record", str(src), "--from", "array", "--config", str(toml), "-o", str(out)]
    code, stdout, stderr = _run(*args, "--strict")
    assert code == 1 and stdout == ""
    msg = _one_line(stderr)
    assert msg.startswith(f"{src}: ADC clipping in 3 of 4 cycles (cycle 0-1, 3): ")
    assert msg.endswith("; not written (--strict)")
    assert _snapshot(tmp_path) == before  # no output, no temporary
    with pytest.raises(CaptureError, match=r"not written \(--strict\)"):
        record_capture([src], out, config_path=toml, source_format="array", strict=True)
    assert _snapshot(tmp_path) == before


def test_no_clipping_no_warning_and_strict_passes(tmp_path: Path) -> None:
    src, toml, volts = _volts_capture(tmp_path, sigma_v=0.05)
    assert _expected_clipped(volts).sum() == 0
    args = ["record", str(src), "--from", "array", "--config", str(toml), "-o"]
    code, _, stderr = _run(*args, str(tmp_path / "a.mcap"))
    assert code == 0 and stderr == ""
    code, _, stderr = _run(*args, str(tmp_path / "b.mcap"), "--strict")
    assert code == 0 and stderr == ""
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
