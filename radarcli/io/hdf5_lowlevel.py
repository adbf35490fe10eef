"""Many small HDF5 objects made cheaply: h5py's low-level API, property lists built once.

h5py's ``Group.create_dataset`` and ``obj.attrs[name] = value`` build a
creation property list, a datatype and a dataspace at every call (about 80 and
45 us); a ``process`` output has 40 datasets and 100 attributes, a fixed cost of
several ms per file; ``ds.dims[i].attach_scale(scale)`` costs 190 us where the
HDF5 call it makes costs 30. :func:`new_dataset`, :func:`set_attrs` and
:func:`attach_scale` make the same objects as those calls with the same
arguments (``track_times=False``, attributes listed by name, ASCII names, the
same file datatypes), reusing one property list and one datatype per kind.
``tests/io`` compares the files.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import h5py
import numpy as np
from h5py import h5a, h5d, h5ds, h5p, h5s, h5t


@functools.lru_cache(maxsize=16)
def _dcpl(
    chunks: tuple[int, ...] | None, deflate: int | None, shuffle: bool, fill_alloc: bool
) -> Any:
    """The dataset creation property list h5py's ``create_dataset`` builds for these options."""
    dcpl = h5p.create(h5p.DATASET_CREATE)
    if chunks is not None:
        dcpl.set_chunk(chunks)
    if fill_alloc:
        dcpl.set_fill_time(h5d.FILL_TIME_ALLOC)
    if shuffle:
        dcpl.set_shuffle()
    if deflate is not None:
        dcpl.set_deflate(deflate)
    dcpl.set_obj_track_times(False)
    dcpl.set_attr_creation_order(0)
    return dcpl


def _is_vlen_str(dtype: np.dtype[Any]) -> bool:
    return h5py.check_string_dtype(dtype) is not None


@functools.lru_cache(maxsize=32)
def _types(dtype: np.dtype[Any], vlen_str: bool) -> tuple[Any, Any]:
    """(file type, memory type) of ``dtype``, as h5py's attribute writer makes them.

    ``vlen_str`` is part of the key: numpy's object dtype compares equal with or
    without h5py's string metadata.
    """
    return h5t.py_create(dtype, logical=True), h5t.py_create(dtype)


def new_dataset(
    group: h5py.Group,
    name: str,
    dtype: Any,
    *,
    shape: tuple[int, ...] | None = None,
    maxshape: tuple[int | None, ...] | None = None,
    chunks: tuple[int, ...] | None = None,
    deflate: int | None = None,
    shuffle: bool = False,
    fill_alloc: bool = False,
    data: Any = None,
) -> h5py.Dataset:
    """``group.create_dataset(name, shape, dtype, data, maxshape=, chunks=, compression="gzip",
    compression_opts=deflate, shuffle=, fill_time="alloc" if fill_alloc)``, cheaper.

    ``data`` (converted to ``dtype``) gives the shape when ``shape`` is None.
    """
    dt = np.dtype(dtype)
    values = None if data is None else np.ascontiguousarray(data, dtype=dt)
    dims = values.shape if values is not None else tuple(shape or ())
    limit = None if maxshape is None else tuple(h5s.UNLIMITED if m is None else m for m in maxshape)
    space = h5s.create_simple(dims, limit)
    file_type = _types(dt, _is_vlen_str(dt))[0]
    dcpl = _dcpl(chunks, deflate, shuffle, fill_alloc)
    dsid = h5d.create(group.id, name.encode("ascii"), file_type, space, dcpl=dcpl)
    if values is not None:
        dsid.write(h5s.ALL, h5s.ALL, values)
    return h5py.Dataset(dsid)


def set_attrs(obj: h5py.HLObject, attrs: Mapping[str, Any]) -> None:
    """``obj.attrs[name] = value`` for new attribute names, in order, cheaper.

    A ``str`` becomes a scalar variable-length UTF-8 string, anything else
    ``np.asarray(value)`` (a Python int: int64), as h5py writes them. The names
    must not exist yet (h5py would delete the old one first).
    """
    for name, value in attrs.items():
        if isinstance(value, str):
            data = np.array(value, dtype=h5py.string_dtype())
        else:
            data = np.asarray(value, order="C")
        file_type, mem_type = _types(data.dtype, _is_vlen_str(data.dtype))
        attr = h5a.create(obj.id, name.encode("ascii"), file_type, h5s.create_simple(data.shape))
        try:
            attr.write(data, mtype=mem_type)
        finally:
            attr.close()


def attach_scale(ds: h5py.Dataset, scale: h5py.Dataset, dim: int) -> None:
    """``ds.dims[dim].attach_scale(scale)``: the same HDF5 call, without h5py's proxies."""
    h5ds.attach_scale(ds.id, scale.id, dim)
