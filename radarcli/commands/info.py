"""``radarcli info``: summarise an MCAP recording (channels, duration, radar, resolutions).

Also summarises the outputs of ``radarcli process``, MCAP (channels, cycles,
duration, pipeline and source) and HDF5 (variables instead of channels).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click


@click.command("info")
@click.argument("file", type=click.Path(path_type=Path))
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="Print one JSON object (keys: kind, radar, derived, cycles, channels, duration_s, "
    "metadata, truncated, cycles_verified, ...) instead of text; radar.field_of_view_deg is the "
    "azimuth half-angle in deg (null: not set) and derived.azimuth_limit_deg the one in effect. "
    "kind is 'recording' or 'process-output' (with format 'hdf5' and variables for an HDF5 "
    "output).",
)
@click.option(
    "--verify",
    is_flag=True,
    help="Also read every cycle of a recording (decompress each chunk, check its CRC, validate "
    "each message) and print how many are readable (JSON: cycles_readable); exit 1 when some "
    "are not. Without it the counts are the summary's and the message indexes'.",
)
def command(file: Path, as_json: bool, verify: bool) -> None:
    """Summarise the recording FILE (.mcap).

    Prints the channels with their message counts, the number of cycles, the
    duration (s, first to last message), the azimuth field of view (deg
    half-angle: the radar's field_of_view_deg, or the array's unambiguous
    region when the recording has none), the radar configuration (units in the
    field names) and derived values: range resolution (m), maximum range (m),
    maximum unambiguous velocity (m/s), velocity resolution over one cycle (m/s)
    and the beamforming azimuth resolution (deg). A truncated recording is
    summarised from its complete messages, with a warning. The summary section
    is checked against the message indexes first; when they disagree the file is
    scanned (a warning says what disagreed). A chunk whose data is damaged is
    found only by reading it: --verify reads every cycle.

    FILE may also be an output of `radarcli process` (.mcap or .h5): then the
    channels (MCAP) or variables with their dimensions and units (HDF5), cycles,
    duration, source recording and pipeline (name, method, alpha and the other
    resolved settings) are printed.
    """
    from radarcli.errors import RecordingError
    from radarcli.io.hdf5_info import hdf5_output_info, is_hdf5
    from radarcli.io.mcap_info import recording_info

    if not file.exists():
        raise RecordingError(f"{file}: no such file")  # exit 1, as process and compare
    info = hdf5_output_info(file) if is_hdf5(file) else recording_info(file, verify=verify)
    if as_json:
        click.echo(json.dumps(info, indent=2))
    else:
        click.echo(format_info(info))
    readable = info.get("cycles_readable")
    if readable is not None and readable < info["cycles"]:
        raise RecordingError(
            f"{file}: {info['cycles'] - readable} of {info['cycles']} cycles are not readable "
            "(see the warnings above)"
        )


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _flat(prefix: str, value: Any) -> list[tuple[str, Any]]:
    if isinstance(value, dict):
        out: list[tuple[str, Any]] = []
        for key, item in value.items():
            out.extend(_flat(f"{prefix}.{key}" if prefix else str(key), item))
        return out
    return [(prefix, value)]


def _channel_lines(info: dict[str, Any]) -> list[str]:
    lines = ["channels"]
    width = max((len(t) for t in info["channels"]), default=0)
    for topic, ch in info["channels"].items():
        lines.append(f"  {topic:<{width}}  {ch['messages']:>7} messages  ({ch['schema']})")
    if info["metadata"]:
        lines.append("metadata")
        for key, value in info["metadata"].items():
            lines.append(f"  {key} = {value}")
    return lines


def format_process_output(info: dict[str, Any]) -> str:
    """Human-readable text of a :func:`radarcli.io.mcap_info.process_output_info` dict."""
    pipe = info["pipeline"]
    summary = ", ".join(
        f"{key} {_fmt(pipe[key])}" for key in ("method", "alpha", "sources") if key in pipe
    )
    fmt = " HDF5" if info.get("format") == "hdf5" else ""
    lines = [
        f"process output  {info['path']} ({info['size_bytes'] / 1e6:.3g} MB{fmt})"
        + ("  [TRUNCATED: no summary section]" if info["truncated"] else ""),
        f"source      {info['source']}",
        f"pipeline    {pipe.get('name', '?')}" + (f" ({summary})" if summary else ""),
        f"cycles      {info['cycles']}",
        f"duration_s  {_fmt(info['duration_s'])}",
    ]
    image = info["image"]
    if image is not None:
        extent = ""
        if image["range_m"] and image["azimuth_deg"]:
            (r0, r1), (a0, a1) = image["range_m"], image["azimuth_deg"]
            extent = f", range {_fmt(r0)}..{_fmt(r1)} m, azimuth {_fmt(a0)}..{_fmt(a1)} deg"
        lines.append(
            f"image       {image['topic']}: {image['range_bins']} range x "
            f"{image['azimuth_bins']} azimuth bins ({image['units']}){extent}"
        )
    if "variables" in info:
        lines.append(f"targets     {info['targets']}")
        lines.append("variables")
        width = max((len(n) for n in info["variables"]), default=0)
        for name, var in info["variables"].items():
            dims = ", ".join(f"{d}={n}" for d, n in zip(var["dims"], var["shape"], strict=True))
            units = f" {var['units']}" if var["units"] else ""
            lines.append(f"  {name:<{width}}  {var['dtype']} ({dims}){units}")
    else:
        lines.extend(_channel_lines(info))
    lines.append("pipeline")
    for key, value in _flat("", pipe):
        lines.append(f"  {key} = {_fmt(value)}")
    return "\n".join(lines)


def _start_line(info: dict[str, Any]) -> str:
    """``start  2007-01-01T00:00:00.000Z (time source)`` of a recording."""
    from datetime import UTC, datetime

    start = info.get("start_time_s")
    when = "?" if start is None else datetime.fromtimestamp(start, UTC).isoformat()
    source = info.get("metadata", {}).get("time_source", "not recorded")
    return f"start       {when.replace('+00:00', 'Z')} ({source})"


def _fov_line(radar: dict[str, Any], derived: dict[str, Any]) -> str:
    fov = radar.get("field_of_view_deg")
    if fov is not None:
        return f"azimuth     +-{_fmt(float(fov))} deg (field_of_view_deg)"
    limit = derived.get("azimuth_limit_deg", derived.get("unambiguous_azimuth_deg"))
    return f"azimuth     +-{_fmt(limit)} deg (unambiguous region; field_of_view_deg not set)"


def format_info(info: dict[str, Any]) -> str:
    """Human-readable text of a :func:`radarcli.io.mcap_info.recording_info` dict."""
    if info.get("kind") == "process-output":
        return format_process_output(info)
    radar, derived = info["radar"], info["derived"]
    lines = [
        f"recording   {info['path']} ({info['size_bytes'] / 1e6:.3g} MB)"
        + ("  [TRUNCATED: no summary section]" if info["truncated"] else ""),
        f"cycles      {info['cycles']}"
        + (
            ""
            if info.get("cycles_verified", True)
            else "  (unverified summary: no message indexes)"
        )
        + ("" if "cycles_readable" not in info else f"  ({info['cycles_readable']} readable)"),
        f"duration_s  {_fmt(info['duration_s'])}",
        _start_line(info),
        f"shape       (chirps, channels, samples) = ({radar['chirps_per_cycle']}, "
        f"{radar['num_channels']}, {radar['samples_per_chirp']}), {radar['adc_kind']} ADC, "
        f"{radar['adc_bits'] or 'float'} bits",
        _fov_line(radar, derived),
    ]
    lines.extend(_channel_lines(info))
    lines.append("radar")
    for key, value in radar.items():
        lines.append(f"  {key} = {_fmt(value)}")
    lines.append("derived")
    for key, value in derived.items():
        lines.append(f"  {key} = {_fmt(value)}")
    return "\n".join(lines)
