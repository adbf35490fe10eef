"""The JSON of the per-cycle messages: float64 values come back bit for bit, the text
decodes to what ``json`` would have written, NaN and infinities are refused, templates
give the encoder's bytes; and so through a whole MCAP process output."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from radarcli.io.json_fast import JsonTemplate, dumps, number_texts, require_finite, string_text
from radarcli.io.mcap_products import McapProductWriter
from radarcli.products import CycleResult, TargetList, TrackList


def _float64_patterns(n: int, seed: int) -> np.ndarray:
    """Random float64 bit patterns (every exponent, subnormals) plus hard cases; finite."""
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2**64, n, dtype=np.uint64)
    x = bits.view(np.float64)
    special = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308]
    special += [1e-5, 1e16, 1e22, 0.1, 1 / 3, 123456789012345678.0, 2.0**53 + 2, -1e-7]
    as_float32 = rng.normal(size=2000).astype(np.float32).astype(np.float64)  # e.g. azimuths
    return np.concatenate([x[np.isfinite(x)], special, as_float32])


def test_dumps_round_trips_float64_bit_for_bit() -> None:
    x = _float64_patterns(200_000, 0)
    back = np.array(json.loads(dumps(x.tolist())), dtype=np.float64)
    np.testing.assert_array_equal(back.view(np.uint64), x.view(np.uint64))
    # numpy arrays and scalars give the text of their Python values; a float32 is its
    # exact value as a float64 (what json writes for float(value)), not float32's shortest
    assert dumps(x) == dumps(x.tolist())
    assert dumps([np.float64(0.1), np.int64(3), np.bool_(True)]) == b"[0.1,3,true]"
    assert json.loads(dumps(np.float32(0.1))) == float(np.float32(0.1)) != 0.1
    assert dumps(np.arange(4, dtype=np.float32)) == b"[0.0,1.0,2.0,3.0]"
    with pytest.raises(TypeError, match="not JSON serializable"):
        dumps({"a": object()})


def test_dumps_decodes_to_what_json_writes() -> None:
    msg = {
        "a": [1.0, -0.0, 2, True, None, 'tr"uck\\é\n\x01', 1e-05, 1e16],
        "nested": {"k": [{"x": 0.1}], "empty": []},
        3: "an int key, as json writes it",
    }
    got = json.loads(dumps(msg))
    want = json.loads(json.dumps(msg))
    assert got == want
    # the same types: an integral float stays a float, an int an int
    assert json.dumps(got) == json.dumps(want)
    assert b" " not in dumps({"a": [1, 2], "b": {"c": 1}})  # compact


def test_number_and_string_texts() -> None:
    values = [0.1, -3.0, 12, 1e-300]
    texts = number_texts(values)
    assert [json.loads(t) for t in texts] == values
    assert number_texts([]) == []
    assert json.loads(b'"' + string_text('a "b" \\ é') + b'"') == 'a "b" \\ é'


def test_require_finite_names_the_column_and_index() -> None:
    ok = np.array([1.0, 2.0])
    require_finite("m")  # nothing to check
    require_finite("m", a=ok, b=np.zeros(0))
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match=r"/radar/x: b\[1\] = .* is not finite"):
            require_finite("/radar/x", a=ok, b=np.array([0.0, bad, bad]))


def test_template_fills_equal_dumps() -> None:
    """A literal '%' in the constant text survives the %-formatting; a string slot may
    be part of a longer string; every occurrence of a slot is filled."""
    message = {"t": {"sec": 3_141_592_653}, "label": "100% \x01id\x01!", "x": [1234567.125] * 2}
    template = JsonTemplate(message, {"sec": 3_141_592_653, "id": "\x01id\x01", "x": 1234567.125})
    assert template.names == ("sec", "id", "x", "x")
    (x,) = number_texts([-0.30000000000000004])
    got = template.fill({"sec": b"%d" % 7, "id": string_text('car "7"'), "x": x})
    want = {"t": {"sec": 7}, "label": '100% car "7"!', "x": [-0.30000000000000004] * 2}
    assert got == dumps(want)


def _result(index: int, tracks: TrackList, targets: TargetList | None = None) -> CycleResult:
    return CycleResult(
        index=index,
        time_s=0.05 * index,
        image_db=None,
        targets=TargetList.empty() if targets is None else targets,
        detected_bins=np.zeros(0, dtype=np.int64),
        num_sources=np.zeros(0, dtype=np.int64),
        reset=False,
        tracks=tracks,
    )


def _tracks(values: np.ndarray, status: int = 1) -> TrackList:
    n = values.shape[1]
    ints = np.arange(n, dtype=np.int64)
    cols = dict(
        zip(("x", "y", "vx", "vy", "range", "azimuth", "radial_velocity"), values, strict=True)
    )
    return TrackList(
        cycle=np.zeros(n, dtype=np.int64),
        time=np.zeros(n),
        track_id=ints,
        status=np.full(n, status, dtype=np.int64),
        target_index=ints - 1,
        **cols,
    )


def _writer(path: Path) -> McapProductWriter:
    return McapProductWriter(
        path,
        range_m=np.linspace(0.0, 75.0, 4),
        azimuth_deg=np.linspace(-20.0, 20.0, 3),
        radar_config={"num_channels": 8},
        pipeline_config={"name": "proposed"},
        source="in.mcap",
        image=False,
    )


def test_tracks_round_trip_bit_for_bit_through_the_mcap_output(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    rng = np.random.default_rng(3)
    values = rng.normal(size=(7, 40)) * 10.0 ** rng.integers(-12, 12, size=(7, 40))
    values[:, 0] = [-0.0, 5e-324, 1e-5, 1e16, 0.1, 2.0**53 + 2, 1 / 3]
    path = tmp_path / "t.mcap"
    with _writer(path) as w:
        w.write(_result(0, _tracks(values)))
    with open(path, "rb") as f:
        (msg,) = (
            json.loads(m.data) for _, c, m in make_reader(f).iter_messages(topics=["/radar/tracks"])
        )
    keys = ("x_m", "y_m", "vx_mps", "vy_mps", "range_m", "azimuth_deg", "radial_velocity_mps")
    got = np.array([[t[k] for t in msg["tracks"]] for k in keys], dtype=np.float64)
    np.testing.assert_array_equal(got.view(np.uint64), values.view(np.uint64))


@pytest.mark.parametrize("column", ["x", "radial_velocity"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_track_value_is_refused(tmp_path: Path, column: str, bad: float) -> None:
    values = np.ones((7, 3))
    values[("x", "y", "vx", "vy", "range", "azimuth", "radial_velocity").index(column), 2] = bad
    with pytest.raises(ValueError, match=rf"/radar/tracks cycle 0: {column}\[2\]"):
        with _writer(tmp_path / "t.mcap") as w:
            w.write(_result(0, _tracks(values)))
    assert not (tmp_path / "t.mcap").exists()


def test_an_infinite_target_velocity_is_refused(tmp_path: Path) -> None:
    """NaN is "not estimated" (null); an infinity is an error, as json made it."""
    n = 2
    one = np.ones(n)
    tg = TargetList(
        cycle=np.zeros(n, dtype=np.int64),
        time=np.zeros(n),
        range=one,
        azimuth=one,
        x=one,
        y=one,
        power=one,
        snr=one,
        radial_velocity=np.array([np.nan, -np.inf]),
        cluster_size=np.ones(n, dtype=np.int64),
        track_id=-np.ones(n, dtype=np.int64),
    )
    with pytest.raises(ValueError, match=r"radial_velocity_mps\[1\] = -?inf"):
        with _writer(tmp_path / "t.mcap") as w:
            w.write(_result(0, TrackList.empty(), tg))


def test_template_with_one_or_no_slot() -> None:
    one = JsonTemplate({"a": 1234567.125, "b": [1, 2]}, {"x": 1234567.125})
    assert one.names == ("x",)
    assert one.fill({"x": b"0.5"}) == dumps({"a": 0.5, "b": [1, 2]})
    none = JsonTemplate({"a": 1.5}, {"x": 1234567.125})
    assert none.names == () and none.fill({}) == dumps({"a": 1.5})


def test_require_finite_tree_names_the_path() -> None:
    from radarcli.io.json_fast import require_finite_tree

    ok = {"a": [1.0, 2, None, "x"], "b": {"c": np.arange(3.0)}, "d": np.float64(1.0)}
    require_finite_tree("m", ok)
    bad = {"pipeline": {"window": {"beta": [0.5, float("nan")]}}}
    with pytest.raises(ValueError, match=r"m: pipeline.window.beta\[1\] = nan is not finite"):
        require_finite_tree("m", bad)
    with pytest.raises(ValueError, match=r"m: grid\[2\] = inf"):
        require_finite_tree("m", {"grid": np.array([0.0, 1.0, np.inf])})


def test_a_non_finite_configuration_value_is_refused(tmp_path: Path) -> None:
    w = McapProductWriter(
        tmp_path / "t.mcap",
        range_m=np.array([0.0, np.nan]),
        azimuth_deg=np.linspace(-20.0, 20.0, 3),
        radar_config={"num_channels": 8},
        pipeline_config={"name": "proposed"},
        source="in.mcap",
        image=False,
    )
    with pytest.raises(ValueError, match=r"/radar/pipeline: image_rows_range_m\[0\] = nan"):
        with w:
            w.write(_result(0, TrackList.empty()))


def test_a_non_finite_host_speed_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="host_speed_mps = nan must be finite or None"):
        McapProductWriter(
            tmp_path / "t.mcap",
            host_speed_mps=float("nan"),
            range_m=np.linspace(0.0, 75.0, 4),
            azimuth_deg=np.linspace(-20.0, 20.0, 3),
            radar_config={},
            pipeline_config={},
            source="in.mcap",
            image=False,
        )


def test_template_filler_equals_fill() -> None:
    """filler takes the values as a sequence in a given order, for any slot order."""
    message = {"a": [1234567.125, "\x01id\x01"], "b": {"c": 1234567.125, "d": 2345678.25}}
    slots = {"x": 1234567.125, "id": "\x01id\x01", "y": 2345678.25}
    template = JsonTemplate(message, slots)
    values = {"x": b"-0.5", "id": b"car 7", "y": b"12"}
    for order in (("x", "id", "y"), ("y", "x", "id", "unused")):
        fill = template.filler(order)
        got = fill([values.get(name, b"!") for name in order])
        assert got == template.fill(values)
    one = JsonTemplate({"a": 1234567.125}, {"x": 1234567.125})
    assert one.filler(("q", "x"))([b"no", b"3"]) == dumps({"a": 3})
