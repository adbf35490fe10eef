"""``radarcli record --live``: its options, the emulator switch, progress and summary lines."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

if TYPE_CHECKING:
    from radarcli.capture.live import LiveProgress, LiveResult
    from radarcli.radar import RadarConfig

_OPTIONS = [
    click.option("--live", is_flag=True, help="Record a TI radar + DCA1000 straight to OUT."),
    click.option("--frames", type=int, default=None, help="live: stop after N cycles."),
    click.option("--duration", type=float, default=None, help="live: stop after S seconds."),
    click.option(
        "--host-ip",
        default=None,
        help="live: this host's IP on the board's link "
        "[default: 192.168.33.30; 127.0.0.1 with --emulate].",
    ),
    click.option(
        "--fpga-ip",
        default=None,
        help="live: the DCA1000's IP [default: 192.168.33.180; 127.0.0.2 with --emulate].",
    ),
    click.option(
        "--config-port",
        type=int,
        default=4096,
        show_default=True,
        help="live: DCA1000 command port (both sides).",
    ),
    click.option(
        "--data-port",
        type=int,
        default=4098,
        show_default=True,
        help="live: DCA1000 data port (host).",
    ),
    click.option(
        "--radar-port",
        default=None,
        help="live: the radar's CLI serial port "
        "[default: /dev/ttyACM0]; needs pyserial (radarcli[live]).",
    ),
    click.option(
        "--no-radar-control",
        is_flag=True,
        help="live: another tool configures and starts the radar.",
    ),
    click.option(
        "--packet-delay",
        type=float,
        default=25.0,
        show_default=True,
        help="live: delay between data packets (us).",
    ),
    click.option(
        "--timeout",
        type=float,
        default=1.0,
        show_default=True,
        help="live: seconds to wait for each board or radar answer.",
    ),
    click.option(
        "--raw-copy",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help="live: also write the raw ADC byte stream (adc_data.bin).",
    ),
    click.option(
        "--emulate",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help="live: an emulated board on localhost plays this .bin or .pcap capture "
        "(repeated until stopped).",
    ),
    click.option(
        "--emulate-rate",
        type=float,
        default=75.0,
        show_default=True,
        help="live --emulate: ADC data rate (MB/s; 0: as fast as possible).",
    ),
    click.option(
        "--emulate-loss",
        type=float,
        default=0.0,
        show_default=True,
        help="live --emulate: fraction of data packets dropped at random.",
    ),
]


def live_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """Add the ``--live`` options to the record command."""
    for option in reversed(_OPTIONS):
        func = option(func)
    return func


def _address(live: dict[str, Any]) -> Any:
    from radarcli.capture.dca_control import DcaAddress

    emulate = live["emulate"] is not None
    return DcaAddress(
        host_ip=live["host_ip"] or ("127.0.0.1" if emulate else "192.168.33.30"),
        fpga_ip=live["fpga_ip"] or ("127.0.0.2" if emulate else "192.168.33.180"),
        config_port=live["config_port"],
        data_port=live["data_port"],
        timeout_s=live["timeout"],
    )


def _progress() -> Callable[[LiveProgress], None]:
    tty = sys.stderr.isatty()
    last = [0.0]

    def report(p: LiveProgress) -> None:
        line = (
            f"recording: {p.cycles} cycles, {p.stream_bytes / 1e6:.1f} MB, "
            f"{p.mb_per_s:.1f} MB/s, {p.lost_packets} packets lost"
        )
        if tty:
            click.echo(f"\r\x1b[K{line}", err=True, nl=False)
        elif time.monotonic() - last[0] >= 10:
            last[0] = time.monotonic()
            click.echo(line, err=True)

    return report


def cycles_text(output: Path, num_cycles: int, cfg: RadarConfig) -> str:
    """``<output>: <n> cycles of (N, K, S) = (...)``, how both record summaries begin."""
    shape = (cfg.chirps_per_cycle, cfg.num_channels, cfg.samples_per_chirp)
    return f"{output}: {num_cycles} cycles of (N, K, S) = ({', '.join(map(str, shape))})"


def summary(r: LiveResult) -> str:
    parts = [
        f"{cycles_text(r.output, r.num_cycles, r.config)} live, "
        f"device {r.device}, FPGA {r.fpga_version}",
        f"{r.stream_bytes} bytes in {r.duration_s:.1f} s ({r.mb_per_s:.1f} MB/s)",
        f"{r.lost_packets} packets lost",
    ]
    if r.lost_packets:
        parts[-1] += f" (zero-filled cycles {r.zero_filled_cycles})"
    if r.reordered_packets or r.late_packets:
        parts.append(f"{r.reordered_packets} reordered, {r.late_packets} late packets")
    parts.append(f"stop: {r.stop_reason}")
    return "; ".join(parts)


def run_live(
    output: Path,
    config_path: Path | None,
    device: str | None,
    mirror: bool,
    force: bool,
    live: dict[str, Any],
) -> None:
    """``record --live`` (with or without ``--emulate``): record, then the summary line."""
    import contextlib

    from radarcli.capture.live import LiveOptions, record_live
    from radarcli.errors import UsageError

    if config_path is None:
        raise UsageError("--live: --config is required (the mmWave SDK .cfg the radar runs)")
    emulate = live["emulate"]
    if live["radar_port"] is not None and (live["no_radar_control"] or emulate is not None):
        raise UsageError("--radar-port: not with --no-radar-control or --emulate")
    control = not live["no_radar_control"] and emulate is None
    address = _address(live)
    options = LiveOptions(
        address=address,
        frames=live["frames"],
        duration_s=live["duration"],
        radar_port=(live["radar_port"] or "/dev/ttyACM0") if control else None,
        packet_delay_us=live["packet_delay"],
        raw_copy=live["raw_copy"],
    )
    with contextlib.ExitStack() as stack:
        if emulate is not None:
            from radarcli.capture.emulator import EmulatorProcess, emulator_config

            cfg = emulator_config(
                emulate,
                config_path,
                address,
                device=device,
                rate_bytes_per_s=live["emulate_rate"] * 1e6,
                loss=live["emulate_loss"],
            )
            stack.enter_context(EmulatorProcess(cfg))
        try:
            result = record_live(
                config_path,
                output,
                options,
                device=device,
                force=force,
                mirror=mirror,
                on_progress=_progress(),
            )
        finally:
            if sys.stderr.isatty():
                click.echo("\r\x1b[K", err=True, nl=False)
    click.echo(summary(result))
