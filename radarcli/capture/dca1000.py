"""DCA1000 raw ADC data: the byte layouts of each device family, split files, lazy frames.

Samples are little-endian int16 with no header. One frame holds
``loops x chirps_per_loop`` chirps, in time order; each chirp holds the
enabled receivers' samples:

- 2-lane devices (xWR16xx, xWR18xx, IWR6843): per chirp all samples of RX0,
  then RX1, ...; complex samples in groups of two, ``[I(n) I(n+1) Q(n) Q(n+1)]``
  when I comes first (mmWave Studio) or ``[Q(n) Q(n+1) I(n) I(n+1)]`` when Q
  comes first (SDK ``adcbufCfg`` SampleSwap 1); real: ``x(0) x(1) ...``.
- 4-lane devices (xWR12xx/14xx, AWR1243, AWR2243): interleaved per sample,
  ``[I_rx0 .. I_rx3 Q_rx0 .. Q_rx3]`` (Q block first when Q comes first);
  real: ``[x_rx0 .. x_rx3]``.

Captures split by the DCA1000 into ``..._0.bin``, ``..._1.bin``, ... are read
as one stream; frames may straddle file boundaries.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Protocol

import numpy as np

from radarcli.capture import CaptureWarning
from radarcli.capture.devices import Lanes, VirtualArray
from radarcli.capture.tiparams import IqOrder
from radarcli.checks import invalid
from radarcli.errors import CaptureError

_SPLIT = re.compile(r"^(?P<stem>.*)_(?P<index>\d+)$")


@dataclass(frozen=True)
class DcaLayout:
    """How one raw frame is laid out.

    Attributes
    ----------
    lanes : {2, 4}
    is_complex : bool
    iq_order : {"iq", "qi"}
    chirps_per_frame : int
        loops x chirps per loop.
    num_rx : int
        Enabled receivers.
    samples_per_chirp : int
    """

    lanes: Lanes
    is_complex: bool
    iq_order: IqOrder
    chirps_per_frame: int
    num_rx: int
    samples_per_chirp: int

    def __post_init__(self) -> None:
        where = "DCA1000 layout"
        if self.lanes not in (2, 4):
            raise invalid(CaptureError, where, "lanes", self.lanes, "must be 2 or 4")
        if self.iq_order not in ("iq", "qi"):
            raise invalid(CaptureError, where, "iq_order", self.iq_order, "must be 'iq' or 'qi'")
        if self.lanes == 2 and self.is_complex and self.samples_per_chirp % 2:
            raise invalid(
                CaptureError,
                where,
                "samples_per_chirp",
                self.samples_per_chirp,
                "must be even for 2-lane complex data",
            )
        for name in ("chirps_per_frame", "num_rx", "samples_per_chirp"):
            if getattr(self, name) < 1:
                raise invalid(CaptureError, where, name, getattr(self, name), "must be >= 1")

    @property
    def words_per_frame(self) -> int:
        iq = 2 if self.is_complex else 1
        return self.chirps_per_frame * self.num_rx * self.samples_per_chirp * iq

    @property
    def bytes_per_frame(self) -> int:
        return 2 * self.words_per_frame


def decode_frame(words: np.ndarray, layout: DcaLayout) -> np.ndarray:
    """Unpack one frame of raw int16 words into ``(chirps, rx, samples)`` ADC codes.

    Parameters
    ----------
    words : ndarray, int16, shape (layout.words_per_frame,)
    layout : DcaLayout

    Returns
    -------
    ndarray, shape (chirps, rx, samples)
        complex64 (complex modes) or float32 (real mode), integer-valued codes.
    """
    if words.shape != (layout.words_per_frame,):
        raise CaptureError(
            f"DCA1000 frame: got {words.size} int16 words, layout needs {layout.words_per_frame}"
        )
    w = words.astype(np.float32)
    if not layout.is_complex:
        return _real_part(w, layout)
    i_part, q_part = _iq_parts(w, layout)
    out = np.empty(i_part.shape, dtype=np.complex64)
    out.real = i_part
    out.imag = q_part
    return out


def decode_frame_codes(words: np.ndarray, layout: DcaLayout) -> np.ndarray:
    """Like :func:`decode_frame`, but int16 codes, no float conversion (the live recorder's path).

    Returns
    -------
    ndarray, int16
        ``(chirps, rx, samples, 2)`` (I, Q last) for complex modes, ``(chirps, rx, samples)``
        for real mode: the values of :func:`decode_frame`, as the recording stores them.
    """
    if words.shape != (layout.words_per_frame,):
        raise CaptureError(
            f"DCA1000 frame: got {words.size} int16 words, layout needs {layout.words_per_frame}"
        )
    w = words.astype(np.int16, copy=False)
    if not layout.is_complex:
        return np.ascontiguousarray(_real_part(w, layout))
    c, r, s = layout.chirps_per_frame, layout.num_rx, layout.samples_per_chirp
    iq = slice(None) if layout.iq_order == "iq" else slice(None, None, -1)
    if layout.lanes == 2:  # (chirp, rx, pair, I/Q, n/n+1) -> (chirp, rx, pair, n/n+1, I/Q)
        g = w.reshape(c, r, s // 2, 2, 2)[:, :, :, iq, :]
        return np.ascontiguousarray(g.transpose(0, 1, 2, 4, 3)).reshape(c, r, s, 2)
    g = w.reshape(c, s, 2, r)[:, :, iq, :]  # (chirp, sample, I/Q, rx) -> (chirp, rx, sample, I/Q)
    return np.ascontiguousarray(g.transpose(0, 3, 1, 2))


def _real_part(w: np.ndarray, layout: DcaLayout) -> np.ndarray:
    c, r, s = layout.chirps_per_frame, layout.num_rx, layout.samples_per_chirp
    if layout.lanes == 2:
        return w.reshape(c, r, s)
    return np.ascontiguousarray(w.reshape(c, s, r).transpose(0, 2, 1))


def _iq_parts(w: np.ndarray, layout: DcaLayout) -> tuple[np.ndarray, np.ndarray]:
    """I and Q samples ``(chirps, rx, samples)`` of one complex frame (views where possible)."""
    c, r, s = layout.chirps_per_frame, layout.num_rx, layout.samples_per_chirp
    first, second = (0, 1) if layout.iq_order == "iq" else (1, 0)
    if layout.lanes == 2:
        g = w.reshape(c, r, s // 2, 2, 2)  # (..., I/Q, n/n+1)
        return g[:, :, :, first, :].reshape(c, r, s), g[:, :, :, second, :].reshape(c, r, s)
    g = w.reshape(c, s, 2, r)  # (chirp, sample, I/Q, rx)
    return g[:, :, first, :].transpose(0, 2, 1), g[:, :, second, :].transpose(0, 2, 1)


def frame_to_cycle(frame: np.ndarray, array: VirtualArray, chirps_per_loop: int) -> np.ndarray:
    """Reorder a ``(loops * chirps_per_loop, rx, samples)`` frame into an ADC cycle.

    Returns
    -------
    ndarray, shape (loops, K, samples), same dtype as ``frame``
        Channel ``k`` is ``array.channels[k]`` = (chirp in loop, RX slot); loops are snapshots.
        Trailing axes after ``samples`` (the I/Q pair of int16 codes) are kept.
    """
    chirps = frame.shape[0]
    if chirps % chirps_per_loop:
        raise CaptureError(
            f"DCA1000 frame: {chirps} chirps is not a multiple of {chirps_per_loop} chirps per loop"
        )
    loops = frame.reshape(chirps // chirps_per_loop, chirps_per_loop, *frame.shape[1:])
    c_idx = np.array([c for c, _ in array.channels])
    r_idx = np.array([r for _, r in array.channels])
    return np.ascontiguousarray(loops[:, c_idx, r_idx, :])


def split_files(sources: Sequence[str | Path]) -> list[Path]:
    """The files of one capture, in stream order.

    A single ``name_<n>.bin`` source pulls in its siblings ``name_0.bin``,
    ``name_1.bin``, ... (consecutive, from 0); several sources that all end in
    ``_<n>`` are sorted by ``n``; otherwise the given order is kept.
    """
    paths = [Path(s) for s in sources]
    for p in paths:
        if not p.is_file():
            raise CaptureError(f"{p}: capture file not found")
    matches = [_SPLIT.match(p.stem) for p in paths]
    if len(paths) == 1 and matches[0]:
        m = matches[0]
        siblings = []
        index = 0
        while True:
            sib = paths[0].with_name(f"{m['stem']}_{index}{paths[0].suffix}")
            if not sib.is_file():
                break
            siblings.append(sib)
            index += 1
        return siblings if paths[0] in siblings else paths
    if all(matches) and len({m["stem"] for m in matches if m}) == 1:
        return sorted(paths, key=lambda p: int(_SPLIT.match(p.stem)["index"]))  # type: ignore[index]
    return paths


class ByteStream:
    """Several files read as one byte stream, in order (context manager; closes the file).

    Parameters
    ----------
    paths : sequence of Path
    """

    def __init__(self, paths: Sequence[Path]) -> None:
        self.paths = list(paths)
        self.sizes = [p.stat().st_size for p in self.paths]
        self._index = 0
        self._fh: BinaryIO | None = None

    @property
    def total_bytes(self) -> int:
        return sum(self.sizes)

    def read(self, n: int) -> bytes:
        """Read up to ``n`` bytes (fewer only at the end of the last file)."""
        parts = []
        while n > 0 and self._index < len(self.paths):
            if self._fh is None:
                self._fh = self.paths[self._index].open("rb")
            chunk = self._fh.read(n)
            if len(chunk) < n:
                self._fh.close()
                self._fh = None
                self._index += 1
            parts.append(chunk)
            n -= len(chunk)
        return b"".join(parts)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> ByteStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def count_frames(total_bytes: int, layout: DcaLayout, *, source: str, max_frames: int = 0) -> int:
    """Number of whole frames in ``total_bytes``; warn about a partial last frame.

    Raises
    ------
    CaptureError
        Less than one frame, or more frames than the configuration's ``numFrames``
        (``max_frames`` > 0): the file does not fit the configuration.
    """
    per_frame = layout.bytes_per_frame
    frames, rest = divmod(total_bytes, per_frame)
    if frames == 0:
        raise CaptureError(
            f"{source}: {total_bytes} bytes is less than one frame of the configuration "
            f"({per_frame} bytes = {layout.chirps_per_frame} chirps x {layout.num_rx} RX x "
            f"{layout.samples_per_chirp} samples x {2 if layout.is_complex else 1} x 2 bytes)"
        )
    if max_frames and frames > max_frames:
        raise CaptureError(
            f"{source}: {total_bytes} bytes holds {frames} frames of {per_frame} bytes, more than "
            f"numFrames = {max_frames} of the configuration"
        )
    if rest:
        warnings.warn(
            f"{source}: {rest} bytes after {frames} whole frames of {per_frame} bytes: "
            "partial last frame dropped",
            CaptureWarning,
            stacklevel=2,
        )
    return frames


class Readable(Protocol):
    """Anything with ``read(n) -> bytes`` (:class:`ByteStream`, ``pcap.PcapStream``)."""

    def read(self, n: int) -> bytes: ...


def iter_frames(stream: Readable, layout: DcaLayout, num_frames: int) -> Iterator[np.ndarray]:
    """Yield ``num_frames`` decoded frames ``(chirps, rx, samples)`` from ``stream``, lazily."""
    per_frame = layout.bytes_per_frame
    for _ in range(num_frames):
        raw = stream.read(per_frame)
        if len(raw) < per_frame:
            return
        yield decode_frame(np.frombuffer(raw, dtype="<i2"), layout)
