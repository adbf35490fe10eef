"""TI mmWave parameters: mmWave SDK ``.cfg`` files (and, via :mod:`radarcli.capture.studio`,
mmWave Studio JSON setup files).

Both are read into one frozen :class:`TiProfile` (SI units), which
:func:`to_radar_config` maps onto :class:`radarcli.radar.RadarConfig`:

===================  ===============================================================
RadarConfig          TI parameter
===================  ===============================================================
carrier_hz           profileCfg startFreq (GHz)
bandwidth_hz         freqSlopeConst (MHz/us) * rampEndTime (us)
chirp_duration_s     rampEndTime
chirp_period_s       (idleTime + rampEndTime) * chirps per loop (time between two
                     chirps of the same TX in TDM-MIMO)
sample_rate_hz       digOutSampleRate (ksps)
samples_per_chirp    numAdcSamples
chirps_per_cycle     frameCfg numLoops (one loop = one snapshot)
cycle_period_s       frameCfg framePeriodicity (ms)
num_channels         virtual azimuth elements (:mod:`radarcli.capture.devices`)
adc_kind             adcCfg adcOutputFmt: 0 real, 1 complex1x, 2 complex2x
adc_bits             16 (only 16-bit captures are supported)
adc_full_scale_v     1.0 (volts = codes / 32768)
field_of_view_deg    the board antenna's documented azimuth half-angle
                     (:attr:`DeviceFamily.azimuth_fov_deg`, 60 for TI's boards)
array_model_error_db the raw virtual array's model-error leak, -10 dB
                     (:attr:`DeviceFamily.array_model_error_db`: uncalibrated)
===================  ===============================================================
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

from radarcli.capture.devices import DeviceFamily, VirtualArray, virtual_array
from radarcli.checks import invalid
from radarcli.errors import CaptureError, ConfigError
from radarcli.radar import RadarConfig

AdcFormat = Literal["real", "complex1x", "complex2x"]
IqOrder = Literal["iq", "qi"]

_ADC_FORMATS: tuple[AdcFormat, ...] = ("real", "complex1x", "complex2x")

#: highest chirp index of a frame: TI's mmWave devices hold 512 chirp configurations
MAX_CHIRP_INDEX = 511
#: most loops per frame (frameCfg numLoops, mmWave SDK user guide: 1 to 255)
MAX_LOOPS = 255


@dataclass(frozen=True)
class TiProfile:
    """The TI chirp/frame configuration that matters for raw data, in SI units.

    Attributes
    ----------
    source : str
        File it came from (for messages and provenance).
    platform : str or None
        Device named by the file (``% Platform:xWR18xx``), if any.
    rx_mask, tx_mask : int
        Enabled receivers / transmitters (bit 0 = RX1 / TX1).
    adc_format : {"real", "complex1x", "complex2x"}
    iq_order : {"iq", "qi"}
        Which of I and Q comes first in the raw data.
    start_freq_hz, slope_hz_per_s, sample_rate_hz : float
    idle_time_s, adc_start_time_s, ramp_end_time_s : float
    samples_per_chirp : int
    chirp_tx : tuple of int
        0-based transmitter of each chirp in one loop (chirpStart..chirpEnd).
    num_loops, num_frames : int
        ``num_frames = 0`` means "until stopped".
    frame_period_s : float
    """

    source: str
    platform: str | None
    rx_mask: int
    tx_mask: int
    adc_format: AdcFormat
    iq_order: IqOrder
    start_freq_hz: float
    slope_hz_per_s: float
    sample_rate_hz: float
    idle_time_s: float
    adc_start_time_s: float
    ramp_end_time_s: float
    samples_per_chirp: int
    chirp_tx: tuple[int, ...]
    num_loops: int
    num_frames: int
    frame_period_s: float

    def __post_init__(self) -> None:
        src = self.source
        if self.adc_format not in _ADC_FORMATS:
            raise invalid(
                CaptureError, src, "adc_format", self.adc_format, f"must be one of {_ADC_FORMATS}"
            )
        if self.iq_order not in get_args(IqOrder):
            raise invalid(CaptureError, src, "iq_order", self.iq_order, "must be 'iq' or 'qi'")
        if not 0 < self.rx_mask < 16:
            raise invalid(
                CaptureError,
                src,
                "rxChannelEn",
                self.rx_mask,
                "must enable 1..4 receivers (mask 1..15)",
            )
        if self.tx_mask <= 0:
            raise invalid(
                CaptureError,
                src,
                "txChannelEn",
                self.tx_mask,
                "must enable at least one transmitter",
            )
        for name in ("start_freq_hz", "sample_rate_hz", "ramp_end_time_s", "frame_period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise invalid(CaptureError, src, name, value, "must be > 0")
        if self.slope_hz_per_s == 0 or not math.isfinite(self.slope_hz_per_s):
            raise invalid(
                CaptureError, src, "freqSlopeConst", self.slope_hz_per_s, "must be non-zero"
            )
        if self.idle_time_s < 0:
            raise invalid(CaptureError, src, "idleTime", self.idle_time_s, "must be >= 0")
        if self.samples_per_chirp < 2 or self.samples_per_chirp % 2:
            raise invalid(
                CaptureError, src, "numAdcSamples", self.samples_per_chirp, "must be even and >= 2"
            )
        if not self.chirp_tx:
            raise invalid(CaptureError, src, "chirps per loop", 0, "must be >= 1")
        for tx in self.chirp_tx:
            if not self.tx_mask >> tx & 1:
                raise invalid(
                    CaptureError,
                    src,
                    "chirp TX",
                    f"TX{tx + 1}",
                    f"not enabled in txChannelEn {self.tx_mask}",
                )
        if not 1 <= self.num_loops <= MAX_LOOPS:
            raise invalid(
                CaptureError, src, "numLoops", self.num_loops, f"must be in 1..{MAX_LOOPS}"
            )
        if self.num_frames < 0:
            raise invalid(CaptureError, src, "numFrames", self.num_frames, "must be >= 0")

    @property
    def rx_indices(self) -> tuple[int, ...]:
        return tuple(i for i in range(4) if self.rx_mask >> i & 1)

    @property
    def num_rx(self) -> int:
        return len(self.rx_indices)

    @property
    def chirps_per_loop(self) -> int:
        return len(self.chirp_tx)

    @property
    def is_complex(self) -> bool:
        return self.adc_format != "real"

    @property
    def bytes_per_frame(self) -> int:
        """loops x chirps per loop x RX x samples x (2 if complex) x 2 bytes."""
        iq = 2 if self.is_complex else 1
        return self.num_loops * self.chirps_per_loop * self.num_rx * self.samples_per_chirp * iq * 2


def to_radar_config(profile: TiProfile, device: DeviceFamily) -> tuple[RadarConfig, VirtualArray]:
    """Map a TI profile onto a :class:`RadarConfig` and the virtual array order.

    ``snr_ref_db``, ``ref_range_m`` and ``ref_rcs_dbsm`` are simulation
    parameters a capture cannot know: they keep their defaults.
    ``field_of_view_deg`` is the board antenna's (``device.azimuth_fov_deg``),
    ``array_model_error_db`` the raw virtual array's (``device.array_model_error_db``).

    Raises
    ------
    CaptureError
        When the TI parameters violate a RadarConfig rule (the message names the
        RadarConfig field and the TI parameters it came from).
    """
    array = virtual_array(device, profile.chirp_tx, profile.rx_indices, source=profile.source)
    single_chirp_s = profile.idle_time_s + profile.ramp_end_time_s
    try:
        config = RadarConfig(
            carrier_hz=profile.start_freq_hz,
            bandwidth_hz=profile.slope_hz_per_s * profile.ramp_end_time_s,
            chirp_duration_s=profile.ramp_end_time_s,
            chirp_period_s=single_chirp_s * profile.chirps_per_loop,
            sample_rate_hz=profile.sample_rate_hz,
            samples_per_chirp=profile.samples_per_chirp,
            chirps_per_cycle=profile.num_loops,
            cycle_period_s=profile.frame_period_s,
            num_channels=array.num_channels,
            element_spacing_wavelengths=array.element_spacing_wavelengths,
            adc_kind="real" if profile.adc_format == "real" else "complex",
            adc_bits=16,
            adc_full_scale_v=1.0,
            field_of_view_deg=device.azimuth_fov_deg,
            array_model_error_db=device.array_model_error_db,
        )
    except ConfigError as err:
        raise CaptureError(
            f"{profile.source}: TI parameters do not make a valid radar configuration: {err} "
            "(carrier=startFreq, bandwidth=slope*rampEndTime, chirp_duration=rampEndTime, "
            "chirp_period=(idleTime+rampEndTime)*chirps per loop, cycle_period=framePeriodicity)"
        ) from None
    return config, array


# ---- mmWave SDK .cfg --------------------------------------------------------

#: argument names of the commands we read (the SDK CLI order)
_CFG_ARGS: dict[str, tuple[str, ...]] = {
    "channelCfg": ("rxChannelEn", "txChannelEn", "cascading"),
    "adcCfg": ("numADCBits", "adcOutputFmt"),
    "adcbufCfg": ("subFrameIdx", "adcOutputFmt", "SampleSwap", "ChanInterleave", "ChirpThreshold"),
    "profileCfg": (
        "profileId",
        "startFreq",
        "idleTime",
        "adcStartTime",
        "rampEndTime",
        "txOutPower",
        "txPhaseShifter",
        "freqSlopeConst",
        "txStartTime",
        "numAdcSamples",
        "digOutSampleRate",
        "hpfCornerFreq1",
        "hpfCornerFreq2",
        "rxGain",
    ),
    "chirpCfg": (
        "startIdx",
        "endIdx",
        "profileId",
        "startFreqVar",
        "freqSlopeVar",
        "idleTimeVar",
        "adcStartTimeVar",
        "txEnableMask",
    ),
    "frameCfg": (
        "chirpStartIdx",
        "chirpEndIdx",
        "numLoops",
        "numFrames",
        "framePeriodicity",
        "triggerSelect",
        "frameTriggerDelay",
    ),
}
_REQUIRED = ("channelCfg", "adcCfg", "profileCfg", "chirpCfg", "frameCfg")
_PLATFORM = re.compile(r"^%\s*Platform\s*:\s*(\S+)", re.IGNORECASE)


@dataclass(frozen=True)
class _Line:
    number: int
    command: str
    values: dict[str, float]


def _parse_line(source: str, number: int, tokens: list[str]) -> _Line:
    command = tokens[0]
    names = _CFG_ARGS[command]
    args = tokens[1:]
    if command == "adcbufCfg" and len(args) == 4:  # SDK 1.x: no subFrameIdx
        names = names[1:]
    if len(args) < len(names):
        raise CaptureError(
            f"{source} line {number}: {command}: expected {len(names)} arguments "
            f"({' '.join(names)}), got {len(args)}"
        )
    values: dict[str, float] = {}
    for name, text in zip(names, args, strict=False):
        try:
            values[name] = float(int(text, 0)) if text.lower().startswith("0x") else float(text)
        except ValueError:
            raise CaptureError(
                f"{source} line {number}: {command}: {name} = {text!r} is not a number"
            ) from None
        if not math.isfinite(values[name]):
            raise CaptureError(f"{source} line {number}: {command}: {name} = {text!r} not finite")
    return _Line(number, command, values)


def _int(line: _Line, name: str, source: str) -> int:
    value = line.values[name]
    if not value.is_integer():
        raise CaptureError(
            f"{source} line {line.number}: {line.command}: {name} = {value!r} must be an integer"
        )
    return int(value)


def _adc_format(code: int, where: str) -> AdcFormat:
    if code not in (0, 1, 2):
        raise CaptureError(
            f"{where}: adcOutputFmt = {code} is unsupported (0 real, 1 complex1x, 2 complex2x)"
        )
    return _ADC_FORMATS[code]


def _check_bits(code: int, where: str) -> None:
    if code != 2:
        bits = {0: "12", 1: "14"}.get(code, str(code))
        raise CaptureError(
            f"{where}: numADCBits = {code} ({bits}-bit) is unsupported: only 16-bit captures "
            "(numADCBits 2) are converted"
        )


@dataclass(frozen=True)
class _ChirpCfg:
    """One chirp configuration entry (``chirpCfg`` line, Studio ``rlChirps[i]``): chirp
    indices ``start..end`` use profile ``profile_id`` and transmitters ``tx_mask``."""

    start: int
    end: int
    profile_id: int
    tx_mask: int
    where: str

    def covers(self, idx: int) -> bool:
        return self.start <= idx <= self.end


def _first_chirp(chirps: list[_ChirpCfg], start: int) -> _ChirpCfg | None:
    """The entry that configures the frame's first chirp ``start`` (the last one wins)."""
    hits = [c for c in chirps if c.covers(start)]
    return hits[-1] if hits else None


def _chirp_tx(
    chirps: list[_ChirpCfg], start: int, end: int, profile_id: int, where: str
) -> tuple[int, ...]:
    """TX (0-based) of chirps start..end from the chirp configuration entries.

    The indices are checked against the device's chirp table (:data:`MAX_CHIRP_INDEX`)
    before the range is expanded, so a hostile file cannot make it cost time or memory.
    """
    for name, value in (("chirpStartIdx", start), ("chirpEndIdx", end)):
        if not 0 <= value <= MAX_CHIRP_INDEX:
            raise invalid(
                CaptureError,
                where,
                name,
                value,
                f"must be in 0..{MAX_CHIRP_INDEX} "
                f"(the {MAX_CHIRP_INDEX + 1} chirp configurations of TI's mmWave devices)",
            )
    if end < start:
        raise CaptureError(f"{where}: chirpEndIdx = {end} < chirpStartIdx = {start}")
    result = []
    for idx in range(start, end + 1):
        hits = [c for c in chirps if c.covers(idx)]
        if not hits:
            raise CaptureError(f"{where}: chirp {idx} of the frame has no chirpCfg")
        c_profile, mask, c_where = hits[-1].profile_id, hits[-1].tx_mask, hits[-1].where
        if c_profile != profile_id:
            raise CaptureError(
                f"{c_where}: chirp {idx} uses profile {c_profile}; frames mixing profiles "
                f"are unsupported (frame uses profile {profile_id})"
            )
        if mask <= 0 or mask & (mask - 1):
            raise CaptureError(
                f"{c_where}: txEnableMask = {mask} enables {bin(mask).count('1')} transmitters "
                "at once; only TDM-MIMO (one TX per chirp) is supported"
            )
        result.append(mask.bit_length() - 1)
    return tuple(result)


def parse_cfg(path: str | Path) -> TiProfile:
    """Read an mmWave SDK CLI configuration (``.cfg``).

    Reads ``channelCfg``, ``adcCfg``, ``adcbufCfg`` (optional: default I first),
    ``profileCfg``, ``chirpCfg`` and ``frameCfg``; ignores every other command;
    takes the device from a ``% Platform:`` comment when present.

    Raises
    ------
    CaptureError
        A missing, malformed or unsupported command, naming the file and line.
    """
    source = str(Path(path))
    platform, lines = _read_cfg(Path(path))
    channel, adc, frame = lines["channelCfg"][-1], lines["adcCfg"][-1], lines["frameCfg"][-1]
    where = f"{source} line {adc.number}: adcCfg"
    _check_bits(_int(adc, "numADCBits", source), where)
    adc_format = _adc_format(_int(adc, "adcOutputFmt", source), where)
    iq_order = _iq_order(lines["adcbufCfg"], adc, adc_format, source)
    prof, chirp_tx = _frame_chirps(lines, frame, source)
    return TiProfile(
        source=source,
        platform=platform,
        rx_mask=_int(channel, "rxChannelEn", source),
        tx_mask=_int(channel, "txChannelEn", source),
        adc_format=adc_format,
        iq_order=iq_order,
        start_freq_hz=prof.values["startFreq"] * 1e9,
        slope_hz_per_s=prof.values["freqSlopeConst"] * 1e12,
        sample_rate_hz=prof.values["digOutSampleRate"] * 1e3,
        idle_time_s=prof.values["idleTime"] * 1e-6,
        adc_start_time_s=prof.values["adcStartTime"] * 1e-6,
        ramp_end_time_s=prof.values["rampEndTime"] * 1e-6,
        samples_per_chirp=_int(prof, "numAdcSamples", source),
        chirp_tx=chirp_tx,
        num_loops=_int(frame, "numLoops", source),
        num_frames=_int(frame, "numFrames", source),
        frame_period_s=frame.values["framePeriodicity"] * 1e-3,
    )


def _read_cfg(p: Path) -> tuple[str | None, dict[str, list[_Line]]]:
    """The ``% Platform:`` device (None if absent) and the parsed lines of each command
    read, in file order; CaptureError for frame modes other than 1 or a missing command."""
    source = str(p)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as err:
        raise CaptureError(f"{source}: cannot read configuration: {err.strerror}") from None
    platform: str | None = None
    lines: dict[str, list[_Line]] = {name: [] for name in _CFG_ARGS}
    for number, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if not stripped:
            continue
        if stripped.startswith("%"):
            m = _PLATFORM.match(stripped)
            if m:
                platform = m.group(1)
            continue
        tokens = stripped.split("%", 1)[0].split()
        if tokens[0] == "dfeDataOutputMode" and tokens[1:2] != ["1"]:
            raise CaptureError(
                f"{source} line {number}: dfeDataOutputMode = {' '.join(tokens[1:])!r} is "
                "unsupported: only frame mode 1 (frameCfg, no advanced/sub-frames) is converted"
            )
        if tokens[0] in _CFG_ARGS:
            lines[tokens[0]].append(_parse_line(source, number, tokens))
    missing = [name for name in _REQUIRED if not lines[name]]
    if missing:
        raise CaptureError(
            f"{source}: missing command {missing[0]!r} (needed: {', '.join(_REQUIRED)})"
        )
    return platform, lines


def _iq_order(bufs: list[_Line], adc: _Line, adc_format: AdcFormat, source: str) -> IqOrder:
    """I/Q order from the last ``adcbufCfg`` (I first without one), which must agree with
    ``adcCfg`` on real or complex samples."""
    if not bufs:
        return "iq"
    buf = bufs[-1]
    buf_complex = _int(buf, "adcOutputFmt", source) == 0
    if buf_complex != (adc_format != "real"):
        raise CaptureError(
            f"{source} line {buf.number}: adcbufCfg: adcOutputFmt = "
            f"{_int(buf, 'adcOutputFmt', source)} ({'complex' if buf_complex else 'real'}) "
            f"contradicts adcCfg line {adc.number} ({adc_format})"
        )
    return "qi" if _int(buf, "SampleSwap", source) == 1 else "iq"


def _frame_chirps(
    lines: dict[str, list[_Line]], frame: _Line, source: str
) -> tuple[_Line, tuple[int, ...]]:
    """The ``profileCfg`` of the frame's chirps and the TX of each chirp of a loop."""
    profiles = {_int(ln, "profileId", source): ln for ln in lines["profileCfg"]}
    chirps = [
        _ChirpCfg(
            _int(ln, "startIdx", source),
            _int(ln, "endIdx", source),
            _int(ln, "profileId", source),
            _int(ln, "txEnableMask", source),
            f"{source} line {ln.number}: chirpCfg",
        )
        for ln in lines["chirpCfg"]
    ]
    start, end = _int(frame, "chirpStartIdx", source), _int(frame, "chirpEndIdx", source)
    first = _first_chirp(chirps, start)
    profile_id = first.profile_id if first else -1
    if first and profile_id not in profiles:
        raise CaptureError(f"{first.where}: profileId = {profile_id} has no profileCfg")
    chirp_tx = _chirp_tx(chirps, start, end, profile_id, f"{source} line {frame.number}: frameCfg")
    return profiles[profile_id], chirp_tx


def load_ti_config(path: str | Path) -> TiProfile:
    """Read a ``.cfg`` (mmWave SDK) or ``.json`` (mmWave Studio) file, chosen by content."""
    p = Path(path)
    try:
        head = p.read_bytes()[:64].lstrip()
    except OSError as err:
        raise CaptureError(f"{p}: cannot read configuration: {err.strerror}") from None
    if p.suffix.lower() == ".json" or head.startswith(b"{"):
        from radarcli.capture.studio import parse_studio_json

        return parse_studio_json(p)
    return parse_cfg(p)
