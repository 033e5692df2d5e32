"""Track a drone video and print how many people were counted in each minute.

Usage: python examples/track_video_counts_per_minute.py [VIDEO [TELEMETRY]] [--out DIR]

Without a video, a short simulated clip is rendered first (``crowdtrack sim``), so the example runs
anywhere. A person is counted in the minute they are first confirmed; "in view" is the mean number of
people shown per frame in that minute.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import crowdtrack as ct


def counts_per_minute(run: ct.Run, fps: float) -> list[tuple[int, int, float]]:
    """(minute, people first seen in it, mean people in view) for every minute of the run."""
    tracks = run.tracks()
    per_frame = np.asarray(run.count_per_frame, dtype=float)
    frames_per_minute = max(1, round(60 * fps))
    first_frame = {int(i): int(f) for i, f in zip(tracks.id[::-1], tracks.frame[::-1], strict=True)}
    new = np.bincount((np.array(list(first_frame.values()), dtype=int) - 1) // frames_per_minute,
                      minlength=len(per_frame) // frames_per_minute + 1)
    return [(m, int(new[m]), float(per_frame[m * frames_per_minute:(m + 1) * frames_per_minute].mean()))
            for m in range(int(np.ceil(len(per_frame) / frames_per_minute)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("video", nargs="?", type=Path)
    parser.add_argument("telemetry", nargs="?", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="crowdtrack-example-"))
    video, telemetry = args.video, args.telemetry
    if video is None:  # a 3-second simulated flight with its telemetry
        clip = ct.simulate("tiny", work, seed=7, frames=75)
        video, telemetry = clip / "tiny.mp4", clip / "telemetry.csv"
    run = ct.track_video(video, args.out or work / "run", telemetry=telemetry)
    fps = run.summary["source_fps"]
    print(f"{run.unique_count} people counted in {run.summary['frames']} frames ({run.fps:.1f} fps)")
    for minute, new, in_view in counts_per_minute(run, fps):
        print(f"minute {minute + 1}: {new} new people, {in_view:.1f} in view on average")


if __name__ == "__main__":
    main()
