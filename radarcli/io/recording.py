"""MCAP radar recordings: :class:`RecordingWriter` and :func:`open_recording`.

A recording is one MCAP file, chunked, zstd-compressed, indexed, with a
summary section, and three JSON channels whose JSON Schemas (``schemas/``) are
embedded in the file:

- ``/radar/config`` (``radarcli.RadarConfig``): one message, the radar configuration;
- ``/radar/adc`` (``radarcli.AdcCycle``): one message per cycle, samples ``(N, K, S)``;
- ``/ground_truth/targets`` (``radarcli.GroundTruth``): simulated recordings only.

Log time (and publish time) of every message is the cycle time. A metadata
record named ``radarcli`` holds ``radarcli_version`` plus the writer's metadata;
what is known only at the end (a live capture's lost packets) is added by
:meth:`RecordingWriter.update_metadata`, which writes the whole record again
before the summary: readers take the last ``radarcli`` record.

Reading streams: :meth:`Recording.cycles` is a generator holding one MCAP chunk
at a time. A file cut short (no summary) is read linearly up to its last
complete record, including the complete messages of a chunk cut short
(stream-decompressed), with a :class:`TruncatedRecordingWarning` naming how many
cycles were recovered (``strict=True`` raises instead).

Damage is a :class:`~radarcli.errors.RecordingError` naming the file, the
chunk and the reason, except that in an indexed file (with a summary) a chunk
that fails to decompress, fails its CRC or holds malformed records is skipped
with a :class:`CorruptChunkWarning` naming how many cycles were lost; a damaged
``/radar/config`` is an error. A ``radarcli process`` output (it has a
``/radar/pipeline`` channel) is refused with a message saying so. A summary
that disagrees with the data is not used: the file is read linearly, with a
:class:`~radarcli.io.mcap_scan.SummaryMismatchWarning`.

The writer's order rule holds on reading too: a ``/radar/adc`` message whose
cycle index is not greater than the last one read (duplicate, reversed or
repeated), or whose time is earlier, is skipped, and the iteration ends with one
:class:`CycleOrderWarning` naming the file, how many were skipped and the first.
The first ``/radar/adc`` message is decoded when the recording is opened: a
payload whose size does not match the config's ``(N, K, S)`` is an error before
any cycle is processed.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.records import Message
from mcap.well_known import MessageEncoding, SchemaEncoding

from radarcli import __version__
from radarcli.errors import (
    RecordingError,
    TruncatedRecordingError,
    WriterClosedError,
    output_error,
)
from radarcli.io import mcap_scan
from radarcli.io.atomic import atomic_path, check_output
from radarcli.io.mcap_codec import (
    ADC_TOPIC,
    CONFIG_TOPIC,
    PIPELINE_TOPIC,
    TRUTH_TOPIC,
    SampleFormat,
    check_config_limits,
    check_sample_format,
    code_outside,
    code_range,
    decode_adc,
    decode_config,
    decode_truth,
    default_sample_format,
    encode_adc,
    encode_config,
    encode_truth,
    is_complex_format,
    is_integer_format,
    time_to_ns,
    volts_per_code,
)
from radarcli.io.mcap_writer import McapWriter
from radarcli.io.schemas import schema_bytes
from radarcli.products import TruthObject
from radarcli.radar import RadarConfig

__all__ = [
    "ADC_TOPIC",
    "CONFIG_TOPIC",
    "METADATA_NAME",
    "TRUTH_TOPIC",
    "CorruptChunkWarning",
    "Cycle",
    "CycleOrderWarning",
    "MalformedMessageWarning",
    "Recording",
    "RecordingWriter",
    "TruncatedRecordingWarning",
    "TruthObject",
    "open_recording",
]

METADATA_NAME = "radarcli"
#: The metadata record holding a copy of the ``/radar/config`` message (its JSON under
#: ``"json"``): metadata records are outside the chunks, so a recording whose first chunk
#: is damaged still has its radar configuration, and the cycles of its other chunks.
CONFIG_COPY_NAME = "radarcli.radar_config"
_SCHEMAS = {
    CONFIG_TOPIC: "radarcli.RadarConfig",
    ADC_TOPIC: "radarcli.AdcCycle",
    TRUTH_TOPIC: "radarcli.GroundTruth",
}


class TruncatedRecordingWarning(UserWarning):
    """A recording ends before its summary; only its complete messages were read."""


class CorruptChunkWarning(UserWarning):
    """A damaged chunk of an indexed recording was skipped; its cycles are lost."""


class MalformedMessageWarning(UserWarning):
    """``/radar/adc`` or ground-truth messages that failed validation (size, shape,
    non-finite samples, fields) were skipped; the other cycles were read."""


class CycleOrderWarning(UserWarning):
    """``/radar/adc`` messages whose cycle index did not increase (or time went back) were
    skipped: the writer refuses them, so the reader does not pass them on."""


@dataclass(frozen=True)
class Cycle:
    """One radar cycle read from a recording.

    Attributes
    ----------
    index : int
        Cycle counter from the recording (gaps possible).
    time_ns : int
        Log time, ns since 1970 (exact: the MCAP log time); ``time_s`` is it in seconds.
    adc : ndarray
        ``(N, K, S)`` complex64 (complex ADC) or float32 (real ADC), volts.
    truth : tuple of TruthObject or None
        Ground truth of this cycle; None when the recording has no
        ``/ground_truth/targets`` (or none for this cycle).
    """

    index: int
    time_ns: int
    adc: np.ndarray
    truth: tuple[TruthObject, ...] | None

    @property
    def time_s(self) -> float:
        """Log time in seconds (``time_ns / 1e9``: within 0.24 us at today's Unix times)."""
        return self.time_ns / 1e9


# ---- writer ------------------------------------------------------------------------------


class RecordingWriter:
    """Write a recording atomically (temporary file, renamed on success).

    Parameters
    ----------
    path : str or PathLike
        Output ``.mcap`` file. Refused if it exists, unless ``force``.
    config : RadarConfig
        Radar configuration, written to ``/radar/config``.
    force : bool
        Overwrite an existing ``path``.
    metadata : dict[str, str], optional
        Provenance (scenario, seed, source files, ...) for the ``radarcli``
        metadata record; ``radarcli_version`` is added automatically.
    sample_format : {"ci16_le", "ri16_le", "cf32_le", "rf32_le"}, optional
        Stored SigMF datatype. Default: ``*i16_le`` codes when
        ``1 <= config.adc_bits <= 16``, else ``*f32_le`` volts; ``c`` for complex ADC.
    chunk_size_bytes : int
        Uncompressed size at which an MCAP chunk is closed (default 1 MiB).
    zstd_level : int
        Chunk compression level (default 3, as the mcap library; 1 is about twice as
        fast, for a live capture that must keep up with the radar).

    Use as a context manager; on an exception nothing appears under ``path``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        config: RadarConfig,
        *,
        force: bool = False,
        metadata: dict[str, str] | None = None,
        sample_format: str | None = None,
        chunk_size_bytes: int = 1024 * 1024,
        zstd_level: int = 3,
    ) -> None:
        self.path = Path(path)
        self._force = bool(force)
        check_output(self.path, force=self._force)  # fail early; atomic_path checks again
        if not isinstance(config, RadarConfig):
            raise RecordingError(
                f"{self.path}: config must be a RadarConfig, got {type(config).__name__}"
            )
        # The writer refuses what the reader refuses (radarcli.io.mcap_codec's limits).
        check_config_limits(config, source=f"{self.path}: radar config")
        self.config = config
        meta = dict(metadata or {})
        for key, value in meta.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise RecordingError(
                    f"{self.path}: metadata {key!r} = {value!r} must map str to str"
                )
        meta["radarcli_version"] = __version__
        self.metadata = meta
        fmt = default_sample_format(config) if sample_format is None else sample_format
        self.sample_format: SampleFormat = check_sample_format(
            fmt, config, source=f"{self.path}: sample_format"
        )
        if not isinstance(chunk_size_bytes, int) or chunk_size_bytes < 1024:
            raise RecordingError(
                f"{self.path}: chunk_size_bytes = {chunk_size_bytes!r} must be an int >= 1024"
            )
        self._chunk_size = chunk_size_bytes
        if not isinstance(zstd_level, int) or not 1 <= zstd_level <= 22:
            raise RecordingError(f"{self.path}: zstd_level = {zstd_level!r} must be 1..22")
        self._zstd_level = zstd_level
        self._stack: contextlib.ExitStack | None = None
        self._writer: McapWriter | None = None
        self._channels: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._config_written = False
        self._metadata_changed = False
        self._last: dict[str, tuple[int, int]] = {}  # topic -> (index, time_ns)
        self.num_cycles = 0

    def __enter__(self) -> RecordingWriter:
        with contextlib.ExitStack() as stack:
            tmp = stack.enter_context(atomic_path(self.path, force=self._force))
            stream = stack.enter_context(tmp.open("wb"))
            # zstd level 3 by default, as the mcap library writes: recordings are compressed
            # once and read many times (process outputs use level 1)
            writer = McapWriter(
                stream, chunk_size_bytes=self._chunk_size, zstd_level=self._zstd_level
            )
            writer.start(profile="", library=f"radarcli {__version__}")
            for topic, name in _SCHEMAS.items():
                self._schema_ids[topic] = writer.register_schema(
                    name=name, encoding=SchemaEncoding.JSONSchema, data=schema_bytes(name)
                )
            for topic in (CONFIG_TOPIC, ADC_TOPIC):
                self._channels[topic] = writer.register_channel(
                    topic, MessageEncoding.JSON, self._schema_ids[topic]
                )
            writer.add_metadata(METADATA_NAME, self.metadata)
            writer.add_metadata(CONFIG_COPY_NAME, {"json": encode_config(self.config).decode()})
            stack.push(self._finish)  # before the stream closes and the temporary is renamed
            self._stack, self._writer = stack.pop_all(), writer
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.__exit__(exc_type, exc, tb)  # the ExitStack idiom of a class's own with block

    def _finish(self, exc_type: type[BaseException] | None, *_: object) -> bool:
        """Finish the MCAP file unless an error is on its way (then it is only closed)."""
        try:
            if exc_type is None:
                with self._output_errors():
                    self._write_config(0)  # a recording without cycles still has its config
                    writer = self._require_open()
                    if self._metadata_changed:
                        writer.add_metadata(METADATA_NAME, self.metadata)
                    writer.finish()
        finally:
            self._writer = None
        return False

    @contextlib.contextmanager
    def _output_errors(self) -> Iterator[None]:
        """A file-system error while writing (disk full) as one line naming the recording."""
        try:
            yield
        except OSError as err:
            raise output_error(self.path, err, "recording") from err

    def update_metadata(self, entries: dict[str, str]) -> None:
        """Add or change metadata entries; the full record is written again on closing."""
        for key, value in entries.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise RecordingError(
                    f"{self.path}: metadata {key!r} = {value!r} must map str to str"
                )
        self.metadata.update(entries)
        self._metadata_changed = True

    # -- messages --
    def _require_open(self) -> McapWriter:
        if self._writer is None:
            raise WriterClosedError(
                f"{self.path}: write outside the with block (use RecordingWriter as a context "
                "manager)"
            )
        return self._writer

    def _write_config(self, time_ns: int) -> None:
        if not self._config_written:
            self._require_open().add_message(
                self._channels[CONFIG_TOPIC], time_ns, encode_config(self.config), time_ns, 0
            )
            self._config_written = True

    def _check_order(self, topic: str, index: int, time: float | np.datetime64) -> int:
        source = f"{self.path}: {topic}"
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or index < 0:
            raise RecordingError(f"{source}: cycle index = {index!r} must be an integer >= 0")
        time_ns = time_to_ns(time, source=f"{source} (cycle {index})")
        last = self._last.get(topic)
        if last is not None and (index <= last[0] or time_ns < last[1]):
            raise RecordingError(
                f"{source}: cycle {index} at {time_ns / 1e9} s follows cycle {last[0]} "
                f"at {last[1] / 1e9} s: "
                "cycle indices must increase and times must not decrease"
            )
        self._last[topic] = (int(index), time_ns)
        return time_ns

    def write_cycle(self, index: int, time: float | np.datetime64, adc: np.ndarray) -> None:
        """Append one ADC cycle.

        Parameters
        ----------
        index : int
            Cycle counter (>= 0, increasing; gaps allowed).
        time : float or numpy.datetime64
            Cycle time (non-decreasing): Unix seconds, or an exact ``datetime64`` (see
            :func:`radarcli.io.mcap_codec.time_to_ns`); becomes the log time.
        adc : ndarray
            Volts, ``(N, K, S)`` complex (complex ADC) or real float (real ADC);
            quantized to ``adc_bits`` (rounded, clipped at full scale) for integer
            formats. Or integer ADC codes: ``(N, K, S)`` for a real ADC,
            ``(N, K, S, 2)`` (I, Q last) for a complex ADC, written as-is.
        """
        writer = self._require_open()
        time_ns = self._check_order(ADC_TOPIC, index, time)
        samples = self._stored_samples(index, np.asarray(adc))
        self._write_config(time_ns)
        data = encode_adc(int(index), time_ns, samples, self.sample_format)
        with self._output_errors():
            writer.add_message(
                self._channels[ADC_TOPIC], time_ns, data, time_ns, int(index) % 2**32
            )
        self.num_cycles += 1

    def _stored_samples(self, index: int, adc: np.ndarray) -> np.ndarray:
        cfg, fmt = self.config, self.sample_format
        src = f"{self.path}: /radar/adc cycle {index}"
        shape = (cfg.chirps_per_cycle, cfg.num_channels, cfg.samples_per_chirp)
        if np.issubdtype(adc.dtype, np.integer):
            if not is_integer_format(fmt):
                raise RecordingError(f"{src}: integer samples given but sample_format is {fmt!r}")
            want = (*shape, 2) if is_complex_format(fmt) else shape
            if adc.shape != want:
                raise RecordingError(
                    f"{src}: integer codes have shape {adc.shape}, expected {want}"
                )
            if adc.dtype == np.int16 and cfg.adc_bits == 16:
                return adc.astype("<i2", copy=False)  # every int16 is a 16-bit code
            bad = code_outside(adc, cfg.adc_bits)
            if bad is not None:
                lo, hi = code_range(cfg.adc_bits)
                raise RecordingError(
                    f"{src}: code {int(bad)} outside the {cfg.adc_bits}-bit range {lo}..{hi}"
                )
            return adc.astype("<i2")
        if not np.issubdtype(adc.dtype, np.floating) and not np.iscomplexobj(adc):
            raise RecordingError(f"{src}: dtype {adc.dtype} is neither float, complex nor integer")
        if adc.shape != shape:
            raise RecordingError(f"{src}: shape {adc.shape} does not match (N, K, S) = {shape}")
        if np.iscomplexobj(adc) != (cfg.adc_kind == "complex"):
            raise RecordingError(
                f"{src}: dtype {adc.dtype} does not match adc_kind = {cfg.adc_kind!r}"
            )
        if not np.isfinite(adc).all():
            raise RecordingError(f"{src}: samples contain NaN or infinity")
        if not is_integer_format(fmt):
            return adc.astype(np.complex64 if is_complex_format(fmt) else np.float32)
        parts = np.stack([adc.real, adc.imag], axis=-1) if np.iscomplexobj(adc) else adc
        codes = np.clip(np.rint(parts / volts_per_code(cfg)), *code_range(cfg.adc_bits))
        return codes.astype("<i2")

    def write_truth(
        self, index: int, time: float | np.datetime64, objects: Sequence[TruthObject]
    ) -> None:
        """Append the ground truth of cycle ``index`` (simulated recordings; ``time`` as
        :meth:`write_cycle`'s)."""
        writer = self._require_open()
        objs = tuple(objects)
        for i, obj in enumerate(objs):
            if not isinstance(obj, TruthObject):
                raise RecordingError(
                    f"{self.path}: {TRUTH_TOPIC} cycle {index}: objects[{i}] is a "
                    f"{type(obj).__name__}, expected TruthObject"
                )
        time_ns = self._check_order(TRUTH_TOPIC, index, time)
        if TRUTH_TOPIC not in self._channels:
            self._channels[TRUTH_TOPIC] = writer.register_channel(
                TRUTH_TOPIC, MessageEncoding.JSON, self._schema_ids[TRUTH_TOPIC]
            )
        self._write_config(time_ns)
        data = encode_truth(int(index), time_ns, objs)
        with self._output_errors():
            writer.add_message(
                self._channels[TRUTH_TOPIC], time_ns, data, time_ns, int(index) % 2**32
            )

    def add_attachment(
        self, name: str, data: bytes, media_type: str = "application/octet-stream"
    ) -> None:
        """Attach a file (scenario TOML, capture settings, ...) to the recording."""
        writer = self._require_open()
        if not isinstance(name, str) or not name:
            raise RecordingError(
                f"{self.path}: attachment name {name!r} must be a non-empty string"
            )
        if not isinstance(data, bytes | bytearray):
            raise RecordingError(f"{self.path}: attachment {name!r} data must be bytes")
        last = max((t for _, t in self._last.values()), default=0)
        writer.add_attachment(
            create_time=0, log_time=last, name=name, media_type=media_type, data=bytes(data)
        )


# ---- reader ------------------------------------------------------------------------------


class Recording:
    """An open recording (from :func:`open_recording`); a context manager.

    Attributes
    ----------
    path : Path
        The file.
    config : RadarConfig
        Radar configuration from ``/radar/config``.
    metadata : dict[str, str]
        The ``radarcli`` metadata record (empty if the file has none).
    has_truth : bool
        True when the file has a ``/ground_truth/targets`` channel.
    num_cycles : int or None
        ``/radar/adc`` message count from the summary; None when truncated.
    truncated : bool
        True when the file ends before its summary (or has none).
    recovered_cycles : int
        Complete ``/radar/adc`` messages in the file (== num_cycles when not truncated).
    message_counts : dict[str, int]
        Messages per topic (complete ones, for a truncated file).
    channels : dict[str, str]
        Schema name per topic (empty string for a channel without schema).
    start_time_s, end_time_s : float or None
        First and last message log time, in seconds (None when there are no messages).

    ``overview`` (from :func:`radarcli.io.mcap_scan.overview`) saves reading the
    file's summary again when the caller already has it.
    """

    def __init__(
        self,
        path: Path,
        *,
        strict: bool = False,
        overview: mcap_scan.McapOverview | None = None,
    ) -> None:
        self.path = path
        self._closed = False
        view = mcap_scan.overview(path) if overview is None else overview
        self._summary = view.summary
        self._indexed = view.summary is not None
        self.truncated = view.truncated
        self.message_counts = dict(view.message_counts)
        if not view.channels and self.truncated:
            where = (
                f"truncated at byte {view.size_bytes}"
                if view.damaged_at is None
                else f"damaged: the record read at byte {view.damaged_at} claims more bytes "
                f"than the file's {view.size_bytes}"
            )
            raise RecordingError(
                f"{path}: {where}, before any channel record: "
                f"no {CONFIG_TOPIC} or {ADC_TOPIC} message recovered"
            )
        self._check_channels(list(view.channels.values()), view.schemas)
        self._strict = strict
        data, source = self._config_message(view)
        self.config = decode_config(data, source=source)
        self._check_first_cycle(view)
        self.metadata: dict[str, str] = {}
        for record in view.metadata:
            if record.name == METADATA_NAME:
                self.metadata = dict(record.metadata)
        self.recovered_cycles = self.message_counts.get(ADC_TOPIC, 0)
        self.num_cycles: int | None = None if self.truncated else self.recovered_cycles
        start, end = view.start_time_ns, view.end_time_ns
        self._start_ns = start
        self.start_time_s = None if start is None else start / 1e9
        self.end_time_s = None if end is None else end / 1e9
        if self.truncated and strict:
            raise TruncatedRecordingError(
                f"{path}: recording is truncated (no summary section); "
                f"{self.recovered_cycles} complete cycles are recoverable without strict mode"
            )

    def _config_message(self, view: mcap_scan.McapOverview) -> tuple[bytes, str]:
        """The ``/radar/config`` message and its source; from the copy in the metadata
        record :data:`CONFIG_COPY_NAME` (with a :class:`CorruptChunkWarning`) when the chunk
        holding the message is damaged."""
        try:
            first = mcap_scan.first_message(view, CONFIG_TOPIC)
        except RecordingError as err:
            copies = [r.metadata.get("json") for r in view.metadata if r.name == CONFIG_COPY_NAME]
            if not copies or copies[0] is None:
                raise
            warnings.warn(
                CorruptChunkWarning(
                    f"{err}; the radar configuration is read from its copy "
                    f"(metadata record {CONFIG_COPY_NAME!r})"
                ),
                stacklevel=4,
            )
            return copies[0].encode(), f"{self.path}: metadata {CONFIG_COPY_NAME}"
        if first is None:
            which = "message" if self._indexed else "complete message"
            raise RecordingError(f"{self.path}: channel {CONFIG_TOPIC} has no {which}")
        return first.data, f"{self.path}: {CONFIG_TOPIC}"

    def _check_first_cycle(self, view: mcap_scan.McapOverview) -> None:
        """Decode the first ``/radar/adc`` message: its size must match the config.

        Run at open time, so that nothing sized from the config (a header could
        claim any dimensions) is allocated for data that does not have them. A
        chunk too damaged to read is left to :meth:`cycles` (skipped with a warning).
        """
        try:
            message = mcap_scan.first_message(view, ADC_TOPIC)
        except RecordingError:
            return
        if message is not None:
            decode_adc(message.data, self.config, source=f"{self.path}: {ADC_TOPIC}")

    def _check_channels(self, channels: list[Any], schemas: dict[int, Any]) -> None:
        by_topic = {c.topic: c for c in channels}
        if PIPELINE_TOPIC in by_topic:
            raise RecordingError(
                f"{self.path}: is a radarcli process output, not a recording "
                f"(it has a {PIPELINE_TOPIC} channel; `radarcli info` summarises it)"
            )
        for topic in (CONFIG_TOPIC, ADC_TOPIC):
            if topic not in by_topic:
                found = ", ".join(sorted(by_topic)) or "none"
                raise RecordingError(
                    f"{self.path}: channel {topic} is missing (channels: {found}); "
                    "not a radarcli recording"
                )
        for topic, channel in by_topic.items():
            if topic not in _SCHEMAS:
                continue
            if channel.message_encoding != MessageEncoding.JSON:
                raise RecordingError(
                    f"{self.path}: channel {topic} has message encoding "
                    f"{channel.message_encoding!r}, expected 'json'"
                )
            schema = schemas.get(channel.schema_id)
            if schema is None or schema.name != _SCHEMAS[topic]:
                name = None if schema is None else schema.name
                raise RecordingError(
                    f"{self.path}: channel {topic} has schema {name!r}, "
                    f"expected {_SCHEMAS[topic]!r}"
                )
        self.has_truth = TRUTH_TOPIC in by_topic
        self.channels = {
            c.topic: (schemas[c.schema_id].name if c.schema_id in schemas else "") for c in channels
        }

    @property
    def duration_s(self) -> float:
        """Span of message log times, last minus first, in seconds (0 for an empty recording)."""
        if self.start_time_s is None or self.end_time_s is None:
            return 0.0
        return self.end_time_s - self.start_time_s

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Mark the recording closed; later :meth:`cycles` calls raise."""
        self._closed = True

    def cycles(
        self, start: int = 0, stop: int | None = None, *, truth: bool = True
    ) -> Iterator[Cycle]:
        """Yield cycles ``start`` to ``stop`` (positions in the file, like slicing), lazily.

        ``truth=False`` leaves the ground truth unread (``Cycle.truth`` is None),
        for callers that do not use it.

        Each call opens its own file handle and holds one MCAP chunk at a time, so
        memory does not grow with the recording's length. Ground truth is paired
        with the ``/radar/adc`` message of the same cycle index. For a truncated
        file the generator yields the complete cycles and then warns with a
        :class:`TruncatedRecordingWarning` naming how many were recovered. In an
        indexed file a damaged chunk is skipped with a :class:`CorruptChunkWarning`,
        and a message that fails validation with a :class:`MalformedMessageWarning`
        (both raise instead when the recording was opened strict).

        Raises
        ------
        RecordingError
            With ``strict``, on a message that fails validation (payload size, shape,
            non-finite samples...) or a damaged chunk; always on a damaged chunk in a file
            without summary.
        """
        if self._closed:
            raise RecordingError(f"{self.path}: recording is closed")
        if start < 0 or (stop is not None and stop < start):
            raise RecordingError(
                f"{self.path}: cycles(start={start}, stop={stop}) needs 0 <= start <= stop"
            )
        return self._iter_cycles(start, stop, truth and self.has_truth)

    def _iter_cycles(self, start: int, stop: int | None, truth: bool) -> Iterator[Cycle]:
        skipped: list[str] = []
        bad: list[str] = []  # malformed messages skipped (this pass's own: passes may interleave)
        with mcap_scan.open_binary(self.path) as stream:
            yield from itertools.islice(self._merged(stream, truth, skipped, bad), start, stop)
            exhausted = stop is None or (self.recovered_cycles <= stop)
        if bad:
            warnings.warn(
                MalformedMessageWarning(
                    f"skipped {len(bad)} malformed messages: {bad[0]}"
                    + (f" and {len(bad) - 1} more" if len(bad) > 1 else "")
                ),
                stacklevel=2,
            )
        if skipped:
            warnings.warn(
                CycleOrderWarning(
                    f"{self.path}: skipped {len(skipped)} {ADC_TOPIC} messages out of order "
                    f"(cycle indices must increase and times must not decrease): {skipped[0]}"
                    + (f" and {len(skipped) - 1} more" if len(skipped) > 1 else "")
                ),
                stacklevel=2,
            )
        if self.truncated and exhausted:
            warnings.warn(
                TruncatedRecordingWarning(
                    f"{self.path}: recording is truncated (no summary section): recovered "
                    f"{self.recovered_cycles} complete cycles"
                ),
                stacklevel=2,
            )

    def _messages(self, stream: IO[bytes], truth: bool) -> Iterator[tuple[str, Any]]:
        topics = {ADC_TOPIC, TRUTH_TOPIC} if truth else {ADC_TOPIC}
        if self._summary is None:
            yield from mcap_scan.iter_topic_messages(self.path, stream, topics)
            return
        summary = self._summary
        mcap_scan.check_magic(self.path, stream)
        ids = {cid: c.topic for cid, c in summary.channels.items() if c.topic in topics}
        adc_ids = {cid for cid, topic in ids.items() if topic == ADC_TOPIC}
        for number, chunk_index in mcap_scan.chunks_in_order(summary):
            if not mcap_scan.chunk_has_channels(chunk_index, set(ids)):
                continue
            read = 0  # /radar/adc messages of this chunk already yielded
            try:
                for record in mcap_scan.read_chunk(
                    self.path, stream, chunk_index, number, channels=summary.channels
                ):
                    if isinstance(record, Message) and record.channel_id in ids:
                        read += record.channel_id in adc_ids
                        yield ids[record.channel_id], record
            except mcap_scan.CorruptChunkError as err:
                counts = [mcap_scan.count_chunk_messages(stream, chunk_index, i) for i in adc_ids]
                lost = None if None in counts else sum(c for c in counts if c is not None)
                origin = 0 if self._start_ns is None else self._start_ns
                t0 = (chunk_index.message_start_time - origin) / 1e9
                t1 = (chunk_index.message_end_time - origin) / 1e9
                count = "an unknown number of" if lost is None else str(max(lost - read, 0))
                span = f"{t0:.3f} s to {t1:.3f} s after the first message"
                if self._strict:
                    why = f"{err}: {count} cycles lost ({span}; strict mode)"
                    raise RecordingError(why) from None
                rest = "the rest of it" if read else "it"
                warnings.warn(
                    CorruptChunkWarning(f"{err}; skipped {rest}: {count} cycles lost ({span})"),
                    stacklevel=4,
                )

    def _decoded(self, bad: list[str], decoder: Any, data: bytes, *args: Any, source: str) -> Any:
        """``decoder(data, *args, source=source)``, or None for a message that fails its
        validation: skipped (warned once per pass) unless the recording was opened strict."""
        try:
            return decoder(data, *args, source=source)
        except RecordingError as err:
            if self._strict:
                raise
            bad.append(str(err))
            return None

    def _merged(
        self, stream: IO[bytes], truth: bool, skipped: list[str], bad: list[str]
    ) -> Iterator[Cycle]:
        pending: Cycle | None = None  # adc waiting for its truth
        truths: dict[int, tuple[TruthObject, ...]] = {}
        last: tuple[int, int] | None = None  # (index, time_ns) of the last accepted cycle
        adc_source, truth_source = f"{self.path}: {ADC_TOPIC}", f"{self.path}: {TRUTH_TOPIC}"
        for topic, message in self._messages(stream, truth):
            if topic == ADC_TOPIC:
                decoded = self._decoded(
                    bad, decode_adc, message.data, self.config, source=adc_source
                )
                if decoded is None:
                    continue
                index, time_ns, adc = decoded
                if last is not None and (index <= last[0] or time_ns < last[1]):
                    # the writer's rule (RecordingWriter._check_order), applied on reading
                    skipped.append(
                        f"cycle {index} at {time_ns / 1e9:.9g} s after cycle {last[0]} "
                        f"at {last[1] / 1e9:.9g} s"
                    )
                    continue
                last = (index, time_ns)
                if pending is not None:
                    yield pending
                    pending = None
                cycle = Cycle(index=index, time_ns=time_ns, adc=adc, truth=None)
                if not truth:
                    yield cycle
                elif index in truths:
                    yield Cycle(index, time_ns, adc, truths.pop(index))
                else:
                    pending = cycle
                for stale in [k for k in truths if k < index]:
                    del truths[stale]
            else:
                truth_msg = self._decoded(bad, decode_truth, message.data, source=truth_source)
                if truth_msg is None:
                    continue
                index, objects = truth_msg
                if pending is not None and pending.index == index:
                    yield Cycle(index, pending.time_ns, pending.adc, objects)
                    pending = None
                else:
                    truths[index] = objects
        if pending is not None:
            yield pending


def open_recording(path: str | os.PathLike[str], *, strict: bool = False) -> Recording:
    """Open a recording for streaming.

    Parameters
    ----------
    path : str or PathLike
        An MCAP file written by :class:`RecordingWriter` (or any writer of the same channels).
    strict : bool
        Raise :class:`~radarcli.errors.TruncatedRecordingError` for a truncated
        file instead of reading what it holds, and, while reading cycles, a
        :class:`~radarcli.errors.RecordingError` for a damaged chunk or a malformed
        message instead of skipping it with a warning.

    Raises
    ------
    RecordingError
        Missing, unreadable, empty or non-MCAP file; missing ``/radar/config`` or
        ``/radar/adc``; a ``radarcli process`` output; invalid or damaged
        configuration message.
    """
    return Recording(Path(path), strict=strict)
