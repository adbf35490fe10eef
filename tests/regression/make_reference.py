"""The regression oracle: the paper scenes' target lists and image hashes, made once.

Run from the repository root to (re)make the reference after a deliberate numeric change::

    .venv/bin/python -m tests.regression.make_reference

It simulates side-by-side, two-sources, overtake and highway (seed 0, as the README's
recording tables; each scene's own cycle count, highway 60), processes each with the
proposed and conventional presets and writes

- ``reference.json``: per scene, the sha256 of every cycle's ADC and truth, and per
  preset the sha256 of every cycle's image (float64 bytes), detected bins, waves and
  tracks;
- ``reference_targets.npz``: every target list (the fields of ``TargetList``,
  concatenated over the cycles), keyed ``<scene>/<preset>/<field>``, and every track
  list, keyed ``<scene>/<preset>/tracks/<field>``;
- under ``"platform"`` in the JSON, the machine it was made on (:func:`platform_id`).

``test_reference.py`` recomputes both and asserts bit-identity on that platform. The
simulated ADC and truth are bit-identical on any machine; the processing is not: the
BLAS kernels and NumPy's SIMD loops differ between CPUs (measured: an AMD EPYC against
the Intel Xeon the reference was first made on gives target azimuths 1e-5 to 7e-4 deg
apart and two highway targets of 825 that cross a threshold), so on another platform
the test compares the targets and tracks within tolerances instead (see there).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import tempfile
from pathlib import Path
from typing import Any

# One BLAS thread, as the CLI and the test suite run (more may change the last bits).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np

from radarcli.io.recording import open_recording
from radarcli.pipeline import Pipeline
from radarcli.pipeline_config import preset
from radarcli.process import run_pipeline
from radarcli.products import TARGET_FIELDS, TRACK_FIELDS
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario

HERE = Path(__file__).parent
JSON_PATH = HERE / "reference.json"
NPZ_PATH = HERE / "reference_targets.npz"
#: (scene, cycles, seed)
SCENES = (("side-by-side", 40, 0), ("two-sources", 30, 0), ("overtake", 200, 0), ("highway", 60, 0))
PRESETS = ("proposed", "conventional")
#: Hex digits kept of each sha256 (64 bits: no chance collision; the JSON stays small).
DIGITS = 16


def platform_id() -> dict[str, str]:
    """What decides the last bits of the processing: CPU, NumPy, SciPy and their BLAS."""
    import scipy

    model = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            model = next(
                (ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), model
            )
    except OSError:
        pass
    blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
    return {
        "machine": platform.machine(),
        "cpu": model,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "blas": f"{blas.get('name')} {blas.get('version')}",
    }


def sha(array: Any, dtype: Any = None) -> str:
    """sha256 of an array's bytes (as ``dtype`` if given), C order."""
    a = np.ascontiguousarray(np.asarray(array) if dtype is None else np.asarray(array, dtype))
    return hashlib.sha256(a.tobytes()).hexdigest()[:DIGITS]


def _truth_hash(truth: Any) -> str:
    rows = [
        (o.object_id, o.x_m, o.y_m, o.range_m, o.azimuth_deg, o.radial_velocity_mps) for o in truth
    ]
    return hashlib.sha256(repr(rows).encode()).hexdigest()[:DIGITS]


def _tracks_hash(tracks: Any) -> str:
    h = hashlib.sha256()
    for name in TRACK_FIELDS:
        h.update(np.ascontiguousarray(getattr(tracks, name)).tobytes())
    return h.hexdigest()[:DIGITS]


def _process(path: Path, name: str) -> tuple[dict[str, list[str]], dict[str, np.ndarray]]:
    hashes: dict[str, list[str]] = {
        k: [] for k in ("image", "detected_bins", "num_sources", "tracks")
    }
    blocks: dict[str, list[np.ndarray]] = {f: [] for f in TARGET_FIELDS}
    blocks.update({f"tracks/{f}": [] for f in TRACK_FIELDS})
    with open_recording(path) as rec:
        pipeline = Pipeline(rec.config, preset(name), image=True)
        for result, _truth, _state in run_pipeline(pipeline, rec.cycles(truth=True)):
            hashes["image"].append(sha(result.image_db, np.float64))
            hashes["detected_bins"].append(sha(result.detected_bins, np.int64))
            hashes["num_sources"].append(sha(result.num_sources, np.int64))
            hashes["tracks"].append(_tracks_hash(result.tracks))
            for f in TARGET_FIELDS:
                blocks[f].append(np.asarray(getattr(result.targets, f)))
            for f in TRACK_FIELDS:
                blocks[f"tracks/{f}"].append(np.asarray(getattr(result.tracks, f)))
    return hashes, {f: np.concatenate(b) for f, b in blocks.items()}


def compute(tmp: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The reference of the current code: (hashes, target arrays)."""
    out: dict[str, Any] = {}
    arrays: dict[str, np.ndarray] = {}
    for scene, cycles, seed in SCENES:
        path = tmp / f"{scene}.mcap"
        simulate_to_file(load_scenario(scene), path, cycles=cycles, seed=seed)
        entry: dict[str, Any] = {"cycles": cycles, "seed": seed, "adc": [], "truth": []}
        with open_recording(path) as rec:
            for cyc in rec.cycles(truth=True):
                entry["adc"].append(sha(cyc.adc))
                entry["truth"].append(_truth_hash(cyc.truth))
        for name in PRESETS:
            entry[name], targets = _process(path, name)
            arrays.update({f"{scene}/{name}/{f}": a for f, a in targets.items()})
        out[scene] = entry
    return out, arrays


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        hashes, arrays = compute(Path(tmp))
    hashes["platform"] = platform_id()
    JSON_PATH.write_text(json.dumps(hashes, indent=0, sort_keys=True) + "\n")
    np.savez_compressed(NPZ_PATH, **arrays)
    print(f"wrote {JSON_PATH} and {NPZ_PATH}")


if __name__ == "__main__":
    main()
