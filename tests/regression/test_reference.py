"""Bit-identity of the paper scenes against the reference made before a refactoring.

The reference (``reference.json``: hashes of every ADC cycle, truth, image, detected
bins, waves and tracks; ``reference_targets.npz``: every target list) is made by
``make_reference.py``. After a deliberate numeric change, remake it with one command
from the repository root and commit the two files::

    .venv/bin/python -m tests.regression.make_reference
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.regression.make_reference import JSON_PATH, NPZ_PATH, compute


@pytest.fixture(scope="module")
def current(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, Any]]:
    return compute(Path(tmp_path_factory.mktemp("reference")))


def test_hashes_are_bit_identical(current: tuple[dict[str, Any], dict[str, Any]]) -> None:
    reference = json.loads(JSON_PATH.read_text())
    hashes = current[0]
    assert sorted(hashes) == sorted(reference)
    for scene, entry in reference.items():
        for key, value in entry.items():
            if isinstance(value, dict):
                for what, per_cycle in value.items():
                    got = hashes[scene][key][what]
                    bad = [i for i, (a, b) in enumerate(zip(got, per_cycle, strict=True)) if a != b]
                    assert not bad, f"{scene} {key} {what}: cycles {bad[:10]} differ"
            else:
                assert hashes[scene][key] == value, f"{scene} {key} differs"


def test_target_lists_are_bit_identical(current: tuple[dict[str, Any], dict[str, Any]]) -> None:
    arrays = current[1]
    with np.load(NPZ_PATH) as ref:
        assert sorted(ref.files) == sorted(arrays)
        for key in ref.files:
            got, want = arrays[key], ref[key]
            assert got.dtype == want.dtype, key
            assert got.tobytes() == want.tobytes(), key
