"""``radarcli record`` through click: help, success line, one-line errors, exit codes."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from _capture_synth import TiSetup, pack, simulate_frames
from click.testing import CliRunner

from radarcli.cli import main
from radarcli.io.recording import open_recording


def _capture(tmp_path: Path, setup: TiSetup) -> tuple[Path, Path]:
    cfg = tmp_path / "radar.cfg"
    cfg.write_text(setup.cfg_text())
    raw = tmp_path / "adc_data.bin"
    raw.write_bytes(pack(setup, simulate_frames(setup, 3.0, 10.0)))
    return raw, cfg


def _run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.stdout, result.stderr


def test_help_names_formats_and_options() -> None:
    code, out, _ = _run("record", "--help")
    assert code == 0
    for word in ("--config", "--device", "--from", "--axes", "--force", "--mirror", "dca1000"):
        assert word in out


def test_record_dca1000_capture(tmp_path: Path) -> None:
    raw, cfg = _capture(tmp_path, TiSetup(device="xwr18xx", chirp_tx=(0, 2, 1)))
    out = tmp_path / "rec.mcap"
    code, stdout, stderr = _run("record", str(raw), "-o", str(out), "--config", str(cfg))
    assert code == 0, stderr
    assert "3 cycles of (N, K, S) = (4, 8, 64) from dca1000" in stdout
    assert "device xwr18xx" in stdout and "TX2/RX1" in stdout
    assert "field of view +-60 deg" in stdout
    with open_recording(out) as rec:
        assert rec.num_cycles == 3
        assert rec.config.field_of_view_deg == 60.0


@pytest.mark.parametrize(
    ("mutate", "expect"),
    [
        (lambda cfg, raw: cfg.write_text(cfg.read_text().replace("adcCfg 2 1", "adcCfg 2 7")),
         "adcOutputFmt = 7 is unsupported"),
        (lambda cfg, raw: cfg.write_text(cfg.read_text().replace("frameCfg", "% frameCfg")),
         "missing command 'frameCfg'"),
        (lambda cfg, raw: raw.write_bytes(raw.read_bytes()[:64]), "less than one frame"),
        (lambda cfg, raw: cfg.write_text(cfg.read_text().replace("% Platform:xwr16xx\n", "")),
         "no device family"),
    ],
)  # fmt: skip
def test_bad_input_one_line_nonzero_exit_no_output(
    tmp_path: Path, mutate: Callable[[Path, Path], object], expect: str
) -> None:
    raw, cfg = _capture(tmp_path, TiSetup(device="xwr16xx", chirp_tx=(0, 1)))
    mutate(cfg, raw)
    out = tmp_path / "rec.mcap"
    code, _, stderr = _run("record", str(raw), "-o", str(out), "--config", str(cfg))
    assert code != 0
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("radarcli: error: ")
    assert expect in lines[0]
    assert list(tmp_path.glob("*.mcap*")) == []


def test_pcap_without_data_packets(tmp_path: Path) -> None:
    real = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "dca1000-pcap"
    pcap = real / "config_commands.pcap"
    if not pcap.is_file():
        pytest.skip(f"real test data {pcap} not present (see ../shared/data/README.md)")
    _, cfg = _capture(tmp_path, TiSetup(device="xwr18xx", chirp_tx=(0, 2)))
    out = tmp_path / "rec.mcap"
    code, _, stderr = _run("record", str(pcap), "-o", str(out), "--config", str(cfg))
    assert code == 1
    assert "no DCA1000 data packets" in stderr and str(pcap) in stderr
    assert not out.exists()


def test_real_pcap_records_one_frame(tmp_path: Path) -> None:
    """The real IWR1843 pcap (16,384 ADC bytes) under an assumed 2TX x 4RX x 8 loops x 64 cfg."""
    real = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "dca1000-pcap"
    pcap = real / "one_frame.pcap"
    if not pcap.is_file():
        pytest.skip(f"real test data {pcap} not present (see ../shared/data/README.md)")
    setup = TiSetup(device="xwr18xx", chirp_tx=(0, 2), samples=64, loops=8, sample_swap=1)
    cfg = tmp_path / "radar.cfg"
    cfg.write_text(setup.cfg_text())
    out = tmp_path / "rec.mcap"
    code, stdout, stderr = _run("record", str(pcap), "-o", str(out), "--config", str(cfg))
    assert code == 0, stderr
    assert "1 cycles of (N, K, S) = (8, 8, 64) from pcap" in stdout
    assert "field of view +-60 deg" in stdout
    code, info, _ = _run("info", str(out))
    assert code == 0
    assert "start       2023-05-26T21:51:33." in info
    assert "(pcap packet timestamps (capture time))" in info
    with open_recording(out) as rec:
        assert rec.config.field_of_view_deg == 60.0
        assert rec.config.array_model_error_db == -10.0
        (cycle,) = list(rec.cycles())
        assert cycle.time_s == pytest.approx(1685137893.9, abs=0.1)
        assert rec.metadata["time_source"] == "pcap packet timestamps (capture time)"
        assert cycle.adc.shape == (8, 8, 64)
        # stream samples 4065 and 415 (values from mmwave-capture-std's test): chirp 15 =
        # loop 7 / TX3, RX4, sample 33 -> channel 7; chirp 1 = loop 0 / TX3, RX3, sample 31
        assert cycle.adc[7, 7, 33] * 32768 == 223 + 120j
        assert cycle.adc[0, 6, 31] * 32768 == -88 + 193j


def test_record_array_with_axes_and_units(tmp_path: Path) -> None:
    import numpy as np

    rng = np.random.default_rng(5)
    codes = rng.integers(-900, 900, (2, 64, 3, 4)) + 1j * rng.integers(-900, 900, (2, 64, 3, 4))
    src = tmp_path / "cap.npy"
    np.save(src, codes)  # frame, sample, chirp, channel
    toml = tmp_path / "radar.toml"
    toml.write_text(
        "samples_per_chirp = 64\nchirps_per_cycle = 3\nnum_channels = 4\nsample_rate_hz = 10e6\n"
    )
    out = tmp_path / "rec.mcap"
    args = ["record", str(src), "-o", str(out), "--config", str(toml)]
    code, stdout, stderr = _run(*args, "--axes", "frame,sample,chirp,channel", "--units", "codes")
    assert code == 0, stderr
    assert "2 cycles of (N, K, S) = (3, 4, 64) from array" in stdout
    assert "field of view" not in stdout
    with open_recording(out) as rec:
        assert rec.config.field_of_view_deg is None  # an array: the unambiguous region
        assert rec.config.array_model_error_db is None  # an array TOML that says nothing
        got = np.stack([c.adc for c in rec.cycles()]) * 32768
    np.testing.assert_array_equal(got, codes.transpose(0, 2, 3, 1))
    code, _, stderr = _run(*args, "--axes", "frame,sample,chirp", "--force")
    assert code == 2 and "missing axis 'channel'" in stderr


def test_mirror_flag_reverses_stored_channels(tmp_path: Path) -> None:
    import numpy as np

    raw, cfg = _capture(tmp_path, TiSetup(device="xwr16xx", chirp_tx=(0, 1)))
    plain, mirrored = tmp_path / "plain.mcap", tmp_path / "mirrored.mcap"
    code, stdout, stderr = _run("record", str(raw), "-o", str(plain), "--config", str(cfg))
    assert code == 0, stderr
    assert "mirrored" not in stdout
    args = ["record", str(raw), "-o", str(mirrored), "--config", str(cfg), "--mirror"]
    code, stdout, stderr = _run(*args)
    assert code == 0, stderr
    assert "channel order mirrored" in stdout
    with open_recording(plain) as a, open_recording(mirrored) as b:
        for ca, cb in zip(a.cycles(), b.cycles(), strict=True):
            np.testing.assert_array_equal(cb.adc, ca.adc[:, ::-1, :])


def test_mirror_flag_on_array_source(tmp_path: Path) -> None:
    import numpy as np

    codes = np.arange(2 * 3 * 4 * 64).reshape(2, 3, 4, 64) % 500 + 0j
    src = tmp_path / "cap.npy"
    np.save(src, codes)
    toml = tmp_path / "radar.toml"
    toml.write_text(
        "samples_per_chirp = 64\nchirps_per_cycle = 3\nnum_channels = 4\nsample_rate_hz = 10e6\n"
    )
    out = tmp_path / "rec.mcap"
    args = ["record", str(src), "-o", str(out), "--config", str(toml), "--units", "codes"]
    code, _, stderr = _run(*args, "--mirror")
    assert code == 0, stderr
    with open_recording(out) as rec:
        got = np.stack([c.adc for c in rec.cycles()]) * 32768
        assert rec.metadata["channel_order"] == "mirrored: stored channels reversed"
    np.testing.assert_array_equal(got, codes[:, :, ::-1, :])
