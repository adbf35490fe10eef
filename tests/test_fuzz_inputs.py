"""Seeded fuzz of the CLI's inputs (issue 12, "What must show"): TI captures and TOML files.

Mutants of a small valid DCA1000 capture (its mmWave SDK ``.cfg`` text and its ``.bin``
bytes), of a pipeline TOML (``process``), a scenario TOML (``simulate``) and an array radar
TOML (``record --from array``) run through the real CLI in a subprocess under a memory limit
(``RLIMIT_AS``) and a wall-clock timeout. For every mutant:

- no ``Traceback`` and no ``internal error`` on stderr, no hang, no MemoryError blow-up;
- exit code 0, 1 or 2; every stderr line is ``radarcli: error: ...`` or
  ``radarcli: warning: ...``, exactly one error line on a non-zero exit and none on exit 0;
- exit 0 only with the output present and readable (the reader API, or h5py for HDF5); a
  damaged ``.bin`` read to exit 0 has the undamaged cycle count or a warning;
- nothing at the output path after a non-zero exit, and no ``.part`` temporary in the
  output folder after any exit.

Each mutant has its own seed (``np.random.default_rng(seed)``); a failure prints the kind,
the seed, what was mutated and the command, and :func:`make_mutant` rebuilds it. Run with
``-s`` to see the outcome counts. The larger run (``@pytest.mark.slow``) runs only when
``RADARCLI_FUZZ_SCALE`` is set: that many times the default counts, e.g.
``RADARCLI_FUZZ_SCALE=10 pytest -s -m slow tests/test_fuzz_inputs.py``.

Bugs the fuzz found are kept at the end as regression tests with minimal inputs (strict
xfails while unfixed, their larger-run seeds in ``KNOWN_BAD``).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import resource
import subprocess
import sys
import tomllib
import warnings
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from radarcli import cli
from radarcli.io.recording import open_recording

sys.path.insert(0, str(Path(__file__).parent / "capture"))
from _capture_synth import TiSetup, pack, simulate_frames

# tests/conftest.py by its path: in a whole-suite run the module name "conftest" is taken by
# the last conftest pytest imported (e.g. tests/process/conftest.py).
_spec = importlib.util.spec_from_file_location(
    "_radarcli_tests_conftest", Path(__file__).parent / "conftest.py"
)
assert _spec is not None and _spec.loader is not None
_conftest = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = _conftest  # its dataclasses look their module up
_spec.loader.exec_module(_conftest)
write_synthetic_recording = _conftest.write_synthetic_recording

MEMORY_LIMIT_BYTES = 1536 * 1024 * 1024  # 1.5 GiB of address space per run
TIMEOUT_S = 40.0
WORKERS = 2

#: mutants per kind in the default run (370 in all, about 60 s on 2 cores)
DEFAULT_COUNTS = {"cfg": 120, "bin": 100, "pipeline": 50, "scenario": 50, "radar": 50}
#: seed bases, so a seed names its kind too
SEED_BASE = {
    "cfg": 100_000,
    "bin": 200_000,
    "pipeline": 300_000,
    "scenario": 400_000,
    "radar": 500_000,
}

#: (kind, seed) of mutants that hit a known, unfixed bug (each with its own xfail test below).
#: The four the fuzz found first (larger-run seeds 300149, 300194, 400134/400219/400237,
#: 400174) are fixed; their minimal inputs are the regression tests at the end.
KNOWN_BAD: dict[tuple[str, int], str] = {}

SETUP = TiSetup(samples=32, loops=3, frames=3)
ARRAY_SHAPE = (2, 3, 4, 32)  # frame, chirp, channel, sample
RADAR_TOML = """\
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
PIPELINE_TOML = """\
preset = "proposed"
alpha = 0.8
sources = "mdl"
window = "hann"
azimuth_min_deg = -20.0
azimuth_max_deg = 20.0
azimuth_step_deg = 0.5
spatial_smoothing = 0

[detection]
cfar = "os"
pfa = 1e-6
alpha = 0.9
training_cells = 12
guard_cells = 2
max_detections = 64
min_range_m = 1.0
"""
SCENARIO_TOML = Path(cli.__file__).parent / "sim" / "scenarios" / "two-sources.toml"


# ---------------------------------------------------------------------------------------------
# the valid inputs


@dataclass(frozen=True)
class Base:
    """The undamaged inputs, in one folder shared by all mutants (read only)."""

    folder: Path
    cfg_text: str
    bin_bytes: bytes
    recording: Path
    array: Path


def make_base(folder: Path) -> Base:
    folder.mkdir(parents=True, exist_ok=True)
    frames = simulate_frames(SETUP, 5.0, 10.0, seed=1)
    rng = np.random.default_rng(7)
    codes = rng.integers(-3000, 3000, ARRAY_SHAPE) + 1j * rng.integers(-3000, 3000, ARRAY_SHAPE)
    array = folder / "frames.npy"
    np.save(array, codes.astype(np.complex64))
    recording = folder / "small.mcap"
    write_synthetic_recording(recording, cycles=4, seed=3)
    return Base(folder, SETUP.cfg_text(), pack(SETUP, frames), recording, array)


# ---------------------------------------------------------------------------------------------
# mutation operators

HOSTILE_NUMBERS = [
    "1e30", "99999999999999999999", "-1", "-0", "0", "1.5", "0.0001", "nan", "inf", "-inf",
    "abc", "0x10", "1e7", "1e8", "2147483648", "-99999", "65536", "", "1,2", "3e",
]  # fmt: skip


def _numeric_tokens(line: str) -> list[int]:
    out = []
    for i, tok in enumerate(line.split()):
        try:
            float(tok)
        except ValueError:
            continue
        out.append(i)
    return out


def mutate_cfg(text: str, rng: np.random.Generator) -> tuple[str, list[str]]:
    """1-3 line or token edits of an mmWave SDK .cfg text."""
    lines = text.splitlines()
    ops: list[str] = []
    for _ in range(int(rng.integers(1, 4))):
        op = str(rng.choice(["delete", "duplicate", "swap", "number", "number", "number",
                             "truncate", "garbage", "drop-token", "extra-token"]))  # fmt: skip
        if not lines:
            break
        i = int(rng.integers(len(lines)))
        if op == "delete":
            ops.append(f"delete line {i} {lines[i]!r}")
            del lines[i]
        elif op == "duplicate":
            ops.append(f"duplicate line {i} {lines[i]!r}")
            lines.insert(i, lines[i])
        elif op == "swap":
            j = int(rng.integers(len(lines)))
            ops.append(f"swap lines {i} and {j}")
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "number":
            cands = [k for k, ln in enumerate(lines) if _numeric_tokens(ln)]
            if not cands:
                continue
            i = cands[int(rng.integers(len(cands)))]
            toks = lines[i].split()
            t = _numeric_tokens(lines[i])[int(rng.integers(len(_numeric_tokens(lines[i]))))]
            new = str(rng.choice(HOSTILE_NUMBERS))
            ops.append(f"line {i} token {t}: {toks[t]!r} -> {new!r}")
            toks[t] = new
            lines[i] = " ".join(toks)
        elif op == "truncate":
            joined = "\n".join(lines)
            cut = int(rng.integers(len(joined) + 1))
            ops.append(f"truncate at char {cut}")
            lines = joined[:cut].splitlines()
        elif op == "garbage":
            g = str(rng.choice(["chirpCfg", "frameCfg", "profileCfg", "%%%", "\x00\x01",
                                "channelCfg 15 7 0 9 9", "adcCfg 2 2", "dfeDataOutputMode 3",
                                "frameCfg 0 1 3 0 40 1 0",
                                "chirpCfg 0 1000000 0 0 0 0 0 1"]))  # fmt: skip
            ops.append(f"insert {g!r} at line {i}")
            lines.insert(i, g)
        elif op == "drop-token":
            toks = lines[i].split()
            if len(toks) > 1:
                k = int(rng.integers(1, len(toks)))
                ops.append(f"line {i}: drop token {k} {toks[k]!r}")
                del toks[k]
                lines[i] = " ".join(toks)
        else:
            ops.append(f"line {i}: extra token")
            lines[i] += " 7"
    return "\n".join(lines) + "\n", ops


def mutate_bin(data: bytes, rng: np.random.Generator) -> tuple[bytes, list[str]]:
    """Truncate, flip bytes, append garbage, or replace the head by a foreign magic number."""
    buf = bytearray(data)
    ops: list[str] = []
    for _ in range(int(rng.integers(1, 3))):
        op = str(rng.choice(["truncate", "truncate", "flip", "flip", "append", "zero", "magic"]))
        if op == "truncate":
            cut = int(rng.integers(len(buf) + 1))
            ops.append(f"truncate at byte {cut} of {len(buf)}")
            del buf[cut:]
        elif op == "flip" and buf:
            n = int(rng.integers(1, 40))
            pos = rng.integers(len(buf), size=n)
            for p in pos:
                buf[int(p)] = int(rng.integers(256))
            ops.append(f"{n} random bytes")
        elif op == "append":
            n = int(rng.choice([1, 2, 3, 100, 3071, 3072, 3073, 10_000]))
            buf += rng.integers(256, size=n, dtype=np.uint8).tobytes()
            ops.append(f"append {n} random bytes")
        elif op == "zero":
            ops.append("all zeros")
            buf = bytearray(len(buf))
        elif op == "magic":
            m = bytes(rng.choice([b"\x89MCAP0\r\n", b"\xd4\xc3\xb2\xa1\x02\x00\x04\x00",
                                  b"\x0a\x0d\x0d\x0a", b"\x93NUMPY", b"PK\x03\x04",
                                  b"\x89HDF\r\n\x1a\n"]))  # fmt: skip
            buf[: len(m)] = m
            ops.append(f"head {m!r}")
    return bytes(buf), ops


def toml_value(v: Any) -> str:
    """``v`` as an inline TOML value (tables inline, so nesting needs no headers)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(doc: dict[str, Any]) -> str:
    return "".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in doc.items())


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path (dict keys and list indices) in ``doc``."""
    out: list[tuple[Any, ...]] = []
    items = (
        doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else []
    )
    for k, v in items:
        out.append((*prefix, k))
        out.extend(_paths(v, (*prefix, k)))
    return out


def _get(doc: Any, path: tuple[Any, ...]) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _nest(depth: int) -> Any:
    v: Any = 1
    for _ in range(depth):
        v = [v]
    return v


def hostile_value(rng: np.random.Generator) -> Any:
    choices: list[Any] = [
        "x", "", "proposed", "both", "mdl", 0, 1, -1, 2, 7, 2**31, 2**63 - 1, -(2**63),
        10**6, 0.0, -0.0, 0.5, -1.5, 1e-300, 1e300, 1.7e308, math.nan, math.inf, -math.inf,
        True, False, [], [1, 2], [1.0, "a"], {}, {"a": 1}, "ÿ\u00e9\u2028",
    ]  # fmt: skip
    return choices[int(rng.integers(len(choices)))]


def mutate_toml(text: str, rng: np.random.Generator) -> tuple[bytes, list[str]]:
    """Structural edits of the parsed document (re-serialized) or raw byte edits."""
    doc = tomllib.loads(text)
    ops: list[str] = []
    structural = rng.random() < 0.75
    if structural:
        for _ in range(int(rng.integers(1, 4))):
            paths = _paths(doc)
            op = str(rng.choice(["delete", "type", "type", "scale", "scale", "nest", "unknown"]))
            if op == "scale":  # a number of the right type, but extreme
                paths = [p for p in paths if _is_number(_get(doc, p))]
            path = paths[int(rng.integers(len(paths)))] if paths else ()
            if not path:
                break
            parent: Any = doc
            for k in path[:-1]:
                parent = parent[k]
            last = path[-1]
            if op == "delete":
                ops.append(f"delete {path}")
                del parent[last]
            elif op == "type":
                v = hostile_value(rng)
                ops.append(f"{path} = {v!r}")
                parent[last] = v
            elif op == "scale":
                f = float(rng.choice([0.0, -1.0, 2.0, 10.0, 1e3, 1e6, 1e-3, 1e-9]))
                v = parent[last] * f
                v = int(v) if isinstance(parent[last], int) and f >= 1 else v
                ops.append(f"{path} = {v!r} (x {f:g})")
                parent[last] = v
            elif op == "nest":
                depth = int(rng.choice([2, 10, 100]))
                ops.append(f"{path} = array nested {depth} deep")
                parent[last] = _nest(depth)
            else:
                ops.append(f"unknown key next to {path}")
                if isinstance(parent, dict):
                    parent["bogus_key"] = 1
        return toml_text(doc).encode(), ops
    raw = bytearray(text.encode())
    op = str(rng.choice(["utf8", "truncate", "deep", "dup", "flip"]))
    if op == "utf8":
        p = int(rng.integers(len(raw) + 1))
        bad = bytes(rng.choice([b"\xff", b"\xc3", b"\xed\xa0\x80", b"\xe9t\xe9", b"\x00"]))
        raw[p:p] = bad
        ops.append(f"insert {bad!r} at byte {p}")
    elif op == "truncate":
        cut = int(rng.integers(len(raw) + 1))
        ops.append(f"truncate at byte {cut}")
        del raw[cut:]
    elif op == "deep":
        depth = int(rng.choice([500, 5000, 50_000]))
        opener = str(rng.choice(["[", "{a="]))
        closer = "]" if opener == "[" else "}"
        raw += f"deep = {opener * depth}1{closer * depth}\n".encode()
        ops.append(f"append deep = {opener!r} x {depth}")
    elif op == "dup":
        lines = raw.decode().splitlines(keepends=True)
        i = int(rng.integers(len(lines)))
        lines.insert(i, lines[i])
        raw = bytearray("".join(lines).encode())
        ops.append(f"duplicate line {i}")
    else:
        n = int(rng.integers(1, 10))
        for p in rng.integers(len(raw), size=n):
            raw[int(p)] = int(rng.integers(256))
        ops.append(f"{n} random bytes")
    return bytes(raw), ops


# ---------------------------------------------------------------------------------------------
# mutants and their runs


@dataclass(frozen=True)
class Mutant:
    kind: str
    seed: int
    ops: list[str]
    files: dict[str, bytes]  # written into the mutant's folder
    args: list[str]  # radarcli arguments; relative paths are in the mutant's folder
    output: str


def make_mutant(kind: str, seed: int, base: Base) -> Mutant:
    """The mutant of ``kind`` for ``seed``: deterministic, so a seed reproduces a failure."""
    rng = np.random.default_rng(seed)
    if kind == "cfg":
        text, ops = mutate_cfg(base.cfg_text, rng)
        files = {"capture.bin": base.bin_bytes, "profile.cfg": text.encode()}
        args = ["record", "capture.bin", "--config", "profile.cfg", "-o", "out.mcap"]
        if rng.random() < 0.5:  # else the family comes from "% Platform:" (maybe mutated away)
            args += ["--device", "xwr18xx"]
        return Mutant(kind, seed, ops, files, args, "out.mcap")
    if kind == "bin":
        data, ops = mutate_bin(base.bin_bytes, rng)
        files = {"capture.bin": data, "profile.cfg": base.cfg_text.encode()}
        args = ["record", "capture.bin", "--config", "profile.cfg", "-o", "out.mcap"]
        return Mutant(kind, seed, ops, files, args, "out.mcap")
    if kind == "pipeline":
        data, ops = mutate_toml(PIPELINE_TOML, rng)
        args = ["process", str(base.recording), "--pipeline", "p.toml", "-o", "out.h5"]
        return Mutant(kind, seed, ops, {"p.toml": data}, args, "out.h5")
    if kind == "scenario":
        data, ops = mutate_toml(SCENARIO_TOML.read_text(), rng)
        args = ["simulate", "s.toml", "-o", "out.mcap", "--cycles", "2"]
        return Mutant(kind, seed, ops, {"s.toml": data}, args, "out.mcap")
    if kind == "radar":
        data, ops = mutate_toml(RADAR_TOML, rng)
        args = ["record", str(base.array), "--from", "array", "--units", "codes",
                "--config", "r.toml", "-o", "out.mcap"]  # fmt: skip
        return Mutant(kind, seed, ops, {"r.toml": data}, args, "out.mcap")
    raise ValueError(kind)


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))


CLI = [sys.executable, "-c", "from radarcli.cli import main; main()"]


@dataclass
class Outcome:
    mutant: Mutant
    code: int | None
    stderr: str
    warnings: int = 0
    problems: list[str] = field(default_factory=list)

    def describe(self) -> str:
        m = self.mutant
        return (
            f"{m.kind} seed={m.seed} ops={m.ops}\n  cmd: radarcli {' '.join(m.args)}\n"
            f"  exit {self.code}; problems: {self.problems}\n  stderr: {self.stderr[-2000:]!r}"
        )


def _check_output(m: Mutant, out: Path) -> str | None:
    """None if ``out`` is a valid output, else what is wrong with it."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if out.suffix == ".h5":
                with h5py.File(out, "r") as f:
                    n = len(f["time"])
                return None if n == 4 else f"{n} cycles in the HDF5 output, 4 in the input"
            with open_recording(out) as rec:
                n = sum(1 for _ in rec.cycles())
            return None if n > 0 else "no cycles in the output"
    except Exception as err:  # any failure to read it is the finding
        return f"output unreadable: {type(err).__name__}: {err}"


def run_mutant(m: Mutant, folder: Path) -> Outcome:
    folder.mkdir(parents=True)
    for name, data in m.files.items():
        (folder / name).write_bytes(data)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "COLUMNS": "200"}
    try:
        proc = subprocess.run(
            [*CLI, *m.args], cwd=folder, env=env, capture_output=True, timeout=TIMEOUT_S,
            preexec_fn=_limit_memory, stdin=subprocess.DEVNULL,
        )  # fmt: skip
    except subprocess.TimeoutExpired as err:
        stderr = (err.stderr or b"").decode(errors="replace")
        return Outcome(m, None, stderr, problems=[f"hang: no exit within {TIMEOUT_S} s"])
    err_text = proc.stderr.decode(errors="replace")
    o = Outcome(m, proc.returncode, err_text)
    lines = err_text.splitlines()
    errors = [ln for ln in lines if ln.startswith("radarcli: error: ")]
    o.warnings = sum(ln.startswith("radarcli: warning:") for ln in lines)
    if "Traceback" in err_text:
        o.problems.append("traceback")
    if "internal error" in err_text:
        o.problems.append("internal error")
    if "MemoryError" in err_text or "out of memory" in err_text:
        o.problems.append("memory blow-up")
    stray = [
        ln
        for ln in lines
        if not ln.startswith(("radarcli: error: ", "radarcli: warning:"))
        # process reports a processed input on stderr: "IN -> OUT: 4 cycles, ..."
        and not (proc.returncode == 0 and re.fullmatch(r".* -> out\.h5: \d+ cycles, .*", ln))
    ]
    if stray:
        o.problems.append(f"{len(stray)} stderr line(s) neither error nor warning")
    out = folder / m.output
    if proc.returncode not in (0, 1, 2):
        o.problems.append(f"exit code {proc.returncode}")
    elif proc.returncode == 0:
        if errors:
            o.problems.append("error line on exit 0")
        if not out.exists():
            o.problems.append("exit 0 without output")
        else:
            bad = _check_output(m, out)
            if bad:
                o.problems.append(bad)
            if m.kind == "bin" and not o.warnings:
                with open_recording(out) as rec:
                    n = sum(1 for _ in rec.cycles())
                if n != SETUP.frames:
                    o.problems.append(f"{n} cycles of {SETUP.frames} without a warning")
    else:
        if len(errors) != 1:
            o.problems.append(f"{len(errors)} error lines on exit {proc.returncode}")
        if out.exists() or out.is_symlink():
            o.problems.append("output left behind after a failure")
    parts = [p.name for p in folder.iterdir() if p.name.endswith(".part")]
    if parts:
        o.problems.append(f"temporaries left: {parts}")
    return o


def fuzz(kind: str, count: int, base: Base, work: Path) -> list[Outcome]:
    seeds = [SEED_BASE[kind] + i for i in range(count)]
    seeds = [s for s in seeds if (kind, s) not in KNOWN_BAD]
    mutants = [make_mutant(kind, s, base) for s in seeds]
    with ThreadPoolExecutor(WORKERS) as pool:
        return list(pool.map(lambda m: run_mutant(m, work / f"{m.kind}-{m.seed}"), mutants))


def summary(kind: str, outcomes: list[Outcome], known: int = 0) -> str:
    codes = Counter("hang" if o.code is None else f"exit {o.code}" for o in outcomes)
    warned = sum(o.warnings > 0 for o in outcomes)
    failed = [o for o in outcomes if o.problems]
    parts = ", ".join(f"{k}: {codes[k]}" for k in sorted(codes))
    return (
        f"fuzz {kind}: {len(outcomes)} mutants; {parts}; with warnings: {warned}; "
        f"failures: {len(failed)}" + (f"; known bugs skipped: {known}" if known else "")
    )


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Base:
    return make_base(tmp_path_factory.mktemp("fuzz-base"))


def _fuzz_and_check(kind: str, count: int, base: Base, work: Path) -> None:
    outcomes = fuzz(kind, count, base, work)
    known = sum((kind, SEED_BASE[kind] + i) in KNOWN_BAD for i in range(count))
    print("\n" + summary(kind, outcomes, known))
    failed = [o for o in outcomes if o.problems]
    for o in failed:
        print("FAILED " + o.describe())
    assert not failed, "\n".join(o.describe() for o in failed)


def test_the_undamaged_inputs_pass(base: Base, tmp_path: Path) -> None:
    """The fuzz's starting points are valid: each command exits 0 with a valid output."""
    cases = [
        Mutant("cfg", -1, [],
               {"capture.bin": base.bin_bytes, "profile.cfg": base.cfg_text.encode()},
               ["record", "capture.bin", "--config", "profile.cfg", "-o", "out.mcap"], "out.mcap"),
        Mutant("pipeline", -1, [], {"p.toml": PIPELINE_TOML.encode()},
               ["process", str(base.recording), "--pipeline", "p.toml", "-o", "out.h5"], "out.h5"),
        Mutant("scenario", -1, [], {"s.toml": SCENARIO_TOML.read_bytes()},
               ["simulate", "s.toml", "-o", "out.mcap", "--cycles", "2"], "out.mcap"),
        Mutant("radar", -1, [], {"r.toml": RADAR_TOML.encode()},
               ["record", str(base.array), "--from", "array", "--units", "codes",
                "--config", "r.toml", "-o", "out.mcap"], "out.mcap"),
    ]  # fmt: skip
    for i, m in enumerate(cases):
        o = run_mutant(m, tmp_path / str(i))
        assert o.code == 0 and not o.problems and not o.warnings, o.describe()


@pytest.mark.parametrize("kind", list(DEFAULT_COUNTS))
def test_fuzz(kind: str, base: Base, tmp_path: Path) -> None:
    _fuzz_and_check(kind, DEFAULT_COUNTS[kind], base, tmp_path)


@pytest.mark.slow
@pytest.mark.skipif(
    "RADARCLI_FUZZ_SCALE" not in os.environ,
    reason="the larger fuzz run: set RADARCLI_FUZZ_SCALE (e.g. 10, about 10 min on 2 cores)",
)
@pytest.mark.parametrize("kind", list(DEFAULT_COUNTS))
def test_fuzz_large(kind: str, base: Base, tmp_path: Path) -> None:
    """The default run's mutants and RADARCLI_FUZZ_SCALE - 1 times as many more."""
    scale = int(os.environ["RADARCLI_FUZZ_SCALE"])
    _fuzz_and_check(kind, DEFAULT_COUNTS[kind] * scale, base, tmp_path)


# ---------------------------------------------------------------------------------------------
# bugs the fuzz found, fixed: minimal inputs (larger-run seeds in KNOWN_BAD's comment).


def _pipeline_case(base: Base, folder: Path, toml: str) -> Outcome:
    m = Mutant(
        "pipeline",
        -1,
        [toml],
        {"p.toml": toml.encode()},
        ["process", str(base.recording), "--pipeline", "p.toml", "-o", "out.h5"],
        "out.h5",
    )
    return run_mutant(m, folder)


def test_huge_training_cells_is_a_clean_error(base: Base, tmp_path: Path) -> None:
    toml = 'preset = "proposed"\n[detection]\ntraining_cells = 9223372036854775807\n'
    o = _pipeline_case(base, tmp_path / "case", toml)
    assert o.code == 2 and not o.problems, o.describe()


def test_huge_float_guard_cells_is_a_clean_error(base: Base, tmp_path: Path) -> None:
    toml = 'preset = "proposed"\n[detection]\nguard_cells = 1e30\n'
    o = _pipeline_case(base, tmp_path / "case", toml)
    assert o.code == 2 and not o.problems, o.describe()


def _scenario_case(folder: Path, old: str, new: str) -> Outcome:
    text = SCENARIO_TOML.read_text()
    assert old in text
    m = Mutant(
        "scenario",
        -1,
        [f"{old!r} -> {new!r}"],
        {"s.toml": text.replace(old, new).encode()},
        ["simulate", "s.toml", "-o", "out.mcap", "--cycles", "2"],
        "out.mcap",
    )
    return run_mutant(m, folder)


def test_simulate_refuses_what_the_reader_refuses(tmp_path: Path) -> None:
    o = _scenario_case(tmp_path / "case", "num_channels = 8\n", "num_channels = 1025\n")
    assert o.code in (1, 2) and not o.problems, o.describe()


def test_huge_snr_ref_db_is_a_clean_error(tmp_path: Path) -> None:
    o = _scenario_case(tmp_path / "case", "snr_ref_db = 30.0\n", "snr_ref_db = 3100.0\n")
    assert o.code in (1, 2) and not o.problems, o.describe()
