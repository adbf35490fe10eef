"""Process outputs of one short simulated recording, and tracks in the layout of issue 14."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from mcap.writer import Writer

from radarcli.io.mcap_tracks import track_list_message
from radarcli.pipeline_config import preset
from radarcli.process import process_recording
from radarcli.products import TrackList
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario

#: Cycles of the side-by-side scene (two cars at 50 m, 0 and -4 deg) behind the outputs.
OUTPUT_CYCLES = 20


def make_sbs_outputs(tmp: Path) -> dict[str, Path]:
    """``recording`` and its outputs ``h5``, ``mcap`` (proposed, tracked), ``bf.h5`` (Bartlett)
    and ``untracked.h5`` (Bartlett, ``tracker = "none"``, no image)."""
    rec = tmp / "sbs.mcap"
    simulate_to_file(load_scenario("side-by-side"), rec, cycles=OUTPUT_CYCLES, seed=3)
    out = {"recording": rec, "h5": tmp / "sbs.h5", "mcap": tmp / "sbs.out.mcap"}
    out["bf.h5"] = tmp / "sbs.bf.h5"
    out["untracked.h5"] = tmp / "sbs.untracked.h5"
    process_recording(rec, out["h5"], preset("proposed"))
    process_recording(rec, out["mcap"], preset("proposed"))
    process_recording(rec, out["bf.h5"], preset("bf"))
    untracked = replace(preset("bf"), tracking=replace(preset("bf").tracking, tracker="none"))
    process_recording(rec, out["untracked.h5"], untracked, image=False)
    return out


#: Tracks in the MCAP layout of issue 14 (radarcli.TrackList, per-cycle arrays), which the
#: MCAP writer does not write yet: a test file carries them.
TRACKS = {  # two cycles: track 0 confirmed then coasting, track 1 tentative
    "cycle": [4, 4, 5],
    "time": [0.2, 0.2, 0.25],
    "track_id": [0, 1, 0],
    "status": [1, 0, 2],
    "x": [49.9, 30.0, 50.0],
    "y": [0.1, -3.5, 0.1],
    "vx": [-0.1, 1.0, -0.1],
    "vy": [0.0, 0.0, 0.0],
    "range": [49.9, 30.2, 50.0],
    "azimuth": [0.11, -6.65, 0.11],
    "radial_velocity": [-0.1, 1.0, -0.1],
}


def write_mcap_tracks(path: Path, style: str = "schema") -> None:
    """A minimal MCAP process output with /radar/tracks messages (radarcli.TrackList).

    ``style = "schema"``: the messages of :func:`radarcli.io.mcap_tracks.track_list_message`
    (a list of track objects, status by name); ``"arrays"``: per-cycle arrays named as the
    columns (the layout the tracking issue first described).
    """
    with open(path, "wb") as stream:
        w = Writer(stream)
        w.start()
        sid = w.register_schema("radarcli.TrackList", "jsonschema", b"{}")
        ids = {t: w.register_channel(t, "json", sid) for t in ("/radar/pipeline", "/radar/targets")}
        ids["/radar/tracks"] = w.register_channel("/radar/tracks", "json", sid)
        pipe = json.dumps({"pipeline": {"name": "proposed"}, "image_topic": None}).encode()
        w.add_message(ids["/radar/pipeline"], 0, pipe, 0)
        for cycle in (4, 5):
            ns = int(cycle * 0.05e9)
            empty = {"cycle_index": cycle, "targets": []}
            w.add_message(ids["/radar/targets"], ns, json.dumps(empty).encode(), ns)
            rows = [i for i, c in enumerate(TRACKS["cycle"]) if c == cycle]
            cols = {k: [v[i] for i in rows] for k, v in TRACKS.items()}
            if style == "arrays":
                msg = {"cycle_index": cycle} | {
                    k: v for k, v in cols.items() if k not in ("cycle", "time")
                }
            else:
                n = len(rows)
                tracks = TrackList(
                    **{k: np.asarray(v) for k, v in cols.items()},
                    target_index=np.full(n, -1, dtype=np.int64),
                )
                stamp = {"sec": 0, "nsec": ns}
                msg = track_list_message(cycle, stamp, "radar", tracks)
            w.add_message(ids["/radar/tracks"], ns, json.dumps(msg).encode(), ns)
        w.finish()
