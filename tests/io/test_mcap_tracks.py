"""The track scene's templates give the bytes of the dict path (``dumps(track_scene)``),
for every status, slow and fast tracks, odd coordinates and ids; a frame id that
collides with a sentinel falls back to the dict path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from radarcli.io.json_fast import dumps
from radarcli.io.mcap_tracks import TRACK_RGBA, TrackSceneEncoder, track_scene
from radarcli.products import TRACK_COASTING, TRACK_CONFIRMED, TRACK_TENTATIVE, TrackList


def _tracks(seed: int, n: int) -> TrackList:
    rng = np.random.default_rng(seed)
    status = rng.choice([TRACK_TENTATIVE, TRACK_CONFIRMED, TRACK_COASTING], n)
    speed_scale = rng.choice([0.0, 0.3, 30.0], (2, n))  # standing, below and above 0.5 m/s
    return TrackList(
        cycle=np.zeros(n, dtype=np.int64),
        time=np.zeros(n),
        track_id=rng.integers(0, 10**6, n),
        status=status.astype(np.int64),
        x=rng.normal(size=n) * 10.0 ** rng.integers(-8, 6, n),
        y=rng.normal(size=n) * 30.0,
        vx=rng.normal(size=n) * speed_scale[0],
        vy=rng.normal(size=n) * speed_scale[1],
        range=np.ones(n),
        azimuth=np.zeros(n),
        radial_velocity=np.zeros(n),
        target_index=np.full(n, -1, dtype=np.int64),
    )


@pytest.mark.parametrize("seed", range(6))
def test_track_scene_encoder_gives_the_dict_paths_bytes(seed: int) -> None:
    encoder = TrackSceneEncoder("radar")
    assert encoder._ok
    stamp = {"sec": 1_167_609_600 + seed, "nsec": 50_000_000 * seed}
    for n in (0, 1, 40):
        tracks = _tracks(seed, n)
        got = encoder(stamp, tracks)
        assert got == dumps(track_scene(stamp, "radar", tracks))
        entities = json.loads(got)["entities"]
        assert len(entities) == int(np.isin(tracks.status, list(TRACK_RGBA)).sum())


def test_a_colliding_frame_id_falls_back_to_the_dict_path() -> None:
    """A frame id holding the x sentinel's text would be filled as x: the probe sees it."""
    frame = "1234567.125"
    encoder = TrackSceneEncoder(frame)
    tracks = _tracks(1, 12)
    stamp = {"sec": 5, "nsec": 6}
    assert encoder(stamp, tracks) == dumps(track_scene(stamp, frame, tracks))
    assert not encoder._ok
