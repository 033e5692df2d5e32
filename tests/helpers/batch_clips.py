"""Tiny clips for the ``crowdtrack batch`` tests: a folder of ``crowdtrack sim`` clips, one of them with a
corrupt video, and what ``crowdtrack track`` writes for each good one alone."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from crowdtrack.jobs.track_video import track_video
from crowdtrack.sim.clip import simulate_clip
from crowdtrack.sim.config import load_preset

#: Frames of each clip: enough for confirmed tracks with min_hits 3, and for a task to be killed mid-way.
FRAMES = 20
#: The options of every source (``crowdtrack track`` and ``crowdtrack batch`` alike): tracks confirmed
#: after 3 frames so that the short clips have some, a lag of 3 frames, no report page.
TRACK_OPTIONS = ("--set", "confirmation.min_hits=3", "--lag", "0.12", "--no-report")
GOOD = ("clip0", "clip1", "clip2")
CORRUPT = "clip3"


def make_clips(folder: Path) -> Path:
    """Four clips in ``folder``; ``clip3``'s video is cut to its first 3000 bytes (no frame decodes)."""
    config, base = load_preset("tiny")
    for i, name in enumerate((*GOOD, CORRUPT)):
        simulate_clip(replace(config, frames=FRAMES, name=name), 10 + i, folder, base)
    video = folder / CORRUPT / f"{CORRUPT}.mp4"
    video.write_bytes(video.read_bytes()[:3000])
    return folder


def track_alone(clips: Path, out: Path) -> dict[str, bytes]:
    """``tracks.txt`` of each good clip tracked alone by the job of ``crowdtrack track``."""
    tracks = {}
    for name in GOOD:
        clip = clips / name
        run = track_video(clip / f"{name}.mp4", out / name, telemetry=clip / "telemetry.csv",
                          overrides=["confirmation.min_hits=3"], lag_s=0.12, report=False)
        tracks[name] = run.tracks_file.read_bytes()
        assert tracks[name], f"{name} must have confirmed tracks"
    return tracks
