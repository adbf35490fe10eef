"""Array sources (.npy, .npz, HDF5) with a TOML radar config, and the real OpenRadar frame."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from radarcli.capture.arrays import ArrayOptions, ArraySource, load_toml_config
from radarcli.capture.convert import record_capture
from radarcli.errors import CaptureError, UsageError
from radarcli.io.recording import open_recording

OPENRADAR = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "openradar-frames"

SMALL_TOML = """\
[radar]
carrier_hz = 77e9
bandwidth_hz = 1.8e9
chirp_duration_s = 60e-6
chirp_period_s = 160e-6
sample_rate_hz = 2e6
samples_per_chirp = 32
chirps_per_cycle = 3
cycle_period_s = 0.04
num_channels = 4
"""


def _codes(shape: tuple[int, ...], seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(-3000, 3000, shape) + 1j * rng.integers(-3000, 3000, shape)


def _toml(tmp_path: Path, text: str = SMALL_TOML, name: str = "radar.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _read(path: Path) -> np.ndarray:
    with open_recording(path) as rec:
        return np.stack([c.adc for c in rec.cycles()]) * 32768.0


def test_npy_any_axis_order(tmp_path: Path) -> None:
    frames = _codes((5, 3, 4, 32))  # (frame, chirp, channel, sample)
    stored = frames.transpose(1, 3, 0, 2)  # chirp, sample, frame, channel
    src = tmp_path / "cap.npy"
    np.save(src, stored)
    out = tmp_path / "rec.mcap"
    opts = ArrayOptions(axes="chirp,sample,frame,channel", units="codes")
    result = record_capture([src], out, config_path=_toml(tmp_path), array_options=opts)
    assert result.num_cycles == 5 and result.source_format == "array"
    np.testing.assert_array_equal(_read(out), frames)


def test_hdf5_compound_int16_dataset_and_npz_member(tmp_path: Path) -> None:
    frames = _codes((2, 3, 4, 32), seed=1)
    comp = np.zeros(frames.shape, dtype=[("r", "<i2"), ("i", "<i2")])
    comp["r"], comp["i"] = frames.real, frames.imag
    h5 = tmp_path / "cap.h5"
    with h5py.File(h5, "w") as f:
        f.create_dataset("radar/adc", data=comp)
        f.create_dataset("other", data=np.zeros(3))
    toml = _toml(tmp_path)
    with pytest.raises(UsageError, match=r"2 datasets .* choose one with --dataset"):
        record_capture([h5], tmp_path / "a.mcap", config_path=toml)
    opts = ArrayOptions(dataset="/radar/adc")  # integer fields: codes by default
    record_capture([h5], tmp_path / "a.mcap", config_path=toml, array_options=opts)
    np.testing.assert_array_equal(_read(tmp_path / "a.mcap"), frames)

    npz = tmp_path / "cap.npz"
    np.savez(npz, adc=(frames / 32768.0).astype(np.complex64), extra=np.arange(3))
    opts = ArrayOptions(dataset="adc")  # float: volts
    record_capture([npz], tmp_path / "b.mcap", config_path=toml, array_options=opts)
    np.testing.assert_array_equal(_read(tmp_path / "b.mcap"), frames)


def test_mismatches_are_reported(tmp_path: Path) -> None:
    src = tmp_path / "cap.npy"
    np.save(src, _codes((2, 3, 4, 16)))
    toml = _toml(tmp_path)
    with pytest.raises(CaptureError, match=r"\(3, 4, 16\) do not match .* \(3, 4, 32\)"):
        record_capture([src], tmp_path / "a.mcap", config_path=toml)
    with pytest.raises(UsageError, match=r"names 3"):
        ArraySource(src, ArrayOptions(axes="chirp,channel,sample"))
    with pytest.raises(UsageError, match=r"missing axis 'sample'"):
        ArrayOptions(axes="frame,chirp,channel")
    # a .npy holds one array: --dataset would be ignored, so it is refused
    with pytest.raises(UsageError, match=r"--dataset 'adc': .*cap.npy is a .npy file"):
        ArraySource(src, ArrayOptions(dataset="adc"))
    with pytest.raises(CaptureError, match=r"chirps_per_cycle"):
        load_toml_config(_toml(tmp_path, SMALL_TOML.replace("= 3\n", "= 0\n"), "bad.toml"))
    np.save(src, _codes((2, 3, 4, 32)) + 0.5)
    with pytest.raises(CaptureError, match=r"not 16-bit integer codes"):
        record_capture(
            [src], tmp_path / "a.mcap", config_path=toml, array_options=ArrayOptions(units="codes")
        )
    assert list(tmp_path.glob("*.mcap*")) == []


def test_array_field_of_view_comes_from_the_toml_or_stays_none(tmp_path: Path) -> None:
    src = tmp_path / "cap.npy"
    np.save(src, _codes((2, 3, 4, 32)))
    out = tmp_path / "a.mcap"
    codes = ArrayOptions(units="codes")  # complex128 holds codes, not volts (which would clip)
    result = record_capture([src], out, config_path=_toml(tmp_path), array_options=codes)
    assert result.config.field_of_view_deg is None
    assert result.config.azimuth_limit_deg == 90.0  # lambda/2 spacing: unambiguous to +-90
    wide = _toml(tmp_path, SMALL_TOML + "field_of_view_deg = 45.0\n", "wide.toml")
    result = record_capture([src], out, config_path=wide, force=True, array_options=codes)
    assert result.config.field_of_view_deg == 45.0
    with open_recording(out) as rec:
        assert rec.config.field_of_view_deg == 45.0
    bad = _toml(tmp_path, SMALL_TOML + "field_of_view_deg = 120\n", "bad.toml")
    with pytest.raises(CaptureError, match=r"bad\.toml: field_of_view_deg = 120 is invalid"):
        load_toml_config(bad)


def test_real_openradar_tdm_mimo_frame(tmp_path: Path) -> None:
    src = OPENRADAR / "tdm_mimo_2tx4rx_frame.npy"
    if not src.is_file():
        pytest.skip(f"real test data {src} not present (see ../shared/data/README.md)")
    # parameters from the OpenRadar notebooks (README): 2 TX x 4 RX, 128 chirps x 128 samples
    toml = _toml(
        tmp_path,
        """\
carrier_hz = 77.42e9
bandwidth_hz = 3.72e9         # 60 MHz/us * 62 us ramp
chirp_duration_s = 62e-6
chirp_period_s = 184e-6       # 2 TX * (30 us idle + 62 us ramp)
sample_rate_hz = 2.5e6
samples_per_chirp = 128
chirps_per_cycle = 128
cycle_period_s = 0.04
num_channels = 8
""",
    )
    opts = ArrayOptions(axes="chirp,channel,sample", uint16_wrapped=True)
    out = tmp_path / "real.mcap"
    record_capture([src], out, config_path=toml, array_options=opts)
    codes = _read(out)[0]
    assert codes.shape == (128, 8, 128)
    with open_recording(out) as rec:
        assert rec.config.field_of_view_deg is None  # the TOML does not set it
    assert -300 < codes.real.min() < -100 and 100 < codes.real.max() < 300
    power = (np.abs(np.fft.fft(codes, axis=-1)) ** 2).sum(axis=(0, 1))
    # the strong returns the dataset README names: bins 1 and 106-107
    assert set(np.argsort(power)[-2:].tolist()) == {1, 107}
    assert power[106] > 10 * np.median(power)
    wrong = ArrayOptions(axes="chirp,sample,channel", uint16_wrapped=True)
    with pytest.raises(CaptureError, match=r"\(128, 128, 8\) do not match"):
        record_capture([src], tmp_path / "b.mcap", config_path=toml, array_options=wrong)
