"""The writers' one lifecycle: WriterClosedError outside the with block, nothing left on error."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radarcli.errors import WriterClosedError
from radarcli.io.hdf5_products import Hdf5ProductWriter
from radarcli.io.mcap_products import McapProductWriter
from radarcli.io.recording import RecordingWriter, open_recording
from radarcli.pipeline_config import PipelineConfig
from radarcli.products import CycleResult, TargetList
from radarcli.radar import RadarConfig


def _writer(cls: Any, path: Path) -> Any:
    return cls(
        path,
        range_m=np.arange(4.0),
        azimuth_deg=np.linspace(-10.0, 10.0, 5),
        radar_config=RadarConfig().to_dict(),
        pipeline_config=PipelineConfig().to_dict(),
        source="x.mcap",
        image=False,
    )


def _result() -> CycleResult:
    no = np.zeros(0, dtype=np.int64)
    return CycleResult(0, 0.0, None, TargetList.empty(), no, no, False)


@pytest.mark.parametrize("cls", [Hdf5ProductWriter, McapProductWriter])
def test_a_product_writer_refuses_a_write_outside_its_with_block(cls: Any, tmp_path: Path) -> None:
    writer = _writer(cls, tmp_path / "out.h5")
    with pytest.raises(WriterClosedError, match="outside the with block"):
        writer.write(_result())
    with writer:
        writer.write(_result())
    with pytest.raises(WriterClosedError):
        writer.write(_result())
    assert (tmp_path / "out.h5").exists()


@pytest.mark.parametrize("cls", [Hdf5ProductWriter, McapProductWriter])
def test_an_error_in_the_with_block_leaves_no_file(cls: Any, tmp_path: Path) -> None:
    with pytest.raises(ZeroDivisionError), _writer(cls, tmp_path / "out.h5") as out:
        out.write(_result())
        _ = 1 / 0
    assert list(tmp_path.iterdir()) == []


def test_a_recording_writer_refuses_a_write_outside_its_with_block(tmp_path: Path) -> None:
    writer = RecordingWriter(tmp_path / "r.mcap", RadarConfig())
    with pytest.raises(WriterClosedError, match="outside the with block"):
        writer.write_cycle(0, 0.0, np.zeros((3, 8, 256), np.complex64))


def test_a_recording_without_cycles_still_has_its_config(tmp_path: Path) -> None:
    with RecordingWriter(tmp_path / "r.mcap", RadarConfig(num_channels=4)):
        pass
    with open_recording(tmp_path / "r.mcap") as rec:
        assert rec.config.num_channels == 4 and list(rec.cycles()) == []


def test_truth_as_dict_has_every_number_as_a_float() -> None:
    """as_dict spells TRUTH_NUMBERS out (it runs per object per cycle): the same keys, in
    order, and floats for int inputs, as radarcli.GroundTruth has them."""
    from radarcli.products import TRUTH_NUMBERS, TruthObject

    d = TruthObject("car", 40, -2, 40.05, 3, 0).as_dict()
    assert list(d) == ["object_id", *TRUTH_NUMBERS]
    assert d == {"object_id": "car", "x_m": 40.0, "y_m": -2.0, "range_m": 40.05,
                 "azimuth_deg": 3.0, "radial_velocity_mps": 0.0}  # fmt: skip
    assert all(type(d[name]) is float for name in TRUTH_NUMBERS)
