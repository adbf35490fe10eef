"""Summary of an MCAP file for ``radarcli info``: a plain, JSON-ready dict.

Reads only the summary section and the first messages, so it is fast on any
length. For a truncated file it does one linear pass (constant memory) and
warns with a :class:`~radarcli.io.recording.TruncatedRecordingWarning`.

Two kinds of file are summarised (key ``kind``): a ``"recording"`` (ADC cycles,
:func:`recording_info`) and a ``"process-output"`` (the MCAP output of
``radarcli process``, recognised by its ``/radar/pipeline`` channel).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path
from typing import Any

from radarcli.errors import RecordingError
from radarcli.io import mcap_scan
from radarcli.io.mcap_codec import PIPELINE_TOPIC
from radarcli.io.recording import Recording, TruncatedRecordingWarning
from radarcli.radar import RadarConfig

#: One message per processed cycle in a process output.
TARGETS_TOPIC = "/radar/targets"


def derived_values(config: RadarConfig) -> dict[str, float]:
    """Derived resolutions and limits of ``config`` (units in the names).

    Adds to :meth:`RadarConfig.derived`: the velocity resolution over one
    cycle ``lambda / (2 N T_c)``, the Rayleigh azimuth resolution of
    beamforming at boresight ``asin(1 / (K d))`` (the limit MUSIC beats), the
    fast-time span ``S / fs`` and the cycle rate.
    """
    out: dict[str, float] = dict(config.derived())
    n_c = config.chirps_per_cycle
    out["velocity_resolution_mps"] = config.wavelength_m / (2.0 * n_c * config.chirp_period_s)
    aperture = config.num_channels * config.element_spacing_wavelengths
    out["bf_azimuth_resolution_deg"] = (
        math.degrees(math.asin(1.0 / aperture)) if aperture > 1.0 else 90.0
    )
    out["sampling_time_s"] = config.samples_per_chirp / config.sample_rate_hz
    out["cycle_rate_hz"] = 1.0 / config.cycle_period_s
    return out


def recording_info(path: str | os.PathLike[str], *, verify: bool = False) -> dict[str, Any]:
    """Summarise a recording or a ``radarcli process`` MCAP output.

    ``verify``: also read every cycle of a recording (each chunk decompressed and its CRC
    checked, each message validated) and give ``cycles_readable``, the cycles that
    ``process`` would get; the damage is warned as when processing.

    Returns
    -------
    dict
        For a recording, ``kind = "recording"``, ``path``, ``size_bytes``,
        ``radar`` (configuration fields), ``derived`` (:func:`derived_values`),
        ``cycles`` (complete ``/radar/adc`` messages), ``channels`` (topic ->
        ``{"schema", "messages"}``), ``cycles_verified`` (False when the counts
        come from a summary without message indexes, which could not be checked
        against the data; a summary that disagrees with the data is not used, the
        file is scanned, with a warning), ``duration_s`` (last minus first message
        log time), ``start_time_s``, ``metadata``, ``has_truth``,
        ``truncated`` and, with ``verify``, ``cycles_readable``. The counts come from the
        summary and the message indexes: a chunk whose data is damaged is only found by
        reading it (``verify``). For a process output, ``kind = "process-output"`` and
        the keys of :func:`process_output_info`.

    Raises
    ------
    RecordingError
        For a missing, empty, non-MCAP or malformed file.
    """
    view = mcap_scan.overview(Path(path))
    if PIPELINE_TOPIC in view.topics:
        return process_output_info(view)
    with Recording(view.path, overview=view) as rec:
        if rec.truncated:
            warnings.warn(
                TruncatedRecordingWarning(
                    f"{rec.path}: recording is truncated (no summary section): recovered "
                    f"{rec.recovered_cycles} complete cycles"
                ),
                stacklevel=2,
            )
        readable = {"cycles_readable": sum(1 for _ in rec.cycles(truth=False))} if verify else {}
        return {
            "kind": "recording",
            "path": str(rec.path),
            "size_bytes": view.size_bytes,
            "radar": rec.config.to_dict(),
            "derived": derived_values(rec.config),
            "cycles": rec.recovered_cycles,
            "cycles_verified": view.counts_verified,
            "channels": {
                topic: {"schema": rec.channels[topic], "messages": count}
                for topic, count in sorted(rec.message_counts.items())
            },
            "duration_s": rec.duration_s,
            "start_time_s": rec.start_time_s,
            "metadata": dict(sorted(rec.metadata.items())),
            "has_truth": rec.has_truth,
            "truncated": rec.truncated,
            **readable,
        }


def warn_if_truncated_output(view: mcap_scan.McapOverview, *, stacklevel: int) -> None:
    """The warning for a process output cut short (no summary section), with the cycles
    recovered; ``stacklevel`` as for ``warnings.warn`` from the caller."""
    if view.truncated:
        warnings.warn(
            TruncatedRecordingWarning(
                f"{view.path}: process output is truncated (no summary section): recovered "
                f"{view.message_counts.get(TARGETS_TOPIC, 0)} complete cycles"
            ),
            stacklevel=stacklevel + 1,
        )


def process_output_info(view: mcap_scan.McapOverview) -> dict[str, Any]:
    """Summarise a ``radarcli process`` MCAP output (from :func:`mcap_scan.overview`).

    Returns
    -------
    dict
        ``kind = "process-output"``, ``path``, ``size_bytes``, ``source`` (the
        processed recording), ``pipeline`` (the resolved pipeline configuration:
        ``name``, ``method``, ``alpha``, ...), ``radar`` (configuration fields of
        the source, or None), ``image`` (``topic``, ``units``, ``range_bins``,
        ``azimuth_bins``, ``range_m`` and ``azimuth_deg`` as ``[min, max]``; None
        without image), ``cycles`` (``/radar/targets`` messages), ``channels``,
        ``duration_s``, ``start_time_s``, ``metadata``, ``radarcli_version``
        and ``truncated``.

    Raises
    ------
    RecordingError
        When the ``/radar/pipeline`` message is missing, damaged or not a JSON object.
    """
    path = view.path
    warn_if_truncated_output(view, stacklevel=3)
    message = mcap_scan.first_message(view, PIPELINE_TOPIC)
    if message is None:
        which = "complete message" if view.truncated else "message"
        raise RecordingError(f"{path}: channel {PIPELINE_TOPIC} has no {which}")
    try:
        pipe = json.loads(message.data)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RecordingError(
            f"{path}: {PIPELINE_TOPIC}: message is not valid JSON ({err})"
        ) from None
    if not isinstance(pipe, dict):
        raise RecordingError(
            f"{path}: {PIPELINE_TOPIC}: message is a JSON {type(pipe).__name__}, expected an object"
        )
    pipeline = pipe.get("pipeline")
    radar = pipe.get("radar")
    start, end = view.start_time_ns, view.end_time_ns
    metadata: dict[str, str] = {}
    for record in view.metadata:
        if record.name == "radarcli":
            metadata = dict(record.metadata)
    return {
        "kind": "process-output",
        "path": str(path),
        "size_bytes": view.size_bytes,
        "source": pipe.get("source", metadata.get("source")),
        "pipeline": pipeline if isinstance(pipeline, dict) else {},
        "radar": radar if isinstance(radar, dict) else None,
        "image": _image_info(pipe),
        "cycles": view.message_counts.get(TARGETS_TOPIC, 0),
        "channels": {
            topic: {"schema": view.schema_name(topic), "messages": count}
            for topic, count in sorted(view.message_counts.items())
        },
        "duration_s": 0.0 if start is None or end is None else (end - start) / 1e9,
        "start_time_s": None if start is None else start / 1e9,
        "metadata": dict(sorted(metadata.items())),
        "radarcli_version": pipe.get("radarcli_version"),
        "truncated": view.truncated,
    }


def _span(values: Any) -> list[float] | None:
    if not isinstance(values, list) or not values:
        return None
    numbers = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
    return [min(numbers), max(numbers)] if numbers else None


def _image_info(pipe: dict[str, Any]) -> dict[str, Any] | None:
    topic = pipe.get("image_topic")
    if not topic:
        return None
    rows, cols = pipe.get("image_rows_range_m"), pipe.get("image_cols_azimuth_deg")
    return {
        "topic": topic,
        "units": pipe.get("image_units"),
        "range_bins": len(rows) if isinstance(rows, list) else None,
        "azimuth_bins": len(cols) if isinstance(cols, list) else None,
        "range_m": _span(rows),
        "azimuth_deg": _span(cols),
    }
