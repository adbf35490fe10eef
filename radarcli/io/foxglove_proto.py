"""Protobuf encoding of the two bulk channels, with Foxglove's official schemas.

``/radar/image`` (foxglove.CompressedImage) and ``/radar/grid`` (foxglove.Grid) are
protobuf messages of the ``foxglove-schemas-protobuf`` package; each channel's schema
record holds the ``FileDescriptorSet`` of its message (the message's ``.proto`` file and
its dependencies), which is how Foxglove, ``mcap-protobuf-support`` or any protobuf
library decodes them from the file alone. The other channels stay JSON.

Why binary for these two (200 highway cycles, 256 x 401 images; CPU time per cycle of the
levels, the PNG, the grid cells and the chunks' zstd level 1): JSON must carry bytes as base64,
which costs its own pass and hides the bytes' structure from zstd: 19.3 kB and 1.31-1.36 ms a
cycle (18.6 kB, 1.42-1.49 ms with the PNG deflated), against 15.9 kB and 1.07-1.11 ms as
protobuf with the PNG stored uncompressed (zstd compresses it better, and faster, than
deflate). The price: the ``protobuf`` and ``foxglove-schemas-protobuf`` packages, and 45 ms
to import them (only with images).
"""

from __future__ import annotations

import functools
from typing import Any

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from google.protobuf.descriptor_pb2 import FileDescriptorSet

from radarcli.io.foxglove_grid import GRID_FIELDS, GRID_Z_M, GridPlan

#: The protobuf message classes by schema name.
MESSAGE_CLASSES: dict[str, Any] = {
    "foxglove.CompressedImage": CompressedImage,
    "foxglove.Grid": Grid,
}


@functools.cache
def schema_data(name: str) -> bytes:
    """The serialized ``FileDescriptorSet`` of schema ``name`` (an MCAP schema record's
    data, encoding ``protobuf``): its file and every dependency, dependencies first."""
    files = FileDescriptorSet()
    seen: set[str] = set()

    def add(file: Any) -> None:
        for dep in file.dependencies:
            if dep.name not in seen:
                seen.add(dep.name)
                add(dep)
        file.CopyToProto(files.file.add())

    add(MESSAGE_CLASSES[name].DESCRIPTOR.file)
    return files.SerializeToString()


def compressed_image(time_ns: int, frame_id: str, png: bytes) -> bytes:
    """A foxglove.CompressedImage message (``format`` png) of one PNG file's bytes."""
    msg = CompressedImage(frame_id=frame_id, format="png", data=png)
    msg.timestamp.FromNanoseconds(time_ns)
    return msg.SerializeToString()


class GridEncoder:
    """foxglove.Grid messages of one :class:`GridPlan`: the geometry is built once."""

    def __init__(self, plan: GridPlan, frame_id: str) -> None:
        tmpl = Grid(
            frame_id=frame_id,
            column_count=plan.columns,
            row_stride=plan.columns * len(GRID_FIELDS),
            cell_stride=len(GRID_FIELDS),
        )
        tmpl.pose.position.y = plan.y_min_m
        tmpl.pose.position.z = GRID_Z_M
        tmpl.pose.orientation.w = 1.0
        tmpl.cell_size.x = tmpl.cell_size.y = plan.cell_m
        for f in GRID_FIELDS:
            tmpl.fields.add(name=f["name"], offset=f["offset"], type=PackedElementField.UINT8)
        self._template = tmpl

    def __call__(self, time_ns: int, cells: bytes | memoryview) -> bytes:
        """The message of one cycle's cell data (:meth:`GridPlan.cells`, as bytes)."""
        msg = Grid()
        msg.CopyFrom(self._template)
        msg.timestamp.FromNanoseconds(time_ns)
        msg.data = bytes(cells)
        return msg.SerializeToString()
