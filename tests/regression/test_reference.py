"""The paper scenes against the reference made before a refactoring.

The reference (``reference.json``: hashes of every ADC cycle, truth, image, detected
bins, waves and tracks, and the platform it was made on; ``reference_targets.npz``:
every target list and track list) is made by ``make_reference.py``. After a deliberate
numeric change, remake it with one command from the repository root and commit the two
files::

    .venv/bin/python -m tests.regression.make_reference

On the platform of the reference (same CPU model, NumPy, SciPy and BLAS) everything is
asserted bit for bit. Elsewhere the simulated ADC and truth still are (they are
bit-identical on any machine), and the processing's targets and tracks are compared
within tolerances a refactoring must also meet: the BLAS kernels and SIMD loops of
another CPU move the last bits of float32 arithmetic, which moves target azimuths by
up to about 1e-3 deg and lets a target at its threshold appear or vanish.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.regression.make_reference import JSON_PATH, NPZ_PATH, compute, platform_id

REFERENCE = json.loads(JSON_PATH.read_text())
#: ``RADARCLI_ORACLE_TOLERANCE=1`` runs the other platform's tests here (to try them).
SAME_PLATFORM = REFERENCE.get("platform") == platform_id() and not os.environ.get(
    "RADARCLI_ORACLE_TOLERANCE"
)
SCENES = {k: v for k, v in REFERENCE.items() if k != "platform"}

#: Another platform: what a matched target may differ by (m, deg, dB), the fraction of
#: reference targets that must be matched, and the target count's allowed change.
#: Measured between an AMD EPYC and the Intel Xeon of the first reference: every target
#: matched within (0.01 m, 0.05 deg) but one of two-sources (0.1 dB, 0.03 deg apart in
#: warm-up cycle 5), except highway with the proposed preset: 0.85 matched (0.89
#: without the power bound; 825 against 823 targets). There the guard rails' many
#: waves leave the order rule and the peak search near ties, and a decision flipped in
#: one cycle carries on through the time average; its bound is the measured fraction
#: with a margin.
TOLERANCE = {"range": 0.05, "azimuth": 0.2, "power": 1.0}
MATCHED = {"highway/proposed": 0.80}
MATCHED_DEFAULT = 0.99
COUNT = 0.005
#: Another platform: the fraction of cycles whose confirmed-track count must be equal,
#: and how far (m) a confirmed track may be from the reference's nearest one (scenes
#: whose targets match at MATCHED_DEFAULT: the others' tracks follow their targets).
TRACK_CYCLES = 0.95
TRACK_M = 0.25


@pytest.fixture(scope="module")
def current(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, Any]]:
    return compute(Path(tmp_path_factory.mktemp("reference")))


def _differing(got: list[str], want: list[str]) -> list[int]:
    return [i for i, (a, b) in enumerate(zip(got, want, strict=True)) if a != b]


def test_simulation_is_bit_identical(current: tuple[dict[str, Any], dict[str, Any]]) -> None:
    hashes = current[0]
    assert sorted(hashes) == sorted(SCENES)
    for scene, entry in SCENES.items():
        for key in ("adc", "truth", "cycles", "seed"):
            got, want = hashes[scene][key], entry[key]
            if isinstance(want, list):
                bad = _differing(got, want)
                assert not bad, f"{scene} {key}: cycles {bad[:10]} differ"
            else:
                assert got == want, f"{scene} {key} differs"


@pytest.mark.skipif(not SAME_PLATFORM, reason="another platform: see the tolerance tests")
def test_processing_is_bit_identical(current: tuple[dict[str, Any], dict[str, Any]]) -> None:
    hashes, arrays = current
    for scene, entry in SCENES.items():
        for key, value in entry.items():
            if isinstance(value, dict):
                for what, per_cycle in value.items():
                    bad = _differing(hashes[scene][key][what], per_cycle)
                    assert not bad, f"{scene} {key} {what}: cycles {bad[:10]} differ"
    with np.load(NPZ_PATH) as ref:
        assert sorted(ref.files) == sorted(arrays)
        for key in ref.files:
            got, want = arrays[key], ref[key]
            assert got.dtype == want.dtype, key
            assert got.tobytes() == want.tobytes(), key


def _per_cycle(a: dict[str, np.ndarray], cycle: int) -> dict[str, np.ndarray]:
    sel = a["cycle"] == cycle
    return {k: v[sel] for k, v in a.items()}


def _matched_targets(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> tuple[int, int]:
    """(reference targets matched within TOLERANCE, reference targets), over all cycles."""
    matched = 0
    for cycle in np.unique(want["cycle"]):
        g, w = _per_cycle(got, cycle), _per_cycle(want, cycle)
        if not g["range"].size:
            continue
        for i in range(w["range"].size):
            d = {k: np.abs(g[k] - w[k][i]) for k in TOLERANCE}
            ok = np.logical_and.reduce([d[k] <= tol for k, tol in TOLERANCE.items()])
            matched += bool(ok.any())
    return matched, int(want["range"].size)


def _split(arrays: dict[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    return {
        k[len(prefix) :]: v
        for k, v in arrays.items()
        if k.startswith(prefix) and "/" not in k[len(prefix) :]
    }


def _reference_and_current(
    current: tuple[dict[str, Any], dict[str, Any]], prefix: str
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    with np.load(NPZ_PATH) as ref:
        return _split(dict(ref), prefix), _split(current[1], prefix)


other_platform = pytest.mark.skipif(SAME_PLATFORM, reason="same platform: asserted bit for bit")
each_run = pytest.mark.parametrize(
    ("scene", "preset"), [(s, p) for s in sorted(SCENES) for p in ("proposed", "conventional")]
)


@other_platform
@each_run
def test_targets_within_tolerance(
    current: tuple[dict[str, Any], dict[str, Any]], scene: str, preset: str
) -> None:
    want, got = _reference_and_current(current, f"{scene}/{preset}/")
    n_want, n_got = want["range"].size, got["range"].size
    assert abs(n_got - n_want) <= max(2, COUNT * n_want), (n_got, n_want)
    matched, total = _matched_targets(got, want)
    bound = MATCHED.get(f"{scene}/{preset}", MATCHED_DEFAULT)
    assert matched >= bound * total, f"{matched} of {total} targets matched"


@other_platform
@each_run
def test_tracks_within_tolerance(
    current: tuple[dict[str, Any], dict[str, Any]], scene: str, preset: str
) -> None:
    if f"{scene}/{preset}" in MATCHED:
        pytest.skip("targets compared at a lower bound: the tracks follow them")
    want, got = _reference_and_current(current, f"{scene}/{preset}/tracks/")
    cycles = np.unique(np.concatenate([want["cycle"], got["cycle"]]))
    same, near, total = 0, 0, 0
    for cycle in cycles:
        g, w = _per_cycle(got, cycle), _per_cycle(want, cycle)
        gc, wc = g["status"] == 1, w["status"] == 1
        same += int(gc.sum() == wc.sum())
        for x, y in zip(w["x"][wc], w["y"][wc], strict=True):
            total += 1
            near += bool(gc.any() and np.hypot(g["x"][gc] - x, g["y"][gc] - y).min() <= TRACK_M)
    assert same >= TRACK_CYCLES * cycles.size, f"{same} of {cycles.size} cycles"
    assert near >= TRACK_CYCLES * total, f"{near} of {total} confirmed tracks"
