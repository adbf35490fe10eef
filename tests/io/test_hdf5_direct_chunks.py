"""HDF5 image chunks encoded by radarcli (shuffle + deflate) read back through HDF5's filters."""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr
from numpy.typing import NDArray

from radarcli.io.hdf5_products import (
    PLANE_STRATEGIES,
    Hdf5ProductWriter,
    _adler32_zeros,
    deflate_planes,
    encode_shuffle_deflate,
    shuffle_bytes,
)
from radarcli.io.precision import round_mantissa
from radarcli.products import TargetList, TrackList

BINS, ANGLES = 64, 101


@dataclass(frozen=True)
class _Result:
    """The fields of a CycleResult that Hdf5ProductWriter reads."""

    index: int
    time_s: float
    image_db: NDArray[np.float32]
    targets: TargetList
    tracks: TrackList = field(default_factory=TrackList.empty)
    image_waves: None = None
    cycles_averaged: int = 1

    @property
    def log_time_ns(self) -> int:
        return round(self.time_s * 1e9)


def _image(rng: np.random.Generator, bins: int = BINS, angles: int = ANGLES) -> NDArray[np.float32]:
    """A MUSIC-like image in dB: a few peaks per row over a noisy floor, rows start at 0 dB,
    and the near range bins (below the minimum detection range) all zero."""
    az = np.linspace(-20.0, 20.0, angles)
    peaks = rng.uniform(-15.0, 15.0, (bins, 2))
    width = rng.uniform(0.3, 2.0, (bins, 2))
    p = 1.0 + rng.exponential(0.2, (bins, angles))
    for k in range(2):
        p += (
            1e4
            * rng.uniform(0.0, 1.0, (bins, 1))
            / (1 + ((az - peaks[:, k : k + 1]) / width[:, k : k + 1]) ** 2)
        )
    img = 10.0 * np.log10(p / p.min(axis=1, keepdims=True))
    img[:5] = 0.0
    return img.astype(np.float32)


def _write(path: Path, images: list[NDArray[np.float32]], **kwargs: object) -> None:
    with Hdf5ProductWriter(
        path,
        range_m=np.arange(images[0].shape[0]) * 0.5,
        azimuth_deg=np.linspace(-20.0, 20.0, images[0].shape[1]),
        radar_config={"num_channels": 8},
        pipeline_config={"name": "test"},
        source="test.mcap",
        image=True,
        **kwargs,  # type: ignore[arg-type]
    ) as w:
        for i, img in enumerate(images):
            w.write(_Result(i, 0.05 * i, img, TargetList.empty()))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def images() -> list[NDArray[np.float32]]:
    rng = np.random.default_rng(7)
    out = [_image(rng) for _ in range(37)]  # two full flushes of 16 and a partial one
    # Values the rounding treats specially, in one cycle: the low byte plane is not zero there.
    special = out[20].copy()
    special[10, :8] = [np.nan, np.inf, -np.inf, -3.5, -0.0, 1e-42, np.float32(3.4e38), -1.25]
    special[11, 0] = np.frombuffer(np.uint32(0x7F800001).tobytes(), np.float32)[0]  # a NaN payload
    out[20] = special
    return out


@pytest.fixture(scope="module")
def h5file(images: list[NDArray[np.float32]], tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("direct") / "out.h5"
    _write(path, images)
    return path


def test_read_back_equals_rounded_image(h5file: Path, images: list[NDArray[np.float32]]) -> None:
    with h5py.File(h5file) as f:
        stored = f["image"][()]
        assert stored.shape == (len(images), BINS, ANGLES) and stored.dtype == np.float32
        assert f.attrs["num_cycles"] == len(images)
    for i, img in enumerate(images):
        # Bit for bit, so NaN payloads, -0.0 and infinities count too.
        np.testing.assert_array_equal(
            stored[i].view(np.uint32), round_mantissa(img).view(np.uint32)
        )


def test_dataset_declares_standard_shuffle_and_deflate(h5file: Path) -> None:
    with h5py.File(h5file) as f:
        img = f["image"]
        assert img.chunks == (1, BINS, ANGLES)
        assert img.shuffle and img.compression == "gzip" and img.compression_opts == 1
        dcpl = img.id.get_create_plist()
        filters = [dcpl.get_filter(k)[0] for k in range(dcpl.get_nfilters())]
        assert filters == [h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_DEFLATE]  # in this order
        for i in range(img.shape[0]):
            assert img.id.get_chunk_info(i).filter_mask == 0  # every filter applied


def test_xarray_opens_it(h5file: Path, images: list[NDArray[np.float32]]) -> None:
    with xr.open_dataset(h5file, engine="h5netcdf") as ds:
        assert ds["image"].dims == ("time", "range", "azimuth")
        np.testing.assert_array_equal(ds["image"].values[3], round_mantissa(images[3]))


def test_stored_chunk_is_plain_zlib_of_the_shuffled_bytes(
    h5file: Path, images: list[NDArray[np.float32]]
) -> None:
    with h5py.File(h5file) as f:
        for i in (0, 20, len(images) - 1):
            mask, chunk = f["image"].id.read_direct_chunk((i, 0, 0))
            assert mask == 0
            planes = shuffle_bytes(round_mantissa(images[i]))
            assert zlib.decompress(chunk) == planes.tobytes()


def test_shuffle_matches_hdf5_filter(tmp_path: Path) -> None:
    """The chunk HDF5 itself writes (shuffle + gzip) inflates to our shuffled bytes."""
    img = round_mantissa(_image(np.random.default_rng(3)))
    with h5py.File(tmp_path / "ref.h5", "w") as f:
        ds = f.create_dataset(
            "x", data=img[None], chunks=(1, *img.shape), shuffle=True, compression="gzip"
        )
        _, chunk = ds.id.read_direct_chunk((0, 0, 0))
    assert zlib.decompress(chunk) == shuffle_bytes(img).tobytes()


def test_size_close_to_hdf5_level_1(tmp_path: Path) -> None:
    """Run-length coding per byte plane costs little size against HDF5's gzip level 1 over
    the whole chunk: 1.14x on these images, 1.12x on the 256 x 401 highway images (the
    bound leaves room for another zlib build)."""
    rng = np.random.default_rng(5)
    imgs = np.stack([round_mantissa(_image(rng, 256, 401)) for _ in range(4)])
    ours = sum(len(encode_shuffle_deflate(im)) for im in imgs)
    with h5py.File(tmp_path / "ref.h5", "w") as f:
        ds = f.create_dataset(
            "x",
            data=imgs,
            chunks=(1, 256, 401),
            shuffle=True,
            compression="gzip",
            compression_opts=1,
        )
        theirs = sum(len(ds.id.read_direct_chunk((i, 0, 0))[1]) for i in range(len(imgs)))
    assert ours <= 1.2 * theirs


def test_zero_plane_shortcut_gives_the_same_bytes() -> None:
    rng = np.random.default_rng(1)
    n = 70001  # over the 65521 Adler-32 modulus
    planes = rng.integers(0, 4, (4, n), dtype=np.uint8)
    planes[0] = 0
    planes[2] = 0
    out = deflate_planes(planes, PLANE_STRATEGIES)
    assert zlib.decompress(out) == planes.tobytes()
    # Coded the long way: every row through its own compressor.
    parts = [b"\x78\x01"]
    for k in range(4):
        c = zlib.compressobj(1, zlib.DEFLATED, -15, 8, PLANE_STRATEGIES[k])
        parts += (c.compress(planes[k]), c.flush(zlib.Z_FINISH if k == 3 else zlib.Z_FULL_FLUSH))
    parts.append(zlib.adler32(planes).to_bytes(4, "big"))
    assert out == b"".join(parts)
    for start in (1, 0xFFF0FFF0, zlib.adler32(b"abc"), 0x0000FFF0):
        for m in (0, 1, 1000, n, 3 * 65521 + 7):
            assert _adler32_zeros(m, start) == zlib.adler32(bytes(m), start)


def test_mixed_strategies_and_bad_arguments() -> None:
    planes = shuffle_bytes(round_mantissa(_image(np.random.default_rng(2))))
    strategies = (zlib.Z_RLE, zlib.Z_RLE, zlib.Z_DEFAULT_STRATEGY, zlib.Z_HUFFMAN_ONLY)
    assert zlib.decompress(deflate_planes(planes, strategies)) == planes.tobytes()
    with pytest.raises(ValueError, match="3 strategies for 4 byte planes"):
        deflate_planes(planes, strategies[:3])


def test_identical_bytes_run_to_run(tmp_path: Path, images: list[NDArray[np.float32]]) -> None:
    _write(tmp_path / "a.h5", images)
    _write(tmp_path / "b.h5", images)
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()


def test_wrong_image_shape_is_an_error_and_leaves_no_file(
    tmp_path: Path, images: list[NDArray[np.float32]]
) -> None:
    bad = [*images[:3], images[3][:, :-1]]
    with pytest.raises(ValueError, match=r"cycle 3: image shape \(64, 100\) is not"):
        _write(tmp_path / "bad.h5", bad)
    assert list(tmp_path.iterdir()) == []
