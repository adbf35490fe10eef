"""DCA1000 raw layouts against an independent packer, split files, frame counting."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _capture_synth import TiSetup, expected_cycles, pack, simulate_frames
from hypothesis import given, settings
from hypothesis import strategies as st

from radarcli.capture import CaptureWarning
from radarcli.capture.dca1000 import (
    ByteStream,
    DcaLayout,
    count_frames,
    decode_frame,
    frame_to_cycle,
    iter_frames,
    split_files,
)
from radarcli.capture.devices import DEVICES, virtual_array
from radarcli.errors import CaptureError

MODES = [
    ("xwr16xx", 1, 0),  # 2-lane complex, I first
    ("xwr18xx", 2, 1),  # 2-lane complex2x, Q first
    ("iwr6843", 0, 0),  # 2-lane real
    ("xwr14xx", 1, 0),  # 4-lane complex, I first
    ("awr2243", 1, 1),  # 4-lane complex, Q first
    ("xwr12xx", 0, 0),  # 4-lane real
]


def _layout(setup: TiSetup) -> DcaLayout:
    return DcaLayout(
        lanes=DEVICES[setup.device].lanes,
        is_complex=setup.is_complex,
        iq_order="qi" if setup.sample_swap else "iq",
        chirps_per_frame=setup.loops * len(setup.chirp_tx),
        num_rx=len(setup.rx_indices),
        samples_per_chirp=setup.samples,
    )


@pytest.mark.parametrize(("device", "adc_fmt", "swap"), MODES)
def test_decode_recovers_packed_samples_exactly(device: str, adc_fmt: int, swap: int) -> None:
    setup = TiSetup(device=device, adc_fmt=adc_fmt, sample_swap=swap, chirp_tx=(0,), frames=1)
    frames = simulate_frames(setup, 3.0, 10.0, seed=1)
    raw = np.frombuffer(pack(setup, frames), dtype="<i2")
    out = decode_frame(raw, _layout(setup))
    assert out.dtype == (np.complex64 if setup.is_complex else np.float32)
    want = frames[0].reshape(setup.loops, len(setup.rx_indices), setup.samples)
    np.testing.assert_array_equal(out, want.astype(out.dtype))


def test_swapping_iq_conjugates_and_rotates() -> None:
    """Reading Q-first data as I-first gives j * conj(x): the sign of every phase flips."""
    setup = TiSetup(device="xwr18xx", sample_swap=1, chirp_tx=(0,), frames=1)
    frames = simulate_frames(setup, 3.0, 10.0)
    raw = np.frombuffer(pack(setup, frames), dtype="<i2")
    layout = _layout(setup)
    wrong = decode_frame(raw, DcaLayout(**{**layout.__dict__, "iq_order": "iq"}))
    right = decode_frame(raw, layout)
    np.testing.assert_array_equal(wrong, 1j * np.conj(right))


def test_tdm_mimo_frame_to_cycle_order() -> None:
    setup = TiSetup(device="xwr18xx", chirp_tx=(0, 2, 1), frames=1)
    frames = simulate_frames(setup, 3.0, 10.0)
    layout = _layout(setup)
    dec = decode_frame(np.frombuffer(pack(setup, frames), dtype="<i2"), layout)
    arr = virtual_array(DEVICES["xwr18xx"], setup.chirp_tx, (0, 1, 2, 3), source="t")
    cycle = frame_to_cycle(dec, arr, 3)
    assert cycle.shape == (setup.loops, 8, setup.samples)
    np.testing.assert_array_equal(cycle, expected_cycles(setup, frames)[0])


def test_split_files_are_one_stream(tmp_path: Path) -> None:
    setup = TiSetup(device="xwr16xx", chirp_tx=(0, 1), frames=3)
    frames = simulate_frames(setup, 3.0, 10.0)
    data = pack(setup, frames)
    cuts = [0, 1001, 2 * len(data) // 3 + 3, len(data)]  # odd cut: a sample straddles files
    for i in range(3):
        (tmp_path / f"adc_data_Raw_{i}.bin").write_bytes(data[cuts[i] : cuts[i + 1]])
    files = split_files([tmp_path / "adc_data_Raw_1.bin"])
    assert [f.name for f in files] == [f"adc_data_Raw_{i}.bin" for i in range(3)]
    given = split_files([tmp_path / f"adc_data_Raw_{i}.bin" for i in (2, 0, 1)])
    assert given == files
    layout = _layout(setup)
    with ByteStream(files) as stream:
        n = count_frames(stream.total_bytes, layout, source="t")
        assert n == 3
        got = np.stack(list(iter_frames(stream, layout, n)))
    want = frames.reshape(3, setup.loops * 2, 4, setup.samples)
    np.testing.assert_array_equal(got, want.astype(np.complex64))


def test_frame_count_rules() -> None:
    layout = DcaLayout(2, True, "iq", 8, 4, 64)
    assert layout.bytes_per_frame == 8 * 4 * 64 * 2 * 2
    assert count_frames(3 * layout.bytes_per_frame, layout, source="a.bin") == 3
    with pytest.warns(CaptureWarning, match=r"a\.bin: 100 bytes after 2 whole frames"):
        assert count_frames(2 * layout.bytes_per_frame + 100, layout, source="a.bin") == 2
    with pytest.raises(CaptureError, match=r"a\.bin: 100 bytes is less than one frame"):
        count_frames(100, layout, source="a.bin")
    with pytest.raises(CaptureError, match=r"more than numFrames = 2"):
        count_frames(3 * layout.bytes_per_frame, layout, source="a.bin", max_frames=2)
    with pytest.raises(CaptureError, match="must be even"):
        DcaLayout(2, True, "iq", 8, 4, 63)


@settings(max_examples=60, deadline=None)
@given(
    device=st.sampled_from(["xwr16xx", "xwr14xx"]),
    adc_fmt=st.sampled_from([0, 1]),
    swap=st.sampled_from([0, 1]),
    rx_mask=st.sampled_from([0b0001, 0b0011, 0b0111, 0b1111, 0b0110]),
    loops=st.integers(1, 3),
    half_samples=st.integers(1, 8),
    seed=st.integers(0, 2**16),
)
def test_decode_inverts_packing_for_any_shape(
    device: str, adc_fmt: int, swap: int, rx_mask: int, loops: int, half_samples: int, seed: int
) -> None:
    setup = TiSetup(
        device=device, adc_fmt=adc_fmt, sample_swap=swap, rx_mask=rx_mask, chirp_tx=(0,),
        loops=loops, samples=2 * half_samples, frames=1,
    )  # fmt: skip
    rng = np.random.default_rng(seed)
    shape = (1, loops, 1, len(setup.rx_indices), setup.samples)
    codes = rng.integers(-32768, 32768, shape).astype(np.float64)
    if setup.is_complex:
        codes = codes + 1j * rng.integers(-32768, 32768, shape)
    out = decode_frame(np.frombuffer(pack(setup, codes), "<i2"), _layout(setup))
    np.testing.assert_array_equal(out, codes[0, :, 0].astype(out.dtype))


@pytest.mark.parametrize("lanes", [2, 4])
@pytest.mark.parametrize("is_complex", [True, False])
@pytest.mark.parametrize("iq_order", ["iq", "qi"])
def test_decode_frame_codes_equals_decode_frame(
    lanes: int, is_complex: bool, iq_order: str
) -> None:
    """The live recorder's int16 path gives the codes of the float decoder, in every layout."""
    from radarcli.capture.dca1000 import decode_frame_codes

    layout = DcaLayout(lanes, is_complex, iq_order, 6, 4 if lanes == 4 else 3, 8)  # type: ignore[arg-type]
    words = np.random.default_rng(1).integers(-32768, 32767, layout.words_per_frame, dtype=np.int16)
    ref = decode_frame(words, layout)
    got = decode_frame_codes(words, layout)
    assert got.dtype == np.int16 and got.flags.c_contiguous
    want = np.stack([ref.real, ref.imag], axis=-1) if is_complex else ref
    assert np.array_equal(got, want.astype(np.int16))
