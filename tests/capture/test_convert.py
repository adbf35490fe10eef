"""End to end: synthetic TI captures in every layout -> recording -> same samples, right target."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _capture_synth import (
    TiSetup,
    dca_packets,
    expected_cycles,
    pack,
    simulate_frames,
    studio_json,
    write_pcap,
)
from mcap.reader import make_reader

from radarcli.capture import CaptureWarning
from radarcli.capture.convert import guess_format, record_capture
from radarcli.dsp import DoaPlan
from radarcli.errors import CaptureError, OutputExistsError, UsageError
from radarcli.io.recording import open_recording

AZIMUTH_DEG = 10.0  # to the left
RANGE_BIN = 20


def _range_m(setup: TiSetup) -> float:
    """A range on bin RANGE_BIN: bin size c / (2 slope S / fs)."""
    res = 299_792_458.0 / (2 * setup.slope_mhz_us * 1e12 * setup.samples / (setup.rate_ksps * 1e3))
    return RANGE_BIN * res


def _capture(tmp_path: Path, setup: TiSetup) -> tuple[Path, Path, np.ndarray]:
    frames = simulate_frames(setup, _range_m(setup), AZIMUTH_DEG, seed=7)
    cfg = tmp_path / "radar.cfg"
    cfg.write_text(setup.cfg_text())
    raw = tmp_path / "adc_data.bin"
    raw.write_bytes(pack(setup, frames))
    return raw, cfg, expected_cycles(setup, frames)


def _read_codes(path: Path) -> tuple[np.ndarray, object]:
    with open_recording(path) as rec:
        cycles = [c.adc for c in rec.cycles()]
        return np.stack(cycles) * 32768.0, rec


def _peak_bin_and_azimuth(cycle: np.ndarray, spacing: float) -> tuple[int, float]:
    """Range FFT peak and single-source beamformer azimuth, from one (N, K, S) cycle."""
    spec = np.fft.fft(cycle, axis=-1) if np.iscomplexobj(cycle) else np.fft.rfft(cycle, axis=-1)
    power = (np.abs(spec) ** 2).sum(axis=(0, 1))
    peak = int(np.argmax(power[1:]) + 1)
    x = spec[:, :, peak].T  # (K, N)
    R = (x @ x.conj().T / x.shape[1])[None].astype(np.complex128)
    plan = DoaPlan(x.shape[0], np.linspace(-60, 60, 241), spacing, unitary=False, method="bf",
                   sources=1)  # fmt: skip
    az, _, _ = plan.estimate(R, 1)
    return peak, float(az[0, 0])


CASES = {
    "xwr16xx-complex1x-iq-2tx": TiSetup(device="xwr16xx", chirp_tx=(0, 1), platform="xWR16xx"),
    "xwr18xx-complex2x-qi-3tx": TiSetup(
        device="xwr18xx", chirp_tx=(0, 2, 1), adc_fmt=2, sample_swap=1, platform="xWR18xx"
    ),
    "iwr6843-real-2tx": TiSetup(device="iwr6843", chirp_tx=(0, 2), adc_fmt=0, platform="xWR68xx"),
    "xwr14xx-4lane-complex-3tx": TiSetup(device="xwr14xx", chirp_tx=(0, 1, 2), platform="xWR14xx"),
    "awr2243-4lane-qi-2tx": TiSetup(
        device="awr2243", chirp_tx=(2, 0), sample_swap=1, platform=None
    ),
    "xwr12xx-4lane-real-1tx": TiSetup(device="xwr12xx", chirp_tx=(0,), adc_fmt=0, platform=None),
}


@pytest.mark.parametrize("case", list(CASES))
def test_record_recovers_samples_range_and_azimuth(tmp_path: Path, case: str) -> None:
    setup = CASES[case]
    raw, cfg, want = _capture(tmp_path, setup)
    out = tmp_path / "rec.mcap"
    device = None if setup.platform is not None else setup.device
    result = record_capture([raw], out, config_path=cfg, device=device)
    assert result.num_cycles == setup.frames
    assert result.device == setup.device
    got, rec = _read_codes(out)
    assert got.dtype == (np.complex64 if setup.is_complex else np.float32)
    np.testing.assert_array_equal(got, want)  # exactly the packed codes, in array order
    config = rec.config  # type: ignore[attr-defined]
    assert config.num_channels == want.shape[2]
    assert config.chirps_per_cycle == setup.loops
    assert config.field_of_view_deg == 60.0  # TI board antenna: about +-60 deg azimuth
    assert result.config.field_of_view_deg == 60.0
    assert config.chirp_period_s == pytest.approx(
        len(setup.chirp_tx) * (setup.idle_us + setup.ramp_us) * 1e-6
    )
    meta = rec.metadata  # type: ignore[attr-defined]
    assert meta["device"] == setup.device and meta["source_format"] == "dca1000"
    if 1 in setup.chirp_tx and setup.device in ("xwr18xx", "xwr14xx"):
        assert config.num_channels == 8
        assert result.dropped_channels == ("TX2/RX1", "TX2/RX2", "TX2/RX3", "TX2/RX4")
    for cycle in got:
        peak, az = _peak_bin_and_azimuth(cycle, config.element_spacing_wavelengths)
        assert peak == RANGE_BIN
        assert az == pytest.approx(AZIMUTH_DEG, abs=0.5)
    times = [c.time_s for c in open_recording(out).cycles()]
    assert times == pytest.approx([i * setup.period_ms * 1e-3 for i in range(setup.frames)])


def test_wrong_iq_order_mirrors_the_azimuth(tmp_path: Path) -> None:
    """Sign check: a Q-first capture read as I-first puts the +10 deg target at -10 deg."""
    setup = TiSetup(device="xwr16xx", chirp_tx=(0, 1), sample_swap=1, platform="xWR16xx")
    raw, cfg, _ = _capture(tmp_path, setup)
    cfg.write_text(setup.cfg_text().replace("adcbufCfg -1 0 1 1 1", "adcbufCfg -1 0 0 1 1"))
    record_capture([raw], tmp_path / "rec.mcap", config_path=cfg)
    got, _ = _read_codes(tmp_path / "rec.mcap")
    _, az = _peak_bin_and_azimuth(got[0], 0.5)
    assert az == pytest.approx(-AZIMUTH_DEG, abs=0.5)


def test_config_attached_and_split_capture(tmp_path: Path) -> None:
    setup = TiSetup(device="xwr18xx", chirp_tx=(0, 2))
    raw, cfg, want = _capture(tmp_path, setup)
    data = raw.read_bytes()
    raw.unlink()
    parts = [tmp_path / f"adc_data_Raw_{i}.bin" for i in range(2)]
    parts[0].write_bytes(data[:5001])
    parts[1].write_bytes(data[5001:])
    out = tmp_path / "rec.mcap"
    record_capture(parts[::-1], out, config_path=cfg)
    got, _ = _read_codes(out)
    np.testing.assert_array_equal(got, want)
    with out.open("rb") as fh:
        attachments = list(make_reader(fh).iter_attachments())
    assert [a.name for a in attachments] == ["radar.cfg"]
    assert attachments[0].data == cfg.read_bytes()


def test_studio_json_needs_device(tmp_path: Path) -> None:
    setup = TiSetup(device="xwr16xx", chirp_tx=(0, 1))
    raw, _, want = _capture(tmp_path, setup)

    js = tmp_path / "setup.mmwave.json"
    js.write_text(json.dumps(studio_json(setup)))
    with pytest.raises(UsageError, match=r"no device family.*pass --device"):
        record_capture([raw], tmp_path / "a.mcap", config_path=js)
    assert not (tmp_path / "a.mcap").exists()
    record_capture([raw], tmp_path / "a.mcap", config_path=js, device="IWR1642")
    got, _ = _read_codes(tmp_path / "a.mcap")
    np.testing.assert_array_equal(got, want)


def test_pcap_source_with_lost_packet(tmp_path: Path) -> None:
    setup = TiSetup(device="xwr18xx", chirp_tx=(0, 2), frames=2)
    raw, cfg, want = _capture(tmp_path, setup)
    data = raw.read_bytes()
    pcap = tmp_path / "dca.pcap"
    write_pcap(pcap, dca_packets(data, payload_bytes=1024, drop=(5,)))
    assert guess_format(pcap) == "pcap"
    out = tmp_path / "rec.mcap"
    with pytest.warns(CaptureWarning, match="1 DCA1000 data packets lost"):
        result = record_capture([pcap], out, config_path=cfg)
    assert result.lost_packets == 1 and result.lost_bytes == 1024
    got, rec = _read_codes(out)
    # the zero-filled packet shows as zeros; everything else is exact
    lost = got != want
    assert lost.sum() > 0
    assert np.all(got[lost].real == 0) or np.all(got[lost].imag == 0)
    assert np.count_nonzero(lost) <= 1024 // 2
    assert rec.metadata["lost_packets"] == "1"  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("trim", "expect"),
    [(-(10**9), "less than one frame"), (10, "more than numFrames = 3")],
)
def test_size_not_fitting_config_leaves_no_output(tmp_path: Path, trim: int, expect: str) -> None:
    setup = TiSetup(device="xwr16xx", chirp_tx=(0, 1))
    raw, cfg, _ = _capture(tmp_path, setup)
    data = raw.read_bytes()
    raw.write_bytes(data[:100] if trim < 0 else data + data)
    out = tmp_path / "rec.mcap"
    with pytest.raises(CaptureError, match=expect):
        record_capture([raw], out, config_path=cfg)
    assert list(tmp_path.glob("*.mcap*")) == []


def test_partial_last_frame_dropped_with_warning(tmp_path: Path) -> None:
    setup = TiSetup(device="xwr16xx", chirp_tx=(0, 1))
    raw, cfg, want = _capture(tmp_path, setup)
    raw.write_bytes(raw.read_bytes()[:-100])
    with pytest.warns(CaptureWarning, match="partial last frame dropped"):
        result = record_capture([raw], tmp_path / "rec.mcap", config_path=cfg)
    assert result.num_cycles == 2
    got, _ = _read_codes(tmp_path / "rec.mcap")
    np.testing.assert_array_equal(got, want[:2])


def test_existing_output_needs_force(tmp_path: Path) -> None:
    setup = TiSetup(device="xwr16xx", chirp_tx=(0, 1))
    raw, cfg, _ = _capture(tmp_path, setup)
    out = tmp_path / "rec.mcap"
    out.write_bytes(b"keep")
    with pytest.raises(OutputExistsError):
        record_capture([raw], out, config_path=cfg)
    assert out.read_bytes() == b"keep"
    record_capture([raw], out, config_path=cfg, force=True)
    assert open_recording(out).num_cycles == 3


def test_process_pipeline_finds_the_target_in_a_recorded_capture(tmp_path: Path) -> None:
    """The proposed pipeline (unitary + time-averaged MUSIC) on a recorded TDM-MIMO capture."""
    from radarcli.pipeline import Pipeline
    from radarcli.pipeline_config import load_pipeline
    from radarcli.process import run_pipeline

    setup = TiSetup(device="xwr18xx", chirp_tx=(0, 2, 1), frames=4, loops=8)
    raw, cfg, _ = _capture(tmp_path, setup)
    out = tmp_path / "rec.mcap"
    record_capture([raw], out, config_path=cfg)
    with open_recording(out) as rec:
        pipeline = Pipeline(rec.config, load_pipeline("proposed"))
        for result, _, _ in run_pipeline(pipeline, rec.cycles()):
            t = result.targets
            assert len(t) >= 1
            best = int(np.argmax(t.power))
            assert t.range[best] == pytest.approx(
                _range_m(setup), abs=rec.config.range_resolution_m
            )
            assert t.azimuth[best] == pytest.approx(AZIMUTH_DEG, abs=0.5)


def test_mirror_reverses_channels_and_azimuth(tmp_path: Path) -> None:
    """--mirror: stored channels reversed, the +10 deg (left) target shows at -10 deg."""
    setup = TiSetup(device="xwr18xx", chirp_tx=(0, 2), platform="xWR18xx")
    raw, cfg, want = _capture(tmp_path, setup)
    out = tmp_path / "rec.mcap"
    result = record_capture([raw], out, config_path=cfg, mirror=True)
    assert result.mirrored
    assert result.channel_labels[0] == "TX3/RX4" and result.channel_labels[-1] == "TX1/RX1"
    got, rec = _read_codes(out)
    np.testing.assert_array_equal(got, want[:, :, ::-1, :])
    assert rec.metadata["channel_order"] == "mirrored: channel 0 leftmost"  # type: ignore[attr-defined]
    _, az = _peak_bin_and_azimuth(got[0], 0.5)
    assert az == pytest.approx(-AZIMUTH_DEG, abs=0.5)


def test_default_order_has_tx1_rx1_as_channel_0(tmp_path: Path) -> None:
    setup = TiSetup(device="xwr16xx", chirp_tx=(1, 0), platform="xWR16xx")
    raw, cfg, _ = _capture(tmp_path, setup)
    result = record_capture([raw], tmp_path / "rec.mcap", config_path=cfg)
    assert not result.mirrored
    assert result.channel_labels == tuple(f"TX{t}/RX{r}" for t in (1, 2) for r in range(1, 5))
    with open_recording(tmp_path / "rec.mcap") as rec:
        assert rec.metadata["channel_order"] == "channel 0 rightmost"
