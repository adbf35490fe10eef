"""The one field-check style (radarcli.checks) and error context (errors.with_context)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from radarcli.checks import Rule, check_rules, invalid
from radarcli.errors import ConfigError, UsageError
from radarcli.radar import FIELD_KINDS, RadarConfig


def test_invalid_carries_key_and_reason() -> None:
    err = invalid(ConfigError, "pipe.toml", "alpha", 2.0, "must satisfy 0 <= alpha < 1")
    assert str(err) == "pipe.toml: alpha = 2.0 is invalid: must satisfy 0 <= alpha < 1"
    assert (
        err.key == "alpha" and err.reason == "alpha = 2.0 is invalid: must satisfy 0 <= alpha < 1"
    )
    opt = invalid(UsageError, "", "num_channels", 1, "must be >= 2", label="-K")
    assert str(opt) == "-K = 1 is invalid: must be >= 2" and opt.key == "num_channels"


@dataclass
class _Two:
    a: object
    b: object


def test_the_first_broken_rule_raises_and_a_lazy_limit_is_formatted_only_then() -> None:
    def never() -> str:
        raise AssertionError("formatted although the rule holds")

    rules = [Rule("a", lambda v: v > 0, never), Rule("b", lambda v: v > 0, lambda: "b > 0")]
    check_rules(_Two(1, 1), "x", rules)
    with pytest.raises(ConfigError, match=r"^x: b = 0 is invalid: b > 0$"):
        check_rules(_Two(1, 0), "x", rules)


def test_radar_field_kinds_cover_every_field() -> None:
    assert set(FIELD_KINDS) == set(RadarConfig.__dataclass_fields__)


def test_a_radar_error_names_its_field() -> None:
    with pytest.raises(ConfigError) as err:
        RadarConfig(num_channels=1)
    assert err.value.key == "num_channels"
    assert err.value.reason == "num_channels = 1 is invalid: must be an integer >= 2"


def test_with_context_keeps_the_error_whatever_its_constructor() -> None:
    from radarcli.errors import RadarcliError, with_context

    class Odd(RadarcliError):
        def __init__(self, value: int, limit: int) -> None:
            super().__init__(f"value {value} over {limit}")
            self.value = value

    err = Odd(3, 2)
    err.key = "value"
    same = with_context(err, "rec.mcap: cycle 4")
    assert same is err and str(err) == "rec.mcap: cycle 4: value 3 over 2"
    assert err.value == 3 and err.key == "value"
