"""Compact JSON for the per-cycle messages of a process output, with few encoder calls.

Most of the time of an MCAP process output without images went into building and
encoding each message's dicts: the structure of a target list, a track scene or a
truth scene is the same every cycle, only its numbers change. Here:

- :func:`dumps` is the standard library's C encoder, compact (no spaces), refusing NaN
  and infinities (JSON has none), taking numpy scalars and arrays; its float text is
  ``float.__repr__``'s, the shortest that reads back as the same float64.
- :func:`require_finite` checks float columns first, to name the field of a NaN.
- :class:`JsonTemplate` is a message encoded once with sentinels where its varying
  values go, filled by ``%`` formatting of the values' JSON texts (:func:`number_texts`
  formats all the numbers of a message in one encoder call).

orjson formats floats about 25 times faster than ``float.__repr__`` (about 30 ns against
0.7 us a value here); it is not one of radarcli's dependencies (numpy, scipy, mcap,
click, h5py and the protobuf packages of the Foxglove images), so the floats of a
message are formatted in one call and everything else is pre-encoded.
"""

from __future__ import annotations

import json
import math
import operator
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np


def _numpy_value(obj: Any) -> Any:
    """The encoder's ``default``: a numpy scalar or array as Python values (a float32
    becomes the float64 of its exact value, not float32's shortest text)."""
    if isinstance(obj, np.generic | np.ndarray):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serializable")


_ENCODE = json.JSONEncoder(
    ensure_ascii=False, allow_nan=False, separators=(",", ":"), default=_numpy_value
).encode


def dumps(obj: Any) -> bytes:
    """Compact JSON bytes (UTF-8) of ``obj`` (dicts, lists, tuples, str, int, float, bool,
    None, numpy scalars and arrays). A NaN or infinity raises ValueError (message
    builders check their columns with :func:`require_finite` first, to name it)."""
    return _ENCODE(obj).encode()


def require_finite(what: str, **columns: Sequence[float]) -> None:
    """Raise ValueError naming the first value of ``columns`` (lists of floats, from
    ``ndarray.tolist``) that is a NaN or an infinity.

    ``what`` names the message (e.g. ``"/radar/tracks cycle 12"``). A NaN or an infinity
    makes the sum of all the values non-finite, so one ``sum`` a column clears them;
    the values are looked at one by one only when it does not (or when finite values
    overflow the sum, which then raises nothing).
    """
    if math.isfinite(sum(map(sum, columns.values()))):
        return
    for name, column in columns.items():
        for i, value in enumerate(column):
            if not math.isfinite(value):
                raise ValueError(
                    f"{what}: {name}[{i}] = {float(value)!r} is not finite "
                    "(JSON has no NaN or infinity)"
                )


def require_finite_tree(what: str, obj: Any, path: str = "") -> None:
    """Raise ValueError naming the path (``pipeline.window.beta``) of the first NaN or
    infinity anywhere in ``obj`` (dicts, lists, tuples, numpy arrays): for messages
    written once, whose values are not in columns."""
    if isinstance(obj, float):
        if not math.isfinite(obj):
            raise ValueError(f"{what}: {path or 'the value'} = {obj!r} is not finite")
    elif isinstance(obj, dict):
        for key, value in obj.items():
            require_finite_tree(what, value, f"{path}.{key}" if path else str(key))
    elif isinstance(obj, list | tuple):
        for i, value in enumerate(obj):
            require_finite_tree(what, value, f"{path}[{i}]")
    elif isinstance(obj, np.ndarray | np.floating) and np.issubdtype(obj.dtype, np.floating):
        require_finite_tree(what, np.asarray(obj).tolist(), path)


def number_texts(values: Sequence[float]) -> list[bytes]:
    """The JSON text of each of ``values`` (finite floats or ints), in one encoder call."""
    if not values:
        return []
    return _ENCODE(list(values)).encode()[1:-1].split(b",")


def string_text(text: str) -> bytes:
    """The JSON text of ``text`` without its quotes (as :func:`dumps` escapes it)."""
    return _ENCODE(text).encode()[1:-1]


class JsonTemplate:
    """The compact JSON of a message dict whose ``slots`` vary per message, encoded once.

    ``message`` holds each slot's sentinel value (``slots``: name -> a sentinel whose
    JSON text occurs nowhere else in the message); :meth:`fill` puts the given JSON texts
    (:func:`number_texts`, ``b"%d"`` of an int, :func:`string_text` of a string) where
    the sentinels were, which gives ``dumps`` of the message with those values at a
    fraction of the cost. A string slot is matched and filled inside its quotes, so it
    may be part of a longer string. Whoever makes a template checks it on a probe
    against ``dumps`` (a sentinel may collide with a constant of the message).
    """

    def __init__(self, message: Mapping[str, Any], slots: Mapping[str, Any]) -> None:
        text = dumps(message)
        names = {string_text(v) if isinstance(v, str) else dumps(v): k for k, v in slots.items()}
        parts = re.split(b"(" + b"|".join(re.escape(t) for t in names) + b")", text)
        self.names = tuple(names[p] for p in parts[1::2])
        self._format = b"%b".join(p.replace(b"%", b"%%") for p in parts[0::2])
        # the values in slot order; itemgetter of two or more names gives a tuple, in C
        names_ = self.names
        self._get: Callable[[Mapping[str, bytes]], tuple[bytes, ...]] = (
            operator.itemgetter(*names_)
            if len(names_) > 1
            else lambda values: tuple(values[n] for n in names_)
        )

    def fill(self, values: Mapping[str, bytes]) -> bytes:
        """The JSON with each slot's JSON text ``values[name]``."""
        return self._format % self._get(values)

    def filler(self, order: Sequence[str]) -> Callable[[Sequence[bytes]], bytes]:
        """A :meth:`fill` that takes the values as a sequence, in ``order`` (slot names),
        rather than as a mapping: no dict to build per message."""
        index = [list(order).index(name) for name in self.names]
        fmt = self._format
        if len(index) > 1:
            get = operator.itemgetter(*index)
            return lambda values: fmt % get(values)
        return lambda values: fmt % tuple(values[i] for i in index)
