"""Process outputs of one short simulated recording, and tracks in the layout of issue 14."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
from mcap.writer import Writer

from radarcli.pipeline_config import preset
from radarcli.process import process_recording
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario

#: Cycles of the side-by-side scene (two cars at 50 m, 0 and -4 deg) behind the outputs.
OUTPUT_CYCLES = 20


def make_sbs_outputs(tmp: Path) -> dict[str, Path]:
    """``recording`` and its outputs ``h5``, ``mcap`` (proposed) and ``bf.h5`` (Bartlett)."""
    rec = tmp / "sbs.mcap"
    simulate_to_file(load_scenario("side-by-side"), rec, cycles=OUTPUT_CYCLES, seed=3)
    out = {"recording": rec, "h5": tmp / "sbs.h5", "mcap": tmp / "sbs.out.mcap"}
    out["bf.h5"] = tmp / "sbs.bf.h5"
    process_recording(rec, out["h5"], preset("proposed"))
    process_recording(rec, out["mcap"], preset("proposed"))
    process_recording(rec, out["bf.h5"], preset("bf"))
    return out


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


def write_h5_tracks(path: Path) -> None:
    """Add a ``tracks`` group as issue 14 lays it out to an HDF5 output."""
    with h5py.File(path, "a") as f:
        g = f.create_group("tracks")
        for name, values in TRACKS.items():
            dtype = np.int8 if name == "status" else None
            g.create_dataset(name, data=np.asarray(values, dtype=dtype))
        g["status"].attrs["flag_values"] = np.array([0, 1, 2], dtype=np.int8)
        g["status"].attrs["flag_meanings"] = "tentative confirmed coasting"
        n = f["targets/cycle"].shape[0]  # the targets gain their track (-1: none)
        f["targets"].create_dataset("track_id", data=np.where(np.arange(n) % 2, 0, -1))


def write_mcap_tracks(path: Path) -> None:
    """A minimal MCAP process output with /radar/tracks messages (radarcli.TrackList)."""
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
            msg = {"cycle_index": cycle} | {
                k: [v[i] for i in rows] for k, v in TRACKS.items() if k not in ("cycle", "time")
            }
            w.add_message(ids["/radar/tracks"], ns, json.dumps(msg).encode(), ns)
        w.finish()
