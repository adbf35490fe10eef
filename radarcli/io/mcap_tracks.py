"""The MCAP messages of the tracks: ``radarcli.TrackList`` (every live track, by id).

The per-cycle message of ``/radar/tracks`` (schema ``schemas/radarcli.TrackList.json``);
the 3D-panel view of the confirmed tracks is built from the same
:class:`~radarcli.products.TrackList` in :mod:`radarcli.io.mcap_products`.
"""

from __future__ import annotations

from typing import Any

from radarcli.products import TRACK_COASTING, TRACK_CONFIRMED, TRACK_TENTATIVE, TrackList

#: The status names of the schema, by status code.
STATUS_NAMES = {
    TRACK_TENTATIVE: "tentative",
    TRACK_CONFIRMED: "confirmed",
    TRACK_COASTING: "coasting",
}


def track_list_message(
    index: int, stamp: dict[str, int], frame_id: str, tracks: TrackList
) -> dict[str, Any]:
    """The ``radarcli.TrackList`` message of one cycle's tracks (JSON-ready)."""
    cols = {
        name: getattr(tracks, name).tolist()
        for name in ("track_id", "status", "x", "y", "vx", "vy", "range", "azimuth")
    }
    cols["radial_velocity"] = tracks.radial_velocity.tolist()
    cols["target_index"] = tracks.target_index.tolist()
    return {
        "cycle_index": int(index),
        "timestamp": stamp,
        "frame_id": frame_id,
        "tracks": [
            {
                "track_id": cols["track_id"][i],
                "status": STATUS_NAMES[cols["status"][i]],
                "x_m": cols["x"][i],
                "y_m": cols["y"][i],
                "vx_mps": cols["vx"][i],
                "vy_mps": cols["vy"][i],
                "range_m": cols["range"][i],
                "azimuth_deg": cols["azimuth"][i],
                "radial_velocity_mps": cols["radial_velocity"][i],
                "target_index": cols["target_index"][i],
            }
            for i in range(len(tracks))
        ],
    }
