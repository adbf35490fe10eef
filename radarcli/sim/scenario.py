"""Scenarios: TOML files (format in docs/scenario-format.md) and the built-in ones.

A scenario is a radar configuration, a scene, and run defaults (cycles, seed). Every error
names the file, the line, the table and the key: ``file.toml:12: [[vehicle]] #2: key
'rcs_dbsm' = 'ten' is invalid: must be a number``.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from radarcli.checks import describe, int_in, is_int, is_real
from radarcli.errors import ConfigError, RadarcliError, ScenarioError, os_error_reason
from radarcli.io.mcap_codec import config_limit_problem
from radarcli.radar import FIELD_KINDS, RadarConfig
from radarcli.sim.scene import (
    AMPLITUDE_CODES,
    BOUNDS,
    MAX_POSITION_M,
    ConstantVelocity,
    GuardRail,
    LaneChange,
    ScatterPoint,
    Scene,
    Target,
    Trajectory,
    bound_limit,
    in_bounds,
)
from radarcli.sim.synth import DEFAULT_NOISE_DBFS

_BUILTIN_DIR = "scenarios"
#: Most cycles a run may have (a scenario's ``cycles``, ``simulate --cycles``).
MAX_CYCLES = 1_000_000


@dataclass(frozen=True)
class Scenario:
    """A runnable scenario.

    ``cycles`` and ``seed`` are the defaults of a run; ``noise_dbfs`` the thermal noise
    power relative to ADC full scale (dB); ``source`` where it came from (``builtin:<name>``
    or a file path); ``toml_text`` the TOML it was read from (attached to recordings).
    """

    name: str
    description: str
    radar: RadarConfig
    scene: Scene
    cycles: int = 40
    seed: int = 0
    noise_dbfs: float = DEFAULT_NOISE_DBFS
    source: str = ""
    toml_text: str | None = None


# ---- line lookup --------------------------------------------------------------------------
_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"']+)\s*\]\]?")


class _Lines:
    """Find the line (1-based) of a table header or of a key inside a table of a TOML text."""

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()
        self.headers: list[tuple[int, str]] = []  # (index into lines, table name)
        for i, line in enumerate(self.lines):
            m = _HEADER.match(line)
            if m:
                self.headers.append((i, m.group(2)))

    def _section(self, table: str | None, index: int) -> tuple[int, int]:
        """Line index range [start, stop) of the ``index``-th table called ``table``."""
        if table is None:
            stop = self.headers[0][0] if self.headers else len(self.lines)
            return 0, stop
        hits = [j for j, (_, name) in enumerate(self.headers) if name == table]
        if index >= len(hits):
            return 0, 0
        j = hits[index]
        start = self.headers[j][0]
        stop = self.headers[j + 1][0] if j + 1 < len(self.headers) else len(self.lines)
        return start, stop

    def find(self, table: str | None, index: int = 0, key: str | None = None) -> int | None:
        start, stop = self._section(table, index)
        if start == stop:
            return None
        if key is not None:
            pat = re.compile(rf"(^|[\s{{,]){re.escape(key)}\s*=")
            for i in range(start, stop):
                if pat.search(self.lines[i].split("#", 1)[0]):
                    return i + 1
        return start + 1 if table is not None else None


class _Ctx:
    """Error reporting for one table of a scenario file."""

    def __init__(self, source: str, lines: _Lines, table: str | None, index: int = 0) -> None:
        self.source, self.lines, self.table, self.index = source, lines, table, index
        if table is None:
            self.where = "top level"
        elif table in ("point", "vehicle", "guard_rail"):
            self.where = f"[[{table}]] #{index + 1}"
        else:
            self.where = f"[{table}]"

    def error(self, msg: str, key: str | None = None) -> ScenarioError:
        line = self.lines.find(self.table, self.index, key)
        loc = f"{self.source}:{line}" if line else self.source
        return ScenarioError(f"{loc}: {self.where}: {msg}")

    def invalid(self, key: str, value: Any, limit: str) -> ScenarioError:
        """``file:line: [table]: key 'k' = v is invalid: limit``, at the key's line."""
        return self.error(describe(key, value, limit, label=f"key {key!r}"), key)

    def located(self, err: RadarcliError, *, owner: bool = True) -> ScenarioError:
        """A field error of a lower layer (radar, scene) with this table's file and line;
        ``owner=False`` drops the lower layer's ``where:`` prefix (its :attr:`reason`)."""
        return self.error(str(err) if owner else (err.reason or str(err)), err.key)

    def keys(
        self, data: dict[str, Any], allowed: set[str], required: frozenset[str] = frozenset()
    ) -> None:
        for key in data:
            if key not in allowed:
                raise self.error(f"unknown key {key!r} (known: {', '.join(sorted(allowed))})", key)
        for key in sorted(required):
            if key not in data:
                raise self.error(f"missing required key {key!r}")

    def _get(
        self, data: dict[str, Any], key: str, default: Any, ok: Callable[[Any], bool], limit: str
    ) -> Any:
        """``data[key]`` checked by ``ok``; ``default`` when missing (None: required)."""
        if key not in data:
            if default is None:
                raise self.error(f"missing required key {key!r}")
            return default
        v = data[key]
        if not ok(v):
            raise self.invalid(key, v, limit)
        return v

    def num(self, data: dict[str, Any], key: str, default: float | None = None) -> float:
        """``data[key]``, a number; within its bound if the scene bounds ``key`` (BOUNDS)."""
        if key not in BOUNDS:
            return float(self._get(data, key, default, is_real, "must be a number"))

        def ok(v: Any) -> bool:
            return is_real(v) and in_bounds(key, v)

        return float(self._get(data, key, default, ok, bound_limit(key)))

    def int_(
        self, data: dict[str, Any], key: str, default: int, minimum: int, maximum: int | None = None
    ) -> int:
        v = data.get(key, default)
        if not int_in(minimum, math.inf if maximum is None else maximum)(v):
            want = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
            raise self.invalid(key, v, f"must be an integer {want}")
        return int(v)

    def str_(self, data: dict[str, Any], key: str, default: str | None = None) -> str:
        def ok(v: Any) -> bool:
            return isinstance(v, str) and bool(v)

        return str(self._get(data, key, default, ok, "must be a non-empty string"))

    def table_of(self, data: dict[str, Any], key: str, kind: type) -> Any:
        v = data.get(key, kind())
        if not isinstance(v, kind):
            what = "a table" if kind is dict else "an array of tables"
            raise self.error(f"key {key!r} must be {what}, got {v!r}", key)
        return v


# ---- sections -------------------------------------------------------------------------------
#: How a value of each kind of [radar] field is checked (kinds: radar.FIELD_KINDS).
_KIND_CHECKS = {"a number": is_real, "an integer": is_int, "a string": lambda v: isinstance(v, str)}


def _radar(ctx: _Ctx, data: dict[str, Any]) -> RadarConfig:
    ctx.keys(data, set(FIELD_KINDS))
    for key, value in data.items():
        kind = FIELD_KINDS[key]
        if not _KIND_CHECKS[kind](value):
            raise ctx.invalid(key, value, f"must be {kind}")
    try:
        radar = RadarConfig(**data)
    except ConfigError as err:
        raise ctx.error(err.reason or str(err), err.key) from None
    problem = config_limit_problem(radar, label="key")
    if problem is not None:  # refused by a recording: say so now, about this file
        dims = (problem[0], "samples_per_chirp", "num_channels", "chirps_per_cycle")
        raise ctx.error(problem[1], next((k for k in dims if k in data), None))
    return radar


def _amplitude(ctx: _Ctx, data: dict[str, Any], default: str) -> Any:
    v = ctx.str_(data, "amplitude", default)
    if v not in AMPLITUDE_CODES:
        raise ctx.invalid("amplitude", v, f"must be one of {', '.join(AMPLITUDE_CODES)}")
    return v


def _point(ctx: _Ctx, data: dict[str, Any]) -> Target:
    keys = {
        "id",
        "x_m",
        "y_m",
        "range_m",
        "azimuth_deg",
        "vx_mps",
        "vy_mps",
        "rcs_dbsm",
        "amplitude",
    }
    ctx.keys(data, keys, frozenset({"id"}))
    cart, polar = {"x_m", "y_m"} & set(data), {"range_m", "azimuth_deg"} & set(data)
    if (cart and polar) or not (cart or polar):
        raise ctx.error("give the position as either x_m and y_m, or range_m and azimuth_deg")
    if polar:
        r, az_deg = ctx.num(data, "range_m"), ctx.num(data, "azimuth_deg")
        if not 0 < r <= MAX_POSITION_M:
            raise ctx.invalid("range_m", r, f"must be in (0, {MAX_POSITION_M:g}] m")
        if not abs(az_deg) <= 180:
            raise ctx.invalid("azimuth_deg", az_deg, "must be in -180..180 deg")
        x, y = r * math.cos(math.radians(az_deg)), r * math.sin(math.radians(az_deg))
    else:
        x, y = ctx.num(data, "x_m"), ctx.num(data, "y_m")
    traj = ConstantVelocity(x, y, ctx.num(data, "vx_mps", 0.0), ctx.num(data, "vy_mps", 0.0))
    pts = (ScatterPoint(rcs_dbsm=ctx.num(data, "rcs_dbsm", 10.0)),)
    return Target(ctx.str_(data, "id"), traj, pts, _amplitude(ctx, data, "constant"))


def _vehicle(ctx: _Ctx, data: dict[str, Any]) -> Target:
    keys = {
        "id",
        "x_m",
        "y_m",
        "vx_mps",
        "vy_mps",
        "rcs_dbsm",
        "amplitude",
        "lane_change",
        "points",
        "min_gap_m",
    }
    ctx.keys(data, keys, frozenset({"id", "x_m", "y_m"}))
    x, y, vx = ctx.num(data, "x_m"), ctx.num(data, "y_m"), ctx.num(data, "vx_mps", 0.0)
    traj: Trajectory
    if "lane_change" in data:
        lc = ctx.table_of(data, "lane_change", dict)
        if "vy_mps" in data:
            raise ctx.error("vy_mps and lane_change exclude each other", "vy_mps")
        for key in lc:
            if key not in ("to_y_m", "start_s", "duration_s"):
                raise ctx.error(f"lane_change: unknown key {key!r}", key)
        traj = LaneChange(
            x, y, vx, ctx.num(lc, "to_y_m"), ctx.num(lc, "start_s"), ctx.num(lc, "duration_s")
        )
    else:
        traj = ConstantVelocity(x, y, vx, ctx.num(data, "vy_mps", 0.0))
    rcs = ctx.num(data, "rcs_dbsm", 10.0)
    pts: tuple[ScatterPoint, ...] = (ScatterPoint(rcs_dbsm=rcs),)
    if "points" in data:
        raw = ctx.table_of(data, "points", list)
        if not all(isinstance(p, dict) for p in raw):
            raise ctx.error(
                "key 'points' must be an array of tables {dx_m, dy_m, rcs_dbsm}", "points"
            )
        for p in raw:
            for key in p:
                if key not in ("dx_m", "dy_m", "rcs_dbsm"):
                    raise ctx.error(f"points: unknown key {key!r}", key)
        pts = tuple(
            ScatterPoint(
                ctx.num(p, "dx_m", 0.0), ctx.num(p, "dy_m", 0.0), ctx.num(p, "rcs_dbsm", rcs)
            )
            for p in raw
        )
    gap = ctx.num(data, "min_gap_m") if "min_gap_m" in data else None
    if gap is not None and not gap > 0:
        raise ctx.invalid("min_gap_m", gap, "must be > 0")
    return Target(
        ctx.str_(data, "id"), traj, pts, _amplitude(ctx, data, "per-cycle"), min_gap_m=gap
    )


def _rail(ctx: _Ctx, data: dict[str, Any]) -> GuardRail:
    keys = {"id", "y_m", "x_start_m", "x_end_m", "spacing_m", "rcs_dbsm", "amplitude"}
    ctx.keys(data, keys, frozenset({"id", "y_m", "x_start_m", "x_end_m"}))
    return GuardRail(
        ctx.str_(data, "id"),
        ctx.num(data, "y_m"),
        ctx.num(data, "x_start_m"),
        ctx.num(data, "x_end_m"),
        ctx.num(data, "spacing_m", 0.5),
        ctx.num(data, "rcs_dbsm", -10.0),
        _amplitude(ctx, data, "constant"),
    )


def _fov(ctx: _Ctx, data: dict[str, Any], default: float) -> float:
    fov_deg = ctx.num(data, "fov_deg", default)
    if not 0 < fov_deg <= 90:
        raise ctx.invalid("fov_deg", fov_deg, "must be in (0, 90]")
    return fov_deg


def _load_toml(text: str, source: str) -> dict[str, Any]:
    """The TOML document; a syntax error names the file and line."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        # tomllib gives the line only in its message (its lineno attribute is Python 3.14+)
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(err))
        loc = f"{source}:{m.group(1)}" if m else source
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(err))
        raise ScenarioError(f"{loc}: malformed TOML: {msg}") from None
    except (RecursionError, MemoryError):
        raise ScenarioError(f"{source}: malformed TOML: nested too deeply") from None


def _radar_and_fov(
    radar_ctx: _Ctx, radar_tbl: dict[str, Any], doc: dict[str, Any]
) -> tuple[RadarConfig, float]:
    """The [radar] configuration and the [scene] field of view (deg).

    [scene] fov_deg limits the echoes and is the recording's radar field_of_view_deg,
    unless [radar] sets field_of_view_deg itself (which is then the default of fov_deg).
    """
    scene_ctx = _Ctx(radar_ctx.source, radar_ctx.lines, "scene")
    scene_tbl = scene_ctx.table_of(doc, "scene", dict)
    scene_ctx.keys(scene_tbl, {"fov_deg"})
    if "field_of_view_deg" in radar_tbl:
        radar = _radar(radar_ctx, radar_tbl)
        return radar, _fov(scene_ctx, scene_tbl, float(radar.field_of_view_deg or 60.0))
    fov_deg = _fov(scene_ctx, scene_tbl, 60.0)
    return _radar(radar_ctx, radar_tbl | {"field_of_view_deg": fov_deg}), fov_deg


def _objects(
    doc: dict[str, Any], source: str, lines: _Lines, top: _Ctx
) -> tuple[list[Target], list[GuardRail]]:
    """The [[point]], [[vehicle]] and [[guard_rail]] tables; object ids must be unique."""
    targets: list[Target] = []
    rails: list[GuardRail] = []
    seen: dict[str, str] = {}
    for table in ("point", "vehicle", "guard_rail"):
        for i, entry in enumerate(top.table_of(doc, table, list)):
            ctx = _Ctx(source, lines, table, i)
            if not isinstance(entry, dict):
                raise ctx.error(f"must be a table, got {entry!r}")
            try:
                if table == "guard_rail":
                    rails.append(_rail(ctx, entry))
                else:
                    targets.append((_point if table == "point" else _vehicle)(ctx, entry))
            except ScenarioError as err:
                if str(err).startswith(source):
                    raise
                raise ctx.located(err) from None
            if table != "guard_rail":
                oid = targets[-1].object_id
                if oid in seen:
                    raise ctx.error(
                        f"object id {oid!r} is used more than once (also by {seen[oid]})", "id"
                    )
                seen[oid] = ctx.where
    return targets, rails


def parse_scenario(text: str, *, source: str, default_name: str) -> Scenario:
    """Parse and validate a scenario from TOML ``text``; ``source`` names it in errors."""
    doc = _load_toml(text, source)
    lines = _Lines(text)
    top = _Ctx(source, lines, None)
    tables = {"radar", "host", "scene", "point", "vehicle", "guard_rail"}
    top.keys(doc, {"name", "description", "cycles", "seed", "noise_dbfs"} | tables)
    radar_ctx = _Ctx(source, lines, "radar")
    radar_tbl = radar_ctx.table_of(doc, "radar", dict)
    host_ctx = _Ctx(source, lines, "host")
    host = host_ctx.table_of(doc, "host", dict)
    host_ctx.keys(host, {"speed_mps"})
    host_speed_mps = host_ctx.num(host, "speed_mps", 0.0)
    radar, fov_deg = _radar_and_fov(radar_ctx, radar_tbl, doc)
    targets, rails = _objects(doc, source, lines, top)
    try:
        scene = Scene(
            host_speed_mps=host_speed_mps,
            targets=tuple(targets),
            rails=tuple(rails),
            fov_deg=fov_deg,
        )
    except ScenarioError as err:  # the host's speed: the objects were checked above
        raise (host_ctx if err.key == "speed_mps" else top).located(err, owner=False) from None
    if not targets and not rails:
        raise top.error(
            "the scene is empty: add at least one [[point]], [[vehicle]] or [[guard_rail]]"
        )
    noise_dbfs = top.num(doc, "noise_dbfs", DEFAULT_NOISE_DBFS)
    if not -200.0 <= noise_dbfs <= -20.0:
        raise top.invalid("noise_dbfs", noise_dbfs, "must be in -200..-20")
    return Scenario(
        name=top.str_(doc, "name", default_name),
        description=top.str_(doc, "description", "(no description)"),
        radar=radar,
        scene=scene,
        cycles=top.int_(doc, "cycles", 40, 1, MAX_CYCLES),
        seed=top.int_(doc, "seed", 0, 0),
        noise_dbfs=noise_dbfs,
        source=source,
        toml_text=text,
    )


def builtin_names() -> list[str]:
    """Names of the built-in scenarios, sorted."""
    base = resources.files("radarcli.sim").joinpath(_BUILTIN_DIR)
    return sorted(p.name.removesuffix(".toml") for p in base.iterdir() if p.name.endswith(".toml"))


def builtin_scenarios() -> list[Scenario]:
    """Every built-in scenario, sorted by name."""
    return [load_scenario(name) for name in builtin_names()]


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name, or a TOML scenario file by path.

    Raises
    ------
    ScenarioError
        Unknown name, unreadable file, malformed or inconsistent TOML (with file and line).
    """
    text_name = str(name_or_path)
    names = builtin_names()
    if text_name in names:
        res = resources.files("radarcli.sim").joinpath(_BUILTIN_DIR, f"{text_name}.toml")
        return parse_scenario(
            res.read_text(encoding="utf-8"), source=f"builtin:{text_name}", default_name=text_name
        )
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise ScenarioError(
            f"unknown scenario {text_name!r}: not a built-in ({', '.join(names)}) nor a .toml file"
        )
    return parse_scenario(_read_text(path), source=str(path), default_name=path.stem)


def _read_text(path: Path) -> str:
    """The text of a scenario file; a missing, unreadable or binary file is one line."""
    if path.is_dir():
        raise ScenarioError(f"{path}: is a directory, not a scenario file")
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: scenario file not found") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a scenario TOML file (not UTF-8 text)") from None
    except OSError as err:
        reason = os_error_reason(err)
        raise ScenarioError(f"{path}: cannot read scenario file: {reason}") from None
