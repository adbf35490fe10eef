"""JSON message codec of radarcli's MCAP channels, with validation on decode.

One function pair per channel (see ``schemas/`` for the message layouts):
``/radar/config`` (:func:`encode_config`, :func:`decode_config`),
``/radar/adc`` (:func:`encode_adc`, :func:`decode_adc`) and
``/ground_truth/targets`` (:func:`encode_truth`, :func:`decode_truth`).
Decoders check what a corrupt or foreign file could get wrong (missing fields,
wrong types, payload size versus shape, non-finite samples) and raise
:class:`~radarcli.errors.RecordingError` naming the source, channel, field and value.
The checks are hand-written so that reading needs no ``jsonschema``; the tests
validate every written message against the schema files as well.
"""

from __future__ import annotations

import base64
import binascii
import json
import math
from typing import Any, Literal, get_args

import numpy as np

from radarcli.errors import ConfigError, RecordingError
from radarcli.io.foxglove_scene import stamp_ns
from radarcli.products import TRUTH_NUMBERS, TruthObject
from radarcli.radar import RadarConfig

CONFIG_TOPIC = "/radar/config"
ADC_TOPIC = "/radar/adc"
TRUTH_TOPIC = "/ground_truth/targets"
#: First channel of a ``radarcli process`` MCAP output (not a recording).
PIPELINE_TOPIC = "/radar/pipeline"

SampleFormat = Literal["ci16_le", "ri16_le", "cf32_le", "rf32_le"]
_SAMPLE_FORMATS = frozenset(get_args(SampleFormat))  # checked per message: get_args is slow

#: numpy dtype of one stored scalar (an I or Q value for complex formats)
_SCALAR_DTYPE: dict[str, str] = {
    "ci16_le": "<i2",
    "ri16_le": "<i2",
    "cf32_le": "<f4",
    "rf32_le": "<f4",
}


# ---- helpers -----------------------------------------------------------------------------


def is_complex_format(sample_format: str) -> bool:
    """True for the complex (interleaved I/Q) SigMF datatypes ``c*``."""
    return sample_format.startswith("c")


def is_integer_format(sample_format: str) -> bool:
    """True for the integer-code datatypes ``*i16_le``."""
    return "i16" in sample_format


def check_sample_format(sample_format: object, config: RadarConfig, *, source: str) -> SampleFormat:
    """Return ``sample_format`` if it is a known SigMF datatype consistent with ``config``.

    Raises
    ------
    RecordingError
        If it is unknown, complex for a real ADC (or vice versa), or an integer
        format with ``adc_bits`` outside 1..16.
    """
    if sample_format not in _SAMPLE_FORMATS:
        raise RecordingError(
            f"{source}: sample_format = {sample_format!r} is not one of "
            f"{', '.join(get_args(SampleFormat))}"
        )
    fmt: SampleFormat = sample_format  # type: ignore[assignment]
    if is_complex_format(fmt) != (config.adc_kind == "complex"):
        raise RecordingError(
            f"{source}: sample_format = {fmt!r} does not match adc_kind = {config.adc_kind!r} "
            "of the radar config"
        )
    if is_integer_format(fmt) and not 1 <= config.adc_bits <= 16:
        raise RecordingError(
            f"{source}: sample_format = {fmt!r} needs adc_bits in 1..16, the radar config has "
            f"adc_bits = {config.adc_bits}"
        )
    return fmt


def default_sample_format(config: RadarConfig) -> SampleFormat:
    """Integer codes (``*i16_le``) for ``1 <= adc_bits <= 16``, else float32 volts (``*f32_le``)."""
    prefix = "c" if config.adc_kind == "complex" else "r"
    return f"{prefix}i16_le" if 1 <= config.adc_bits <= 16 else f"{prefix}f32_le"  # type: ignore[return-value]


def volts_per_code(config: RadarConfig) -> float:
    """Volts of one ADC code, ``adc_full_scale_v / 2**(adc_bits - 1)``."""
    return config.adc_full_scale_v / 2.0 ** (config.adc_bits - 1)


def code_range(adc_bits: int) -> tuple[int, int]:
    """The lowest and highest code of a signed ``adc_bits``-bit ADC: ``-2**(b-1), 2**(b-1) - 1``."""
    limit = 2 ** (adc_bits - 1)
    return -limit, limit - 1


def code_outside(values: np.ndarray, adc_bits: int) -> Any:
    """The minimum of ``values`` if below :func:`code_range`, else the maximum if above
    it, else None (every value is an ``adc_bits``-bit code, or between two)."""
    lo_code, hi_code = code_range(adc_bits)
    lo, hi = values.min(), values.max()
    if lo < lo_code:
        return lo
    return hi if hi > hi_code else None


#: ns per tick of the ``numpy.datetime64`` units a time may come in (exact, Python ints).
_NS_PER_UNIT = {"D": 86_400 * 10**9, "h": 3_600 * 10**9, "m": 60 * 10**9, "s": 10**9}
_NS_PER_UNIT.update({"ms": 10**6, "us": 10**3, "ns": 1})


def time_to_ns(time: float | np.datetime64, *, source: str) -> int:
    """Convert a cycle time to integer nanoseconds since 1970 (MCAP log time).

    ``time``: Unix seconds, a number (a float resolves about 0.24 us at today's Unix
    times, so the result is within that), or a ``numpy.datetime64``, taken exactly (in
    integer arithmetic; ``simulate`` passes its clock so; the pcap and live imports still
    pass float seconds).
    """
    if isinstance(time, np.datetime64):
        return _datetime64_ns(time, source)
    if isinstance(time, bool) or not isinstance(time, int | float | np.floating | np.integer):
        raise RecordingError(f"{source}: time_s = {time!r} must be a number")
    if not math.isfinite(time) or time < 0 or time * 1e9 >= 2**64:
        raise RecordingError(f"{source}: time_s = {time!r} must be finite and in 0..1.8e10 s")
    return round(float(time) * 1e9)


def _datetime64_ns(time: np.datetime64, source: str) -> int:
    """The ns since 1970 of a ``datetime64``, exactly (no int64 ns overflow after 2262)."""
    if np.isnat(time):
        raise RecordingError(f"{source}: time = {time!r} is not a time")
    unit, count = np.datetime_data(time.dtype)
    if unit in ("Y", "M"):  # calendar units: as days
        time, unit, count = time.astype("datetime64[D]"), "D", 1
    if unit not in _NS_PER_UNIT:
        raise RecordingError(f"{source}: time = {time!r}: unit {unit!r} is finer than ns")
    ns = int(time.astype(np.int64)) * count * _NS_PER_UNIT[unit]
    if not 0 <= ns < 2**64:
        raise RecordingError(f"{source}: time = {time!r} must be in 1970..2554 (MCAP log time)")
    return ns


def _parse_json(data: bytes, *, source: str) -> dict[str, Any]:
    try:
        obj = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RecordingError(f"{source}: message is not valid JSON ({err})") from None
    except RecursionError:
        raise RecordingError(f"{source}: message is JSON nested too deeply") from None
    if not isinstance(obj, dict):
        raise RecordingError(
            f"{source}: message is a JSON {type(obj).__name__}, expected an object"
        )
    return obj


def _field(obj: dict[str, Any], name: str, kind: type | tuple[type, ...], *, source: str) -> Any:
    if name not in obj:
        raise RecordingError(f"{source}: required field {name!r} is missing")
    value = obj[name]
    if isinstance(value, bool) or not isinstance(value, kind):
        raise RecordingError(f"{source}: field {name!r} = {value!r:.80} has the wrong type")
    return value


#: Cycle indices are 0 <= index < 2**63 (int64 in the HDF5 output).
MAX_CYCLE_INDEX = 2**63 - 1


def _cycle_index(obj: dict[str, Any], *, source: str) -> int:
    index: int = _field(obj, "cycle_index", int, source=source)
    if not 0 <= index <= MAX_CYCLE_INDEX:
        raise RecordingError(f"{source}: field 'cycle_index' = {index} must be in 0..2**63-1")
    return index


def _decode_timestamp(obj: dict[str, Any], *, source: str) -> int:
    ts = _field(obj, "timestamp", dict, source=source)
    sec = _field(ts, "sec", int, source=f"{source}: timestamp")
    nsec = _field(ts, "nsec", int, source=f"{source}: timestamp")
    if sec < 0 or not 0 <= nsec < 1_000_000_000:
        raise RecordingError(
            f"{source}: timestamp = {ts!r} is out of range (sec >= 0, 0 <= nsec < 1e9)"
        )
    return sec * 1_000_000_000 + nsec


# ---- /radar/config -----------------------------------------------------------------------


def encode_config(config: RadarConfig) -> bytes:
    """JSON bytes of a ``radarcli.RadarConfig`` message (every dataclass field)."""
    return json.dumps(config.to_dict(), sort_keys=False).encode()


#: ``/radar/config`` fields a message may omit, with the value they then take:
#: ``field_of_view_deg`` and ``array_model_error_db`` were added after the first
#: recordings (schemas/README.md).
OPTIONAL_CONFIG_FIELDS: dict[str, Any] = {"field_of_view_deg": None, "array_model_error_db": None}

#: JSON type of every ``/radar/config`` field (as in ``schemas/radarcli.RadarConfig.json``):
#: "number" (finite int or float), "integer", "string", or "number?" (number or null).
CONFIG_FIELD_TYPES: dict[str, str] = {
    "carrier_hz": "number",
    "bandwidth_hz": "number",
    "chirp_duration_s": "number",
    "chirp_period_s": "number",
    "sample_rate_hz": "number",
    "samples_per_chirp": "integer",
    "chirps_per_cycle": "integer",
    "cycle_period_s": "number",
    "num_channels": "integer",
    "element_spacing_wavelengths": "number",
    "adc_kind": "string",
    "adc_bits": "integer",
    "adc_full_scale_v": "number",
    "snr_ref_db": "number",
    "ref_range_m": "number",
    "ref_rcs_dbsm": "number",
    "noise_figure_db": "number?",
    "field_of_view_deg": "number?",
    "array_model_error_db": "number?",
}

#: Largest dimensions a recording may declare (checked on reading, before anything is
#: allocated from them): samples per chirp S, chirps per cycle N, channels K, and
#: samples per cycle N*K*S (2**22: a 4-chip cascade's 256 x 64 x 192 = 3.1 M fits; one
#: cycle of complex64 volts is then at most 32 MiB, its ci16 message about 22 MB).
MAX_SAMPLES_PER_CHIRP = 65536
MAX_CHIRPS_PER_CYCLE = 65536
MAX_CHANNELS = 1024
MAX_SAMPLES_PER_CYCLE = 2**22
#: Largest ``num_channels**2 * samples_per_chirp``: the entries of one cycle's covariances
#: ``(bins, K, K)``, 2 GiB as float64 (the cascade above needs 9.4 M).
MAX_COVARIANCE_ENTRIES = 2**28


def _check_config_field(name: str, value: Any, kind: str, *, source: str) -> None:
    ok: bool
    if isinstance(value, bool):
        ok = False
    elif kind == "string":
        ok = isinstance(value, str)
    elif kind == "integer":
        ok = isinstance(value, int) or (isinstance(value, float) and value.is_integer())
    else:
        ok = (value is None and kind == "number?") or (
            isinstance(value, int | float) and math.isfinite(value)
        )
    if not ok:
        want = {
            "string": "a string",
            "integer": "an integer",
            "number": "a finite number",
            "number?": "a finite number or null",
        }[kind]
        raise RecordingError(f"{source}: field {name!r} = {value!r:.80} must be {want}")


def config_limit_problem(config: RadarConfig, *, label: str = "field") -> tuple[str, str] | None:
    """The first limit of a recording that ``config``'s dimensions break, or None.

    Returns ``(field, reason)``: the field to blame (for a product, the one that is last
    in it) and a message without a ``where:`` prefix; ``label`` is the word before a
    single field's name (``field 'num_channels' = 2000 exceeds the limit 1024``).
    """
    n, k, s = config.chirps_per_cycle, config.num_channels, config.samples_per_chirp
    for name, value, limit in (
        ("samples_per_chirp", s, MAX_SAMPLES_PER_CHIRP),
        ("chirps_per_cycle", n, MAX_CHIRPS_PER_CYCLE),
        ("num_channels", k, MAX_CHANNELS),
    ):
        if value > limit:
            return name, f"{label} {name!r} = {value} exceeds the limit {limit}"
    if n * k * s > MAX_SAMPLES_PER_CYCLE:
        return "samples_per_chirp", (
            f"chirps_per_cycle * num_channels * samples_per_chirp = {n} * {k} * {s} "
            f"= {n * k * s} samples per cycle exceeds the limit {MAX_SAMPLES_PER_CYCLE}"
        )
    if k * k * s > MAX_COVARIANCE_ENTRIES:
        return "samples_per_chirp", (
            f"num_channels**2 * samples_per_chirp = {k}**2 * {s} = {k * k * s} "
            f"covariance entries per cycle exceeds the limit {MAX_COVARIANCE_ENTRIES}"
        )
    return None


def check_config_limits(config: RadarConfig, *, source: str) -> None:
    """Refuse dimensions beyond :data:`MAX_SAMPLES_PER_CYCLE` and the other limits."""
    problem = config_limit_problem(config)
    if problem is not None:
        raise RecordingError(f"{source}: {problem[1]}")


def decode_config(data: bytes, *, source: str) -> RadarConfig:
    """Parse and validate a ``/radar/config`` message.

    Every field of :data:`CONFIG_FIELD_TYPES` is required with its JSON type,
    except those of :data:`OPTIONAL_CONFIG_FIELDS`; the dimensions must be
    within :data:`MAX_SAMPLES_PER_CYCLE` and the other limits.

    Raises
    ------
    RecordingError
        If the JSON is malformed, or a field is missing, mistyped, unknown,
        invalid or beyond a limit (naming the field).
    """
    obj = _parse_json(data, source=source)
    unknown = sorted(set(obj) - set(CONFIG_FIELD_TYPES))
    if unknown:
        raise RecordingError(
            f"{source}: unknown field {unknown[0]!r} "
            f"(known: {', '.join(sorted(CONFIG_FIELD_TYPES))})"
        )
    for name, kind in CONFIG_FIELD_TYPES.items():
        if name not in obj:
            if name in OPTIONAL_CONFIG_FIELDS:
                continue
            raise RecordingError(f"{source}: required field {name!r} is missing")
        _check_config_field(name, obj[name], kind, source=source)
    try:
        config = RadarConfig.from_dict(obj, source=source)
    except ConfigError as err:
        raise RecordingError(str(err)) from None
    check_config_limits(config, source=source)
    return config


# ---- /radar/adc --------------------------------------------------------------------------


def encode_adc(index: int, time_ns: int, samples: np.ndarray, sample_format: SampleFormat) -> bytes:
    """JSON bytes of a ``radarcli.AdcCycle`` message.

    Parameters
    ----------
    index : int
        Cycle counter (>= 0).
    time_ns : int
        Cycle time in nanoseconds.
    samples : ndarray
        ``(N, K, S)`` array already in the stored representation: int16 codes of
        shape ``(N, K, S, 2)`` (I, Q last) or ``(N, K, S)`` for integer formats,
        complex64 or float32 for float formats.
    sample_format : str
        The SigMF datatype of the stored samples.
    """
    stored: np.dtype[Any]
    if is_integer_format(sample_format):
        stored = np.dtype("<i2")
    elif is_complex_format(sample_format):
        stored = np.dtype("<c8")
    else:
        stored = np.dtype("<f4")
    raw = np.ascontiguousarray(samples, dtype=stored)
    shape = list(samples.shape[:3])
    msg = {
        "cycle_index": int(index),
        "timestamp": stamp_ns(time_ns),
        "shape": shape,
        "sample_format": sample_format,
    }
    # The same bytes as json.dumps with "data" last, without scanning the base64 text for
    # characters to escape (it has none): that scan took twice as long as the encoding.
    head = json.dumps(msg)[:-1].encode()
    return b"".join((head, b', "data": "', base64.b64encode(raw.data), b'"}'))


def decode_adc(data: bytes, config: RadarConfig, *, source: str) -> tuple[int, int, np.ndarray]:
    """Parse and validate a ``/radar/adc`` message; return samples in volts.

    Returns
    -------
    index : int
        Cycle counter.
    time_ns : int
        Timestamp of the message, in nanoseconds.
    adc : ndarray
        ``(N, K, S)`` complex64 (complex ADC) or float32 (real ADC), volts.

    Raises
    ------
    RecordingError
        On a missing or mistyped field, a shape other than the config's
        ``[chirps_per_cycle, num_channels, samples_per_chirp]``, an unknown or
        inconsistent sample format, invalid base64, a payload whose size does not
        match the shape, or non-finite float samples.
    """
    split = _split_data(data)
    if split is not None:
        try:
            return _decode_adc(*split, config, source=source)
        except RecordingError:
            pass  # named as the whole message shows it, below
    return _decode_adc(_parse_json(data, source=source), None, config, source=source)


#: How :func:`encode_adc` writes the last member, the base64 samples.
_DATA_MEMBER = b', "data": "'


def _split_data(data: bytes) -> tuple[dict[str, Any], memoryview] | None:
    """The message as JSON without its ``data`` member, and that member's text, when it
    ends the message as :func:`encode_adc` writes it (``, "data": "..."}``) and holds
    no quote or backslash; else None.

    Then ``json.loads(data)`` would give the same object (its last ``data`` member
    wins) once the text is valid base64, which :func:`_decode_adc` checks, so the
    JSON parser skips the samples' text (a third of the decoding time).
    """
    at = data.find(_DATA_MEMBER)
    start, end = at + len(_DATA_MEMBER), len(data) - 2
    if at < 0 or not data.endswith(b'"}') or end < start:
        return None
    if data.find(b'"', start, end) >= 0 or data.find(b"\\", start, end) >= 0:
        return None
    try:
        obj = json.loads(data[:at] + b"}")
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return None
    if not isinstance(obj, dict):
        return None
    return obj, memoryview(data)[start:end]


def _decode_adc(
    obj: dict[str, Any], text: Any, config: RadarConfig, *, source: str
) -> tuple[int, int, np.ndarray]:
    """:func:`decode_adc` of the parsed message ``obj``; ``text``: its ``data`` member
    when parsed apart (:func:`_split_data`), None to take it from ``obj``."""
    index = _cycle_index(obj, source=source)
    src = f"{source} (cycle {index})"
    time_ns = _decode_timestamp(obj, source=src)
    shape = _field(obj, "shape", list, source=src)
    expected = [config.chirps_per_cycle, config.num_channels, config.samples_per_chirp]
    if shape != expected:
        raise RecordingError(
            f"{src}: field 'shape' = {shape!r:.80} does not match the radar config "
            f"[chirps_per_cycle, num_channels, samples_per_chirp] = {expected}"
        )
    fmt = check_sample_format(
        obj.get("sample_format"), config, source=f"{src}: field 'sample_format'"
    )
    if text is None:
        text = _field(obj, "data", str, source=src)
    try:
        # base64.b64decode(text, validate=True) without its copy of the text as bytes
        raw = binascii.a2b_base64(text, strict_mode=True)
    except (binascii.Error, ValueError) as err:
        raise RecordingError(f"{src}: field 'data' is not valid base64 ({err})") from None
    scalar = np.dtype(_SCALAR_DTYPE[fmt])
    n_scalars = math.prod(expected) * (2 if is_complex_format(fmt) else 1)
    if len(raw) != n_scalars * scalar.itemsize:
        raise RecordingError(
            f"{src}: field 'data' holds {len(raw)} bytes, shape {expected} in {fmt} needs "
            f"{n_scalars * scalar.itemsize}"
        )
    volts = _volts(np.frombuffer(raw, dtype=scalar), fmt, config, source=src)
    if is_complex_format(fmt):
        return index, time_ns, volts.view(np.complex64).reshape(expected)
    return index, time_ns, volts.reshape(expected)


def _volts(values: np.ndarray, fmt: str, config: RadarConfig, *, source: str) -> np.ndarray:
    """float32 volts of the stored scalars (codes checked against ``adc_bits``, floats
    finite)."""
    if is_integer_format(fmt):
        # int16 holds only 16-bit codes: the range is checked for fewer bits
        bad = code_outside(values, config.adc_bits) if config.adc_bits < 16 else None
        if bad is not None:
            lo, hi = code_range(config.adc_bits)
            raise RecordingError(
                f"{source}: field 'data' holds code {int(bad)} outside the "
                f"{config.adc_bits}-bit range {lo}..{hi}"
            )
        # one pass: each int16 is exact in float32, then the one rounding of the product
        return np.multiply(values, np.float32(volts_per_code(config)), dtype=np.float32)
    volts = values.astype(np.float32)
    finite = np.isfinite(volts)
    if not finite.all():
        first = int(np.flatnonzero(~finite)[0])
        raise RecordingError(
            f"{source}: field 'data' holds a non-finite sample {volts[first]} "
            f"at flat position {first}"
        )
    return volts


# ---- /ground_truth/targets -----------------------------------------------------------------


def encode_truth(index: int, time_ns: int, objects: tuple[TruthObject, ...]) -> bytes:
    """JSON bytes of a ``radarcli.GroundTruth`` message."""
    msg = {
        "cycle_index": int(index),
        "timestamp": stamp_ns(time_ns),
        "objects": [o.as_dict() for o in objects],
    }
    return json.dumps(msg).encode()


def decode_truth(data: bytes, *, source: str) -> tuple[int, tuple[TruthObject, ...]]:
    """Parse and validate a ``/ground_truth/targets`` message; return ``(index, objects)``."""
    obj = _parse_json(data, source=source)
    index = _cycle_index(obj, source=source)
    src = f"{source} (cycle {index})"
    _decode_timestamp(obj, source=src)
    items = _field(obj, "objects", list, source=src)
    objects = []
    for i, item in enumerate(items):
        kwargs = _truth_fields(item)
        isrc = f"{src}: objects[{i}]"
        if kwargs is None:  # something is wrong: find what, to name it
            if not isinstance(item, dict):
                raise RecordingError(f"{isrc} is a JSON {type(item).__name__}, expected an object")
            kwargs = {"object_id": _field(item, "object_id", str, source=isrc)}
            for name in TRUTH_NUMBERS:
                kwargs[name] = _field(item, name, (int, float), source=isrc)
        try:
            objects.append(TruthObject(**kwargs))
        except ConfigError as err:
            raise RecordingError(f"{isrc}: {err}") from None
    return index, tuple(objects)


_NUMBER_TYPES = (int, float)


def _truth_fields(item: Any) -> dict[str, Any] | None:
    """The TruthObject fields of one JSON object, or None when one is missing or of the
    wrong type (JSON gives exact types: a bool is not an int here)."""
    if type(item) is not dict:
        return None
    try:
        kwargs = {"object_id": item["object_id"]}
        for name in TRUTH_NUMBERS:
            kwargs[name] = item[name]
    except KeyError:
        return None
    if type(kwargs["object_id"]) is not str:
        return None
    for name in TRUTH_NUMBERS:
        if type(kwargs[name]) not in _NUMBER_TYPES:
            return None
    return kwargs
