"""Shared fixtures: small synthetic recordings written with RecordingWriter.

``make_recording(...)`` writes a seeded recording of random complex ADC noise
(plus ground truth) and returns a :class:`SyntheticRecording` with what was
written, so tests can compare what they read back. ``synthetic_recording`` is a
ready-made 12-cycle one.
"""

from __future__ import annotations

import os

# As the CLI does (radarcli/cli.py): one BLAS thread, set before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from radarcli.io.recording import RecordingWriter, TruthObject
from radarcli.radar import RadarConfig


def small_radar_config(**overrides: object) -> RadarConfig:
    """A small radar (N = 3 chirps, K = 4 channels, S = 32 samples, 12-bit complex ADC)."""
    fields: dict[str, object] = {
        "samples_per_chirp": 32,
        "num_channels": 4,
        "chirps_per_cycle": 3,
        "adc_bits": 12,
        "adc_full_scale_v": 1.0,
    }
    fields.update(overrides)
    return RadarConfig(**fields)  # type: ignore[arg-type]


@dataclass(frozen=True)
class SyntheticRecording:
    """What ``make_recording`` wrote.

    Attributes
    ----------
    path : Path
    config : RadarConfig
    indices : list[int]
        Cycle indices written, in order.
    times_s : list[float]
        Cycle times, s.
    adc : list[ndarray]
        The ``(N, K, S)`` volts passed to ``write_cycle`` (before quantization).
    truth : list[tuple[TruthObject, ...]] or None
    metadata : dict[str, str]
    """

    path: Path
    config: RadarConfig
    indices: list[int]
    times_s: list[float]
    adc: list[np.ndarray]
    truth: list[tuple[TruthObject, ...]] | None
    metadata: dict[str, str]


def write_synthetic_recording(
    path: Path,
    *,
    config: RadarConfig | None = None,
    cycles: int = 12,
    seed: int = 0,
    truth: bool = True,
    amplitude_v: float = 0.1,
    index_step: int = 1,
    sample_format: str | None = None,
    chunk_size_bytes: int = 1024 * 1024,
    extra_metadata: dict[str, str] | None = None,
) -> SyntheticRecording:
    """Write a seeded random recording; see the module docstring."""
    cfg = config or small_radar_config()
    rng = np.random.default_rng(seed)
    shape = (cfg.chirps_per_cycle, cfg.num_channels, cfg.samples_per_chirp)
    metadata = {"scenario": "synthetic-noise", "seed": str(seed), **(extra_metadata or {})}
    indices, times, adcs, truths = [], [], [], []
    with RecordingWriter(
        path,
        cfg,
        metadata=metadata,
        sample_format=sample_format,
        chunk_size_bytes=chunk_size_bytes,
    ) as writer:
        for c in range(cycles):
            index = c * index_step
            time_s = index * cfg.cycle_period_s
            if cfg.adc_kind == "complex":
                adc = amplitude_v * (rng.normal(size=shape) + 1j * rng.normal(size=shape))
                adc = adc.astype(np.complex64)
            else:
                adc = (amplitude_v * rng.normal(size=shape)).astype(np.float32)
            writer.write_cycle(index, time_s, adc)
            indices.append(index)
            times.append(time_s)
            adcs.append(adc)
            if truth:
                x_m, y_m = 50.0 - 0.5 * c, -3.5
                objs = (
                    TruthObject("vehicle1", 50.0, 0.0, 50.0, 0.0, 0.0),
                    TruthObject(
                        "vehicle2",
                        x_m,
                        y_m,
                        float(np.hypot(x_m, y_m)),
                        float(np.degrees(np.arctan2(y_m, x_m))),
                        -10.0,
                    ),
                )
                writer.write_truth(index, time_s, objs)
                truths.append(objs)
    meta = dict(metadata)
    return SyntheticRecording(path, cfg, indices, times, adcs, truths if truth else None, meta)


@pytest.fixture
def make_recording(tmp_path: Path) -> Callable[..., SyntheticRecording]:
    """Factory: ``make_recording(name="rec.mcap", **kwargs)`` -> SyntheticRecording."""
    counter = iter(range(10**6))

    def _make(name: str | None = None, **kwargs: object) -> SyntheticRecording:
        path = tmp_path / (name or f"rec{next(counter)}.mcap")
        return write_synthetic_recording(path, **kwargs)  # type: ignore[arg-type]

    return _make


@pytest.fixture
def synthetic_recording(make_recording: Callable[..., SyntheticRecording]) -> SyntheticRecording:
    """A 12-cycle recording with ground truth (small radar, 12-bit complex ADC)."""
    return make_recording("synthetic.mcap")


@pytest.fixture(scope="session")
def sbs_outputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 20-cycle side-by-side recording and its process outputs (tests/_process_outputs.py)."""
    from tests._process_outputs import make_sbs_outputs

    return make_sbs_outputs(tmp_path_factory.mktemp("sbs-outputs"))
