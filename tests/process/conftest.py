"""Recordings of the paper's scenes, simulated once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario

OPENRADAR = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "openradar-frames"


def _sim(tmp: Path, name: str, cycles: int, seed: int) -> Path:
    path = tmp / f"{name}.mcap"
    simulate_to_file(load_scenario(name), path, cycles=cycles, seed=seed)
    return path


@pytest.fixture(scope="session")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("scenes")
    return {
        "side-by-side": _sim(tmp, "side-by-side", 60, 11),
        "two-sources": _sim(tmp, "two-sources", 60, 12),
    }


@pytest.fixture(scope="session")
def ti_frame_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The real OpenRadar IWR frame (128 chirps, 8 virtual channels) as a recording, through
    ``record``'s array import (skipped when ../shared/data is absent)."""
    from radarcli.capture.arrays import ArrayOptions
    from radarcli.capture.convert import record_capture

    src = OPENRADAR / "tdm_mimo_2tx4rx_frame.npy"
    if not src.is_file():
        pytest.skip(f"real test data {src} not present (see ../shared/data/README.md)")
    tmp = tmp_path_factory.mktemp("ti-frame")
    toml = tmp / "ti.toml"
    toml.write_text(
        "carrier_hz = 77.42e9\nbandwidth_hz = 3.72e9\nchirp_duration_s = 62e-6\n"
        "chirp_period_s = 184e-6\nsample_rate_hz = 2.5e6\nsamples_per_chirp = 128\n"
        "chirps_per_cycle = 128\ncycle_period_s = 0.04\nnum_channels = 8\n"
        "field_of_view_deg = 60.0\n"
        "array_model_error_db = -10.0\n"
    )
    out = tmp / "ti.mcap"
    opts = ArrayOptions(axes="chirp,channel,sample", uint16_wrapped=True)
    record_capture([src], out, config_path=toml, array_options=opts)
    return out
