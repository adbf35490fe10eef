"""Field checks, one style for every configuration: a table of rules and one error maker.

Every check of a configuration field (radar, pipeline, scenario, study options) raises
the error :func:`invalid` makes, ``<where>: <key> = <value> is invalid: <limit>``, which
also carries the key and the message without its prefix (``err.key``, ``err.reason``),
so a caller that adds a file and line never parses the text. :func:`check_rules` runs a
table of :class:`Rule` over an object's fields in order; the first broken rule raises.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, TypeVar

from radarcli.errors import ConfigError, RadarcliError

E = TypeVar("E", bound=RadarcliError)


def invalid(
    error: type[E], where: str, key: str, value: Any, limit: str, *, label: str | None = None
) -> E:
    """The error for ``key = value`` breaking ``limit``, prefixed ``where:`` (if any).

    ``label`` is how the key reads in the message (``--seed``, ``key 'x_m'``; default
    the key itself). The error's ``key`` and ``reason`` attributes are set.
    """
    reason = describe(key, value, limit, label=label)
    err = error(f"{where}: {reason}" if where else reason)
    err.key, err.reason = key, reason
    return err


def describe(key: str, value: Any, limit: str, *, label: str | None = None) -> str:
    """``<label> = <value> is invalid: <limit>``, the message of :func:`invalid`."""
    return f"{key if label is None else label} = {value!r} is invalid: {limit}"


@dataclass(frozen=True)
class Rule:
    """A field ``key`` must satisfy ``ok(value)``; ``limit`` says how (a callable is
    called only when the rule breaks, for a limit that is formatted from other fields)."""

    key: str
    ok: Callable[[Any], bool]
    limit: str | Callable[[], str]


def check_rules(
    obj: Any, where: str, rules: Iterable[Rule], error: type[RadarcliError] = ConfigError
) -> None:
    """Raise :func:`invalid` for the first rule of ``rules`` that ``obj``'s field breaks."""
    for rule in rules:
        value = getattr(obj, rule.key)
        if not rule.ok(value):
            limit = rule.limit if isinstance(rule.limit, str) else rule.limit()
            raise invalid(error, where, rule.key, value, limit)


# ---- predicates ---------------------------------------------------------------------------
def is_int(value: Any) -> bool:
    """A Python int, not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_real(value: Any) -> bool:
    """A Python int or float, not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def is_finite_real(value: Any) -> bool:
    """A finite int or float (numpy scalars too), not a bool."""
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def int_in(lo: int, hi: float = math.inf) -> Callable[[Any], bool]:
    """An integer in ``lo..hi``."""
    return lambda v: is_int(v) and lo <= v <= hi
