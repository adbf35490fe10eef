"""mmWave SDK .cfg and mmWave Studio JSON parsing, and the mapping to RadarConfig."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _capture_synth import TiSetup, studio_json

from radarcli.capture.devices import get_device
from radarcli.capture.studio import parse_studio_json
from radarcli.capture.tiparams import load_ti_config, parse_cfg, to_radar_config
from radarcli.errors import CaptureError
from radarcli.radar import SPEED_OF_LIGHT_MPS

# An xWR18xx configuration as TI's mmWave Demo Visualizer writes it (SDK 3.6).
VISUALIZER_CFG = """\
% ***************************************************************
% Created for SDK ver:03.06
% Created using Visualizer ver:3.6.0.0
% Frequency:77
% Platform:xWR18xx
% ***************************************************************
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 5 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
profileCfg 0 77 429 7 57.14 0 0 70 1 256 5209 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 4
frameCfg 0 1 16 0 100 1 0
lowPower 0 0
guiMonitor -1 1 1 0 0 0 1
cfarCfg -1 0 2 8 4 3 0 15 1
compRangeBiasAndRxChanPhase 0.0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0
sensorStart
"""


def _write(tmp_path: Path, text: str, name: str = "radar.cfg") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_visualizer_cfg_values_in_si_units(tmp_path: Path) -> None:
    prof = parse_cfg(_write(tmp_path, VISUALIZER_CFG))
    assert prof.platform == "xWR18xx"
    assert prof.rx_indices == (0, 1, 2, 3)
    assert prof.chirp_tx == (0, 2)  # TX1 then TX3
    assert prof.adc_format == "complex1x"
    assert prof.iq_order == "qi"  # SampleSwap 1
    assert prof.start_freq_hz == pytest.approx(77e9)
    assert prof.slope_hz_per_s == pytest.approx(70e12)
    assert prof.sample_rate_hz == pytest.approx(5.209e6)
    assert prof.idle_time_s == pytest.approx(429e-6)
    assert prof.ramp_end_time_s == pytest.approx(57.14e-6)
    assert prof.num_loops == 16 and prof.num_frames == 0
    assert prof.frame_period_s == pytest.approx(0.1)
    assert prof.bytes_per_frame == 16 * 2 * 4 * 256 * 2 * 2


def test_mapping_to_radar_config(tmp_path: Path) -> None:
    prof = parse_cfg(_write(tmp_path, VISUALIZER_CFG))
    cfg, array = to_radar_config(prof, get_device("xwr18xx"))
    assert cfg.carrier_hz == pytest.approx(77e9)
    assert cfg.bandwidth_hz == pytest.approx(70e12 * 57.14e-6)  # 4.0 GHz
    assert cfg.chirp_duration_s == pytest.approx(57.14e-6)
    assert cfg.chirp_period_s == pytest.approx(2 * (429e-6 + 57.14e-6))  # same-TX spacing
    assert cfg.chirps_per_cycle == 16 and cfg.num_channels == 8
    assert cfg.samples_per_chirp == 256 and cfg.adc_kind == "complex"
    assert cfg.adc_bits == 16 and cfg.adc_full_scale_v == 1.0
    assert cfg.element_spacing_wavelengths == 0.5
    assert cfg.field_of_view_deg == 60.0  # xWR1843BOOST antenna: about +-60 deg azimuth
    assert cfg.array_model_error_db == -10.0  # raw ADC: before the SDK's channel compensation
    assert cfg.azimuth_limit_deg == 60.0
    # range bin = c / (2 slope S / fs): 256 samples at 5.209 Msps and 70 MHz/us
    assert cfg.range_resolution_m == pytest.approx(
        SPEED_OF_LIGHT_MPS / (2 * 70e12 * 256 / 5.209e6), rel=1e-9
    )
    assert cfg.range_resolution_m == pytest.approx(0.0436, abs=1e-4)
    assert array.labels[:4] == ("TX1/RX1", "TX1/RX2", "TX1/RX3", "TX1/RX4")
    assert array.labels[4:] == ("TX3/RX1", "TX3/RX2", "TX3/RX3", "TX3/RX4")


def test_unrelated_and_unknown_commands_are_ignored(tmp_path: Path) -> None:
    text = VISUALIZER_CFG.replace("lowPower 0 0", "someFutureCommand 1 2 3\nlowPower 0 0")
    assert parse_cfg(_write(tmp_path, text)).num_loops == 16


@pytest.mark.parametrize(
    ("edit", "expect"),
    [
        (("frameCfg 0 1 16 0 100 1 0\n", ""), "missing command 'frameCfg'"),
        (("channelCfg 15 5 0\n", ""), "missing command 'channelCfg'"),
        (
            ("profileCfg 0 77 429 7 57.14 0 0 70 1 256 5209 0 0 30", "profileCfg 0 77 429 7"),
            "line 13: profileCfg: expected 14 arguments",
        ),
        (("frameCfg 0 1 16 0 100 1 0", "frameCfg 0 1 sixteen 0 100 1 0"), "line 16: frameCfg"),
        (("adcCfg 2 1", "adcCfg 1 1"), "numADCBits = 1 (14-bit) is unsupported"),
        (("adcCfg 2 1", "adcCfg 2 3"), "adcOutputFmt = 3 is unsupported"),
        (("adcbufCfg -1 0 1 1 1", "adcbufCfg -1 1 1 1 1"), "contradicts adcCfg line 11"),
        (("chirpCfg 1 1 0 0 0 0 0 4", "chirpCfg 1 1 0 0 0 0 0 5"), "line 15: chirpCfg"),
        (("dfeDataOutputMode 1", "dfeDataOutputMode 3"), "line 9: dfeDataOutputMode"),
        (("frameCfg 0 1 16", "frameCfg 0 2 16"), "chirp 2 of the frame has no chirpCfg"),
        (("frameCfg 0 1 16", "frameCfg 0 1 0"), "numLoops = 0"),
    ],
)
def test_bad_cfg_names_file_command_and_line(
    tmp_path: Path, edit: tuple[str, str], expect: str
) -> None:
    path = _write(tmp_path, VISUALIZER_CFG.replace(*edit))
    with pytest.raises(CaptureError) as info:
        parse_cfg(path)
    msg = str(info.value)
    assert str(path) in msg
    assert expect in msg
    assert "\n" not in msg


def test_numbers_violating_radar_config_are_reported(tmp_path: Path) -> None:
    # 256 samples at 2 Msps take 128 us, longer than the 57.14 us ramp
    text = VISUALIZER_CFG.replace("256 5209", "256 2000")
    prof = parse_cfg(_write(tmp_path, text))
    with pytest.raises(CaptureError, match=r"samples_per_chirp.*rampEndTime"):
        to_radar_config(prof, get_device("xwr18xx"))


def test_studio_json_matches_equivalent_cfg(tmp_path: Path) -> None:
    setup = TiSetup(device="xwr14xx", chirp_tx=(0, 2, 1), platform="xWR14xx")
    from_cfg = parse_cfg(_write(tmp_path, setup.cfg_text()))
    path = tmp_path / "setup.mmwave.json"
    path.write_text(json.dumps(studio_json(setup)))
    from_json = load_ti_config(path)
    assert from_json.platform is None
    for name in (
        "rx_mask",
        "tx_mask",
        "adc_format",
        "iq_order",
        "start_freq_hz",
        "slope_hz_per_s",
        "sample_rate_hz",
        "idle_time_s",
        "ramp_end_time_s",
        "samples_per_chirp",
        "chirp_tx",
        "num_loops",
        "num_frames",
        "frame_period_s",
    ):
        assert getattr(from_json, name) == pytest.approx(getattr(from_cfg, name)), name
    path.write_text(json.dumps(studio_json(setup, iq_swap=1)))
    assert parse_studio_json(path).iq_order == "qi"
    device = get_device("xwr14xx")
    assert to_radar_config(from_json, device)[0] == to_radar_config(from_cfg, device)[0]
    assert to_radar_config(from_json, device)[0].field_of_view_deg == 60.0


def test_studio_json_missing_field_names_its_path(tmp_path: Path) -> None:
    doc = studio_json(TiSetup())
    del doc["mmWaveDevices"][0]["rfConfig"]["rlFrameCfg_t"]["numLoops"]  # type: ignore[index]
    path = tmp_path / "setup.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(CaptureError, match=r"missing field 'mmWaveDevices\.0\.rfConfig"):
        parse_studio_json(path)
    path.write_text("{not json")
    with pytest.raises(CaptureError, match="not valid JSON"):
        parse_studio_json(path)
