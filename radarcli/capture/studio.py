"""mmWave Studio JSON setup files (``*.mmwave.json``) into a ``tiparams.TiProfile``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from radarcli.capture.tiparams import (
    TiProfile,
    _adc_format,
    _check_bits,
    _chirp_tx,
    _ChirpCfg,
    _first_chirp,
)
from radarcli.errors import CaptureError


def _get(obj: Any, keys: tuple[str | int, ...], source: str) -> Any:
    cur = obj
    for i, key in enumerate(keys):
        try:
            cur = cur[key]
        except (KeyError, IndexError, TypeError):
            path = ".".join(str(k) for k in keys[: i + 1])
            raise CaptureError(f"{source}: missing field {path!r}") from None
    return cur


def _num(obj: Any, keys: tuple[str | int, ...], source: str) -> float:
    value = _get(obj, keys, source)
    try:
        if isinstance(value, str):
            return float(int(value, 0)) if value.lower().startswith("0x") else float(value)
        if isinstance(value, bool):
            raise TypeError
        return float(value)
    except (TypeError, ValueError):
        path = ".".join(str(k) for k in keys)
        raise CaptureError(f"{source}: field {path!r} = {value!r} is not a number") from None


def _intf(obj: Any, keys: tuple[str | int, ...], source: str) -> int:
    value = _num(obj, keys, source)
    if not value.is_integer():
        path = ".".join(str(k) for k in keys)
        raise CaptureError(f"{source}: field {path!r} = {value!r} must be an integer")
    return int(value)


def parse_studio_json(path: str | Path) -> TiProfile:
    """Read an mmWave Studio JSON setup file (``*.mmwave.json``), first device.

    Uses ``rfConfig`` (``rlChanCfg_t``, ``rlAdcOutCfg_t``, ``rlProfiles``,
    ``rlChirps``, ``rlFrameCfg_t``) and ``rawDataCaptureConfig.rlDevDataFmtCfg_t.iqSwapSel``
    (0 = I first, mmWave Studio's default). The file names no device family.

    Raises
    ------
    CaptureError
        Unreadable JSON, a missing or non-numeric field (named by its JSON path).
    """
    p = Path(path)
    source = str(p)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise CaptureError(f"{source}: cannot read configuration: {err.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CaptureError(f"{source}: not valid JSON: {err}") from None
    except (RecursionError, MemoryError):
        raise CaptureError(f"{source}: not valid JSON: nested too deeply") from None
    rf = ("mmWaveDevices", 0, "rfConfig")
    _check_bits(_intf(doc, (*rf, "rlAdcOutCfg_t", "fmt", "b2AdcBits"), source), source)
    fmt_code = _intf(doc, (*rf, "rlAdcOutCfg_t", "fmt", "b2AdcOutFmt"), source)
    adc_format = _adc_format(fmt_code, source)
    swap_keys = ("mmWaveDevices", 0, "rawDataCaptureConfig", "rlDevDataFmtCfg_t", "iqSwapSel")
    try:
        swap = _intf(doc, swap_keys, source)
    except CaptureError:
        swap = 0
    frame = (*rf, "rlFrameCfg_t")
    profiles = {
        _intf(doc, (*rf, "rlProfiles", i, "rlProfileCfg_t", "profileId"), source): i
        for i in range(len(_get(doc, (*rf, "rlProfiles"), source)))
    }
    chirps = []
    for i in range(len(_get(doc, (*rf, "rlChirps"), source))):
        c = (*rf, "rlChirps", i, "rlChirpCfg_t")
        chirps.append(
            _ChirpCfg(
                _intf(doc, (*c, "chirpStartIdx"), source),
                _intf(doc, (*c, "chirpEndIdx"), source),
                _intf(doc, (*c, "profileId"), source),
                _intf(doc, (*c, "txEnable"), source),
                f"{source}: rlChirps[{i}]",
            )
        )
    start = _intf(doc, (*frame, "chirpStartIdx"), source)
    end = _intf(doc, (*frame, "chirpEndIdx"), source)
    first = _first_chirp(chirps, start)
    profile_id = first.profile_id if first else -1
    chirp_tx = _chirp_tx(chirps, start, end, profile_id, f"{source}: rlFrameCfg_t")
    if profile_id not in profiles:
        raise CaptureError(f"{source}: chirps use profileId {profile_id}, not in rlProfiles")
    prof = (*rf, "rlProfiles", profiles[profile_id], "rlProfileCfg_t")
    return TiProfile(
        source=source,
        platform=None,
        rx_mask=_intf(doc, (*rf, "rlChanCfg_t", "rxChannelEn"), source),
        tx_mask=_intf(doc, (*rf, "rlChanCfg_t", "txChannelEn"), source),
        adc_format=adc_format,
        iq_order="qi" if swap == 1 else "iq",
        start_freq_hz=_num(doc, (*prof, "startFreqConst_GHz"), source) * 1e9,
        slope_hz_per_s=_num(doc, (*prof, "freqSlopeConst_MHz_usec"), source) * 1e12,
        sample_rate_hz=_num(doc, (*prof, "digOutSampleRate"), source) * 1e3,
        idle_time_s=_num(doc, (*prof, "idleTimeConst_usec"), source) * 1e-6,
        adc_start_time_s=_num(doc, (*prof, "adcStartTimeConst_usec"), source) * 1e-6,
        ramp_end_time_s=_num(doc, (*prof, "rampEndTime_usec"), source) * 1e-6,
        samples_per_chirp=_intf(doc, (*prof, "numAdcSamples"), source),
        chirp_tx=chirp_tx,
        num_loops=_intf(doc, (*frame, "numLoops"), source),
        num_frames=_intf(doc, (*frame, "numFrames"), source),
        frame_period_s=_num(doc, (*frame, "framePeriodicity_msec"), source) * 1e-3,
    )
