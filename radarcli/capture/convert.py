"""Convert a real capture into a radarcli recording: the function ``radarcli record`` calls.

Sources: ``dca1000`` (raw ``.bin`` files, split files read as one stream),
``pcap`` (DCA1000 UDP packets) with an mmWave SDK ``.cfg`` or mmWave Studio
JSON, or ``array`` (``.npy``/``.npz``/HDF5) with a TOML radar configuration.
One TI frame = one cycle, loops = snapshots, virtual azimuth channels in
array order (channel 0 rightmost, radar.py; ``mirror`` reverses it).
Everything is checked before the output is opened, and the output is atomic:
on any error nothing appears.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

import numpy as np

from radarcli.capture import CaptureWarning
from radarcli.capture.arrays import ArrayOptions, ArraySource, load_toml_config
from radarcli.capture.dca1000 import (
    ByteStream,
    DcaLayout,
    count_frames,
    decode_frame,
    frame_to_cycle,
    iter_frames,
    split_files,
)
from radarcli.capture.devices import DeviceFamily, VirtualArray, get_device
from radarcli.capture.pcap import (
    DCA_DATA_PORT,
    is_pcap_header,
    is_pcap_magic,
    iter_dca_chunks,
    scan,
)
from radarcli.capture.reassembly import PacketStats, add_to_runs, iter_stream_frames, runs_text
from radarcli.capture.tiparams import TiProfile, load_ti_config, to_radar_config
from radarcli.errors import CaptureError, UsageError
from radarcli.io.atomic import check_not_input, check_output
from radarcli.io.hdf5_info import is_hdf5
from radarcli.io.mcap_codec import code_outside, code_range, is_integer_format, volts_per_code
from radarcli.io.recording import RecordingWriter
from radarcli.radar import RadarConfig
from radarcli.sim.run import clipping_message
from radarcli.sim.synth import ClippingWarning, sample_components

SourceFormat = Literal["dca1000", "pcap", "array"]

_ARRAY_SUFFIXES = (".npy", ".npz", ".h5", ".hdf5", ".he5", ".nc")
_NPY_MAGIC = b"\x93NUMPY"
_ZIP_MAGIC = b"PK\x03\x04"  # .npz
_MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class RecordResult:
    """What :func:`record_capture` wrote.

    Attributes
    ----------
    output : Path
    source_format : {"dca1000", "pcap", "array"}
    device : str or None
        Device family (TI sources).
    num_cycles : int
    config : RadarConfig
    channel_labels : tuple of str
        ``TX1/RX1`` label of each stored channel (TI sources), channel 0 rightmost
        (leftmost with ``mirror``).
    dropped_channels : tuple of str
        Virtual elements not stored (off the azimuth row).
    lost_packets, lost_bytes : int
        pcap: packets missing from the sequence, and the zero-filled bytes.
    mirrored : bool
        The stored channel order was reversed (``mirror``).
    """

    output: Path
    source_format: SourceFormat
    device: str | None
    num_cycles: int
    config: RadarConfig
    channel_labels: tuple[str, ...] = ()
    dropped_channels: tuple[str, ...] = ()
    lost_packets: int = 0
    lost_bytes: int = 0
    mirrored: bool = False


def guess_format(path: str | Path) -> SourceFormat:
    """Guess the source format from the suffix, then from the first bytes."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in _ARRAY_SUFFIXES:
        return "array"
    if suffix in (".pcap", ".pcapng", ".cap"):
        return "pcap"
    try:
        with p.open("rb") as fh:
            head = fh.read(8)
    except OSError as err:
        raise CaptureError(f"{p}: cannot read capture: {err.strerror}") from None
    if is_pcap_magic(head):
        return "pcap"
    if head.startswith((_NPY_MAGIC, _ZIP_MAGIC)) or is_hdf5(p):
        return "array"
    return "dca1000"


def _read_head(path: Path) -> bytes:
    try:
        with path.open("rb") as fh:
            return fh.read(12)
    except OSError as err:
        raise CaptureError(f"{path}: cannot read capture: {err.strerror}") from None


def _refuse_recording(path: Path) -> None:
    """UsageError if a source is an MCAP file: already a recording, whatever ``--from`` says."""
    if _read_head(path).startswith(_MCAP_MAGIC):
        raise UsageError(
            f"{path} is already an MCAP recording (radarcli info / process read it); "
            "record converts raw captures"
        )


def _refuse_as_raw(path: Path) -> None:
    """UsageError if a file given as DCA1000 raw data is a pcap/pcapng capture or an array."""
    head = _read_head(path)
    if is_pcap_header(head):
        raise UsageError(f"{path}: looks like a pcap capture; use --from pcap")
    for magic, kind in ((_NPY_MAGIC, "a NumPy .npy"), (_ZIP_MAGIC, "a zip (.npz)")):
        if head.startswith(magic):
            raise UsageError(f"{path}: looks like {kind} file; use --from array")
    if is_hdf5(path):
        raise UsageError(f"{path}: looks like an HDF5 file; use --from array")


def check_record_output(output: Path, force: bool, inputs: Sequence[Path]) -> None:
    """The output must be a new (or ``force``) ``.mcap`` file in an existing directory,
    and none of the ``inputs`` (not even with ``force``)."""
    check_not_input(output, inputs)
    if output.suffix.lower() != ".mcap":
        raise UsageError(
            f"{output}: output extension {output.suffix or '(none)'!r} is not .mcap "
            "(record writes MCAP recordings)"
        )
    parent = output.parent if str(output.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{output}: output directory {parent} does not exist")
    check_output(output, force=force)  # before any source is read


def _codes_to_int16(cycle: np.ndarray) -> np.ndarray:
    """Integer-valued complex64 ``(N, K, S)`` -> int16 ``(N, K, S, 2)``; float32 -> int16."""
    if np.iscomplexobj(cycle):
        return np.stack([cycle.real, cycle.imag], axis=-1).astype(np.int16)
    return cycle.astype(np.int16)


def _ti_cycles(
    sources: Sequence[Path], fmt: SourceFormat, profile: TiProfile, layout: DcaLayout, port: int
) -> tuple[int, Iterator[tuple[float, np.ndarray, int]], dict[str, int]]:
    """Frame count, a lazy (time_s, frame, zero-filled bytes) iterator, packet statistics."""
    if fmt == "dca1000":
        files = split_files(sources)
        stream = ByteStream(files)
        names = "+".join(str(p) for p in files)
        n = count_frames(stream.total_bytes, layout, source=names, max_frames=profile.num_frames)

        def frames() -> Iterator[tuple[float, np.ndarray, int]]:
            try:
                for f, frame in enumerate(iter_frames(stream, layout, n)):
                    yield f * profile.frame_period_s, frame, 0
            finally:
                stream.close()

        return n, frames(), {}
    if len(sources) != 1:
        raise UsageError(f"--from pcap: give one pcap file, got {len(sources)}")
    stats = scan(sources[0], port=port)
    n = count_frames(
        stats.stream_bytes,
        layout,
        source=f"{sources[0]} (reassembled DCA1000 stream)",
        max_frames=profile.num_frames,
    )
    if stats.lost_packets:
        warnings.warn(
            f"{sources[0]}: {stats.lost_packets} DCA1000 data packets lost "
            f"({stats.lost_bytes} bytes zero-filled)",
            CaptureWarning,
            stacklevel=4,
        )
    pstats = PacketStats()
    pieces = iter_dca_chunks(sources[0], pstats, port=port)

    def pframes() -> Iterator[tuple[float, np.ndarray, int]]:
        last = 0.0
        try:
            for frame in itertools.islice(iter_stream_frames(pieces, layout.bytes_per_frame), n):
                last = max(last, frame.time_s)
                words = np.frombuffer(frame.data, dtype="<i2")
                yield last, decode_frame(words, layout), frame.zero_filled_bytes
        finally:
            pieces.close()

    info = {"lost_packets": stats.lost_packets, "lost_bytes": stats.lost_bytes}
    return n, pframes(), info


def record_capture(
    sources: Sequence[str | Path],
    output: str | Path,
    *,
    config_path: str | Path | None = None,
    device: str | None = None,
    source_format: SourceFormat | None = None,
    force: bool = False,
    array_options: ArrayOptions | None = None,
    port: int = DCA_DATA_PORT,
    mirror: bool = False,
    strict: bool = False,
    on_cycle: Callable[[int, int | None], None] | None = None,
) -> RecordResult:
    """Convert a capture into an MCAP recording at ``output``.

    Parameters
    ----------
    sources : sequence of path
        Capture files (several: split DCA1000 files of one capture).
    output : path
        The ``.mcap`` recording; refused if it exists unless ``force``.
    config_path : path
        TI ``.cfg``/``.json`` (dca1000, pcap) or radar TOML (array). Required.
    device : str, optional
        Device family; default from the ``.cfg`` ``% Platform:`` comment.
    source_format : {"dca1000", "pcap", "array"}, optional
        Default: guessed from the first source.
    array_options : ArrayOptions, optional
        Axis order, dataset and units of an array source.
    port : int
        UDP destination port of DCA1000 data packets (pcap).
    mirror : bool
        Reverse the stored channel order (channel 0 becomes the leftmost
        element): for a board mounted upside down (rotated about boresight) or
        an antenna layout that differs from the assumed one. Mirrors azimuth.
    strict : bool
        ADC clipping (array samples in volts beyond ``adc_full_scale_v``) is an
        error instead of a warning.
    on_cycle : callable, optional
        Called as ``on_cycle(done, total)`` after each cycle written (progress).

    Raises
    ------
    UsageError
        The arguments are wrong (exit code 2): no or missing source files, an
        unknown format or device, no or missing configuration, an output that
        is one of the sources or the configuration (also through links, even
        with ``force``), a source that is already an MCAP recording, a pcap
        capture, NumPy, zip or HDF5 file given as DCA1000 raw data, several
        files where one is needed, an output that is not ``.mcap``, a port
        outside 1..65535.
    CaptureError
        The sources or configuration cannot be converted (exit code 1):
        malformed configuration, data that does not fit it (less than one frame,
        an array of 0 frames), no DCA1000 packets, a NaN or infinity in an array,
        ADC clipping with ``strict``. Nothing is written in either case.

    Warns
    -----
    ClippingWarning
        Once, after the recording is written, if array samples in volts were
        clipped at full scale: how many cycles, which, and how many components.
    """
    output = Path(output)
    paths, fmt, cfg_path = _checked_arguments(
        sources, output, config_path, source_format, port, force
    )
    if fmt == "array":
        return _record_array(
            paths,
            output,
            cfg_path,
            array_options or ArrayOptions(),
            force,
            mirror,
            strict,
            on_cycle,
        )
    return _record_ti(paths, output, cfg_path, fmt, device, port, force, mirror, on_cycle)


def _checked_arguments(
    sources: Sequence[str | Path],
    output: Path,
    config_path: str | Path | None,
    source_format: SourceFormat | None,
    port: int,
    force: bool,
) -> tuple[list[Path], SourceFormat, Path]:
    """The source paths, their format and the configuration path of :func:`record_capture`,
    checked in its order (UsageError as it says) before anything is read or written."""
    paths = [Path(s) for s in sources]
    if not paths:
        raise UsageError("record: give at least one SOURCE file")
    for p in paths:
        if not p.is_file():
            raise UsageError(f"{p}: capture file not found")
    check_record_output(output, force, [*paths, *([Path(config_path)] if config_path else [])])
    for p in paths:
        _refuse_recording(p)
    fmt = guess_format(paths[0]) if source_format is None else source_format
    if fmt not in get_args(SourceFormat):
        raise UsageError(f"--from {fmt!r}: must be one of {', '.join(get_args(SourceFormat))}")
    if fmt == "dca1000":
        for p in paths:
            _refuse_as_raw(p)
    if fmt == "pcap" and not 1 <= port <= 65535:
        raise UsageError(f"--port {port}: must be a UDP port, 1..65535")
    if config_path is None:
        what = "a radar TOML file" if fmt == "array" else "an mmWave SDK .cfg or Studio .json file"
        raise UsageError(f"--from {fmt}: --config is required ({what})")
    cfg_path = Path(config_path)
    if not cfg_path.is_file():
        raise UsageError(f"--config {cfg_path}: configuration file not found")
    return paths, fmt, cfg_path


def _record_ti(
    paths: list[Path],
    output: Path,
    cfg_path: Path,
    fmt: SourceFormat,
    device: str | None,
    port: int,
    force: bool,
    mirror: bool,
    on_cycle: Callable[[int, int | None], None] | None,
) -> RecordResult:
    """Record a DCA1000 (``.bin``) or pcap capture with its TI configuration."""
    family, profile, config, array, layout = ti_setup(cfg_path, device, mirror)
    num_frames, frames, stats = _ti_cycles(paths, fmt, profile, layout, port)
    metadata = {
        "source_format": fmt,
        "source_files": ", ".join(p.name for p in paths),
        **ti_metadata(cfg_path, family, profile, array, mirror),
        "time_source": (
            "pcap packet timestamps (capture time)"
            if fmt == "pcap"
            else "frame index * frame period from 0 (the .bin files carry no time)"
        ),
        **{k: str(v) for k, v in stats.items()},
    }
    media = "application/json" if cfg_path.suffix.lower() == ".json" else "text/plain"
    with RecordingWriter(output, config, force=force, metadata=metadata) as writer:
        writer.add_attachment(cfg_path.name, cfg_path.read_bytes(), media)
        flagged: list[tuple[int, int]] = []
        for index, (time_s, frame, zero_filled) in enumerate(frames):
            cycle = frame_to_cycle(frame, array, profile.chirps_per_loop)
            writer.write_cycle(index, time_s, _codes_to_int16(cycle))
            if zero_filled:
                add_to_runs(flagged, index)
            if on_cycle is not None:
                on_cycle(index + 1, num_frames)
        if fmt == "pcap":
            writer.update_metadata({"zero_filled_cycles": runs_text(flagged)})
    return RecordResult(
        output=output,
        source_format=fmt,
        device=family.name,
        num_cycles=num_frames,
        config=config,
        channel_labels=array.labels,
        dropped_channels=array.dropped,
        lost_packets=stats.get("lost_packets", 0),
        lost_bytes=stats.get("lost_bytes", 0),
        mirrored=mirror,
    )


def ti_setup(
    cfg_path: Path, device: str | None, mirror: bool
) -> tuple[DeviceFamily, TiProfile, RadarConfig, VirtualArray, DcaLayout]:
    """The device family, profile, radar configuration, virtual array and DCA1000 layout
    of a TI configuration file (``device`` overrides its ``% Platform:`` comment).

    Raises
    ------
    UsageError
        An unknown ``device``, or none given and none in the file.
    CaptureError
        The configuration is malformed or does not fit the device.
    """
    family: DeviceFamily
    if device is not None:
        try:
            family = get_device(device, source="--device")
        except CaptureError as err:
            raise UsageError(str(err)) from None
    profile = load_ti_config(cfg_path)
    if device is None:
        if profile.platform is None:
            raise UsageError(
                f"{cfg_path}: no device family: the file has no '% Platform:' comment; "
                "pass --device (xwr12xx, xwr14xx, xwr16xx, xwr18xx, iwr6843, awr2243)"
            )
        family = get_device(profile.platform, source=str(cfg_path))
    config, array = to_radar_config(profile, family)
    if mirror:
        array = array.mirrored()
    layout = DcaLayout(
        lanes=family.lanes,
        is_complex=profile.is_complex,
        iq_order=profile.iq_order,
        chirps_per_frame=profile.num_loops * profile.chirps_per_loop,
        num_rx=profile.num_rx,
        samples_per_chirp=profile.samples_per_chirp,
    )
    return family, profile, config, array, layout


def ti_metadata(
    cfg_path: Path, family: DeviceFamily, profile: TiProfile, array: VirtualArray, mirror: bool
) -> dict[str, str]:
    """The recording metadata every TI source writes (device, ADC format, channels)."""
    return {
        "ti_config": cfg_path.name,
        "device": family.name,
        "device_board": family.board,
        "adc_format": profile.adc_format,
        "iq_order": profile.iq_order,
        "lanes": str(family.lanes),
        "virtual_channels": " ".join(array.labels),
        "channel_order": _channel_order(mirror),
        "dropped_channels": " ".join(array.dropped) or "none",
        "adc_start_time_s": repr(profile.adc_start_time_s),
        "idle_time_s": repr(profile.idle_time_s),
    }


def _channel_order(mirror: bool) -> str:
    if mirror:
        return "mirrored: channel 0 leftmost"
    return "channel 0 rightmost"


@dataclass
class _Clipping:
    """ADC clipping of array samples in volts: the cycles, as runs (first, last), and the
    real components clipped at full scale."""

    runs: list[tuple[int, int]] = field(default_factory=list)
    components: int = 0

    def add(self, index: int, frame_v: np.ndarray, config: RadarConfig) -> None:
        """Count the components of cycle ``index`` (volts) the recording writer clips."""
        parts = (
            np.stack([frame_v.real, frame_v.imag], axis=-1) if np.iscomplexobj(frame_v) else frame_v
        )
        codes = np.rint(parts / volts_per_code(config))
        lo, hi = code_range(config.adc_bits)
        n = int(np.count_nonzero((codes < lo) | (codes > hi)))
        if n:
            self.components += n
            add_to_runs(self.runs, index)

    def message(self, source: Path, cfg_path: Path, cycles: int, config: RadarConfig) -> str:
        """The one-line summary, naming the source and what to check."""
        summary = clipping_message(
            tuple(self.runs),
            self.components,
            cycles,
            sample_components(config),
            config.adc_full_scale_v,
        )
        return f"{source}: {summary}; check adc_full_scale_v in {cfg_path} or --units"


def _record_array(
    paths: list[Path],
    output: Path,
    cfg_path: Path,
    options: ArrayOptions,
    force: bool,
    mirror: bool,
    strict: bool,
    on_cycle: Callable[[int, int | None], None] | None = None,
) -> RecordResult:
    """Record an array source (``.npy``/``.npz``/HDF5) with its radar TOML."""
    if len(paths) != 1:
        raise UsageError(f"--from array: give one array file, got {len(paths)}")
    source = paths[0]
    config = load_toml_config(cfg_path)
    clipping = _Clipping()
    with ArraySource(source, options) as src:
        _check_array_fits(src, config, source, cfg_path)
        frames = src.shape[0]
        metadata = _array_metadata(source, cfg_path, options, src.stores_codes, mirror)
        with RecordingWriter(output, config, force=force, metadata=metadata) as writer:
            writer.add_attachment(cfg_path.name, cfg_path.read_bytes(), "application/toml")
            clips = is_integer_format(writer.sample_format)
            for index, stored in enumerate(src.frames()):
                if on_cycle is not None and index:
                    on_cycle(index, frames)
                frame = stored[:, ::-1, :] if mirror else stored
                time_s = index * config.cycle_period_s
                if src.stores_codes:
                    adc = _checked_codes(frame, config, f"{source}: frame {index}")
                else:
                    adc = frame.astype(np.complex64 if src.is_complex else np.float32)
                    if clips:
                        clipping.add(index, adc, config)
                writer.write_cycle(index, time_s, adc)
            if on_cycle is not None and frames:
                on_cycle(frames, frames)
            if clipping.runs and strict:
                message = clipping.message(source, cfg_path, frames, config)
                raise CaptureError(f"{message}; not written (--strict)")
    if clipping.runs:
        warnings.warn(
            clipping.message(source, cfg_path, frames, config), ClippingWarning, stacklevel=3
        )
    return RecordResult(
        output=output,
        source_format="array",
        device=None,
        num_cycles=frames,
        config=config,
        mirrored=mirror,
    )


def _check_array_fits(src: ArraySource, config: RadarConfig, source: Path, cfg_path: Path) -> None:
    """CaptureError unless the array's frames (at least one), sample kind and units fit the
    radar TOML."""
    _, chirps, channels, samples = src.shape
    want = (config.chirps_per_cycle, config.num_channels, config.samples_per_chirp)
    if (chirps, channels, samples) != want:
        raise CaptureError(
            f"{source}: frames of (chirp, channel, sample) = {(chirps, channels, samples)} "
            f"do not match {cfg_path} (chirps_per_cycle, num_channels, samples_per_chirp) "
            f"= {want}"
        )
    if src.shape[0] == 0:
        raise CaptureError(
            f"{source}: array of shape {src.stored_shape} ({','.join(src.options.axis_list)}) "
            "has 0 frames (axis 'frame' of length 0), less than one frame"
        )
    if src.is_complex != (config.adc_kind == "complex"):
        raise CaptureError(
            f"{source}: {'complex' if src.is_complex else 'real'} samples but {cfg_path} "
            f"has adc_kind = {config.adc_kind!r}"
        )
    if src.stores_codes and not 1 <= config.adc_bits <= 16:
        raise CaptureError(
            f"{cfg_path}: adc_bits = {config.adc_bits} but {source} holds ADC codes; "
            "set adc_bits (1..16) or use --units volts"
        )


def _array_metadata(
    source: Path, cfg_path: Path, options: ArrayOptions, codes: bool, mirror: bool
) -> dict[str, str]:
    """The recording metadata of an array source."""
    return {
        "source_format": "array",
        "source_files": source.name,
        "radar_config": cfg_path.name,
        "axes": options.axes,
        "units": "codes" if codes else "volts",
        "channel_order": "mirrored: stored channels reversed" if mirror else "as stored",
        "time_source": "cycle index * cycle_period_s from 0 (the array carries no time)",
    }


def _checked_codes(frame: np.ndarray, config: RadarConfig, where: str) -> np.ndarray:
    """One frame of ADC codes as int16 ``(N, K, S[, 2])``; CaptureError unless every value
    is an ``adc_bits``-bit integer code (``adc_bits <= 16``, :func:`_check_array_fits`)."""
    parts = np.stack([frame.real, frame.imag], -1) if np.iscomplexobj(frame) else frame
    if not np.all(np.mod(parts, 1) == 0) or code_outside(parts, config.adc_bits) is not None:
        raise CaptureError(
            f"{where} holds values that are not "
            f"{config.adc_bits}-bit integer codes (use --units volts?)"
        )
    return parts.astype(np.int16)
