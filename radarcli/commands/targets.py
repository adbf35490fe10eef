"""``radarcli targets``: the target list (or tracks) of a process output as text."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

#: Column -> (printed name with its unit, table width, format of a number).
COLUMN_FORMATS: dict[str, tuple[str, int, str]] = {
    "cycle": ("cycle", 6, "d"),
    "time": ("time_s", 9, ".3f"),
    "track_id": ("track_id", 8, "d"),
    "status": ("status", 10, ""),
    "object_id": ("object_id", 12, ""),
    "range": ("range_m", 8, ".2f"),
    "azimuth": ("azimuth_deg", 11, ".2f"),
    "x": ("x_m", 8, ".2f"),
    "y": ("y_m", 8, ".2f"),
    "vx": ("vx_mps", 8, ".2f"),
    "vy": ("vy_mps", 8, ".2f"),
    "power": ("power_db", 8, ".1f"),
    "snr": ("snr_db", 7, ".1f"),
    "radial_velocity": ("radial_velocity_mps", 19, ".2f"),
    "cluster_size": ("cluster_size", 12, "d"),
    "target_index": ("target_index", 12, "d"),
}


def _cell(name: str, value: Any, fmt: str) -> str:
    """One value as text ("" for NaN; a track status by its name in the table)."""
    if isinstance(value, float) and value != value:  # NaN
        return ""
    if fmt == "d":
        return str(int(value))
    if fmt:
        return format(float(value), fmt)
    return str(value)


def _status_name(value: Any) -> str:
    from radarcli.io.process_outputs import TRACK_STATUS

    return TRACK_STATUS.get(int(value), str(int(value)))


class RowWriter:
    """Writes column blocks as an aligned table, CSV or JSON lines to a text stream."""

    def __init__(self, stream: Any, fmt: str, columns: list[str]) -> None:
        import csv

        self.stream, self.fmt, self.columns, self.rows = stream, fmt, columns, 0
        self._csv = csv.writer(stream, lineterminator="\n")
        self._started = False

    def header(self) -> None:
        """Write the header (CSV, table) unless written: before the first row, or at the end."""
        if self._started:
            return
        self._started = True
        if self.fmt == "csv":
            self._csv.writerow([COLUMN_FORMATS[c][0] for c in self.columns])
        elif self.fmt == "table":
            head = [f"{COLUMN_FORMATS[c][0]:>{self._width(c)}}" for c in self.columns]
            self.stream.write("  ".join(head).rstrip() + "\n")

    def _width(self, column: str) -> int:
        name, width, _ = COLUMN_FORMATS[column]
        return max(len(name), width)

    def write(self, block: dict[str, Any]) -> None:
        import json

        self.header()
        cols = [block[c].tolist() for c in self.columns]
        for values in zip(*cols, strict=True):
            self.rows += 1
            cells = dict(zip(self.columns, values, strict=True))
            if self.fmt == "json":
                obj = {COLUMN_FORMATS[c][0]: _json_value(v) for c, v in cells.items()}
                self.stream.write(json.dumps(obj, allow_nan=False) + "\n")
                continue
            text = [
                _status_name(v)
                if c == "status" and self.fmt == "table"
                else _cell(c, v, COLUMN_FORMATS[c][2])
                for c, v in cells.items()
            ]
            if self.fmt == "csv":
                self._csv.writerow(text)
            else:
                line = "  ".join(f"{t:>{self._width(c)}}" for c, t in zip(cells, text, strict=True))
                self.stream.write(line.rstrip() + "\n")


def _json_value(value: Any) -> Any:
    if isinstance(value, float) and value != value:
        return None
    return value


def print_rows(path: Path, select: Any, fmt: str, tracks: bool, stream: Any = None) -> int:
    """Print the targets (or tracks) of the process output ``path``; return the row count.

    ``select``: a :class:`~radarcli.io.process_outputs.CycleSelection`; ``fmt``:
    ``table``, ``csv`` or ``json`` (one JSON object per line).
    """
    from radarcli.io import process_outputs as po

    out = sys.stdout if stream is None else stream
    if tracks:
        blocks = po.read_tracks(path, select)
        wanted = list(po.TRACK_COLUMNS)
    else:
        blocks = po.read_targets(path, select)
        wanted = list(po.TARGET_COLUMNS)
    first = next(blocks, None)
    columns = [c for c in wanted if first is None or c in first]
    if not tracks and first is not None and "track_id" in first:
        columns.insert(2, "track_id")
    writer = RowWriter(out, fmt, columns)
    if first is not None:
        writer.write(first)
    for block in blocks:
        writer.write(block)
    if writer.rows == 0 and select.cycle is not None:
        po.check_cycle(path, select.cycle)  # an empty cycle, or none of that index
    writer.header()
    return writer.rows


@click.command("targets")
@click.argument("output", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--cycle", type=int, default=None, help="Only this cycle index.")
@click.option(
    "--time-range",
    default=None,
    metavar="A:B",
    help="Only cycles with A <= time <= B, seconds since the output's first cycle "
    "(either end may be left out: '2:', ':1.5').",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["table", "csv", "json"]),
    default="table",
    show_default=True,
    help="An aligned table, CSV with a header, or JSON lines (one object per target; "
    "NaN as null). Column names carry their units: range_m, azimuth_deg, power_db, ...",
)
@click.option(
    "--tracks",
    is_flag=True,
    help="Print the tracks (track_id, status, x, y, vx, vy, range, azimuth, radial velocity) "
    "instead of the targets; exit 2 when the output has none.",
)
def command(
    output: Path, cycle: int | None, time_range: str | None, fmt: str, tracks: bool
) -> None:
    """Print the target list of OUTPUT, an HDF5 or MCAP output of `radarcli process`.

    One row per target: cycle, time_s (s since the first cycle), range_m,
    azimuth_deg (positive left), x_m (forward), y_m (left), power_db,
    snr_db, radial_velocity_mps (> 0 receding; empty / null when not
    estimated) and cluster_size, plus track_id when the output was tracked
    (-1: in no track). Azimuth is positive to the left (ROS REP 103).
    """
    from radarcli.io.process_outputs import CycleSelection, output_format

    select = CycleSelection.parse(cycle, time_range)
    output_format(output)  # a missing or foreign file: one line before any header
    print_rows(output, select, fmt, tracks)  # `| head` stops it quietly (radarcli.cli)
