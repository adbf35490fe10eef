"""``radarcli record``: real ADC captures (TI mmWave + DCA1000, pcap, arrays) into recordings."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from radarcli.commands._record_live import cycles_text, live_options

if TYPE_CHECKING:
    from radarcli.capture.convert import RecordResult

_DEVICES = ("xwr12xx", "xwr14xx", "xwr16xx", "xwr18xx", "iwr6843", "awr2243")


@click.command("record")
@click.argument("sources", nargs=-1, type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o", "--output", required=True, type=click.Path(path_type=Path), help="Output .mcap file."
)
@click.option(
    "--config",
    "config_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="mmWave SDK .cfg or mmWave Studio .json (dca1000, pcap); radar TOML (array).",
)
@click.option(
    "--device",
    default=None,
    help=f"TI device family ({', '.join(_DEVICES)}); default: the .cfg '% Platform:' comment.",
)
@click.option(
    "--from",
    "source_format",
    type=click.Choice(["dca1000", "pcap", "array"]),
    default=None,
    help="Source format (default: guessed from the file).",
)
@click.option(
    "--axes",
    default="frame,chirp,channel,sample",
    show_default=True,
    help="array: axis order of the stored array (frame is optional).",
)
@click.option("--dataset", default=None, help="array: .npz member or HDF5 dataset path.")
@click.option(
    "--units",
    type=click.Choice(["auto", "codes", "volts"]),
    default="auto",
    show_default=True,
    help="array: stored values are ADC codes or volts (auto: codes for integer dtypes).",
)
@click.option(
    "--uint16-wrapped",
    is_flag=True,
    help="array: real/imaginary parts hold int16 codes stored as unsigned 0..65535.",
)
@click.option(
    "--port",
    type=click.IntRange(1, 65535),
    default=4098,
    show_default=True,
    help="pcap: UDP port of DCA1000 data packets (1..65535).",
)
@click.option(
    "--mirror",
    is_flag=True,
    help="Reverse the stored channel order (mirrors azimuth): board mounted upside down "
    "or a different antenna layout. Default: channel 0 = rightmost element (TX1/RX1).",
)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option(
    "--strict",
    is_flag=True,
    help="array: samples in volts beyond full scale (ADC clipping) are an error, not a warning.",
)
@live_options
def command(
    sources: tuple[Path, ...],
    output: Path,
    config_path: Path | None,
    device: str | None,
    source_format: str | None,
    axes: str,
    dataset: str | None,
    units: str,
    uint16_wrapped: bool,
    port: int,
    mirror: bool,
    force: bool,
    strict: bool,
    **live: Any,
) -> None:
    """Convert real ADC captures SOURCE... into the MCAP recording OUT.

    TI DCA1000 raw .bin files (split _0, _1, ... files read as one stream) or
    DCA1000 UDP pcap captures, with the mmWave SDK .cfg or mmWave Studio JSON
    they were captured with; or a .npy/.npz/HDF5 array with a radar TOML.
    One TI frame becomes one cycle; virtual azimuth channels are stored in
    array order, channel 0 rightmost (TX1/RX1; --mirror reverses it). The
    configuration file is attached. TI boards get field_of_view_deg = 60
    (the antenna's documented azimuth half-angle, deg) and array_model_error_db
    = -10 (raw ADC is uncalibrated: the order rule's default floor, dB); an
    array's radar TOML may set either (default: none, the unambiguous region
    and an exact array).
    Array samples in volts beyond adc_full_scale_v are clipped and reported
    once, at the end, with the cycles (--strict: an error, nothing written).
    The output can be none of the inputs, even with --force.

    --live records a TI radar + DCA1000 straight into OUT (no SOURCE; --config
    is the SDK .cfg the radar runs): until --frames cycles, --duration seconds
    or Ctrl-C, keeping every complete cycle. --emulate FILE plays a capture
    through an emulated board on localhost instead (docs/record.md).
    """
    if live["live"]:
        from radarcli.commands._record_live import run_live

        if sources:
            raise click.UsageError("--live records from the board: give no SOURCE files")
        run_live(output, config_path, device, mirror, force, live)
        return
    live_only = [k for k in ("emulate", "frames", "duration", "raw_copy") if live[k] is not None]
    if live_only:
        flag = "--" + live_only[0].replace("_", "-")
        raise click.UsageError(f"{flag} needs --live")
    if not sources:
        raise click.UsageError("give SOURCE files to convert (or --live to record from a board)")
    from radarcli.capture.arrays import ArrayOptions
    from radarcli.capture.convert import record_capture

    options = ArrayOptions(
        axes=axes,
        dataset=dataset,
        units=units,  # type: ignore[arg-type]
        uint16_wrapped=uint16_wrapped,
    )
    from radarcli.commands._feedback import progress

    with progress(f"recording {output.name}") as bar:
        result = record_capture(
            sources,
            output,
            config_path=config_path,
            device=device,
            source_format=source_format,  # type: ignore[arg-type]
            force=force,
            array_options=options,
            port=port,
            mirror=mirror,
            strict=strict,
            on_cycle=bar,
        )
    click.echo(_summary(result))


def _summary(result: RecordResult) -> str:
    """The one line ``record`` prints: what was written, from what, and what was changed."""
    cfg = result.config
    parts = [
        f"{cycles_text(result.output, result.num_cycles, cfg)} from {result.source_format}",
    ]
    if result.device:
        parts.append(f"device {result.device}")
    if cfg.field_of_view_deg is not None:
        parts.append(f"field of view +-{cfg.field_of_view_deg:g} deg")
    if result.dropped_channels:
        parts.append(f"dropped off-row channels {' '.join(result.dropped_channels)}")
    if result.mirrored:
        parts.append("channel order mirrored")
    if result.lost_packets:
        parts.append(f"{result.lost_packets} lost packets zero-filled")
    return "; ".join(parts)
