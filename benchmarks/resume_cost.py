"""What ``crowdtrack track``'s checkpoints cost, and what resuming costs, on a DroneCrowd-sized clip.

Renders a ``dronecrowd-like`` clip (1920 x 1080, about 200 people), tracks it once uninterrupted
(``summary.json``'s ``checkpoints`` gives how many were written, their total seconds and the last
one's size), then tracks it again in a subprocess stopped by SIGINT at the middle frame and
resumed with ``--resume``, and checks the resumed ``tracks.txt`` is the uninterrupted one byte for
byte. Prints one JSON line::

    python benchmarks/resume_cost.py --frames 60

The resume's own cost is its wall time minus what the uninterrupted run took without the frames
before the checkpoint (both start a process and load the networks): it decodes the frames before the
checkpoint without converting them, and localises the checkpoint's frame once more to re-derive the
feature map the checkpoint leaves out.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENTRY = "from crowdtrack.cli.app import main; main()"


def crowdtrack(*argv: str) -> float:
    """Run the command line in a subprocess; returns its wall time."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", ENTRY, *argv], check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--preset", default="dronecrowd-like")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        crowdtrack("sim", "--preset", args.preset, "--frames", str(args.frames), "--seed", "2", "--out", str(root))
        video = next(root.glob("*/*.mp4"))
        track = ["track", str(video), "--set", "confirmation.min_hits=5"]
        whole_s = crowdtrack(*track, "--out", str(root / "whole"))
        whole = json.loads((root / "whole" / "summary.json").read_text())
        proc = subprocess.Popen([sys.executable, "-c", ENTRY, *track, "--out", str(root / "cut")],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while not (root / "cut" / "summary.json").is_file() or json.loads(
                (root / "cut" / "summary.json").read_text())["frames"] < args.frames // 2:
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        proc.wait()
        stopped = json.loads((root / "cut" / "summary.json").read_text())["frames"]
        resume_s = crowdtrack(*track, "--out", str(root / "cut"), "--resume")
        same = (root / "cut" / "tracks.txt").read_bytes() == (root / "whole" / "tracks.txt").read_bytes()
        per_frame_s = sum(whole["ms_per_frame"].values()) / 1e3
        print(json.dumps({
            "clip": f"{args.preset}, {args.frames} frames, {whole['frame_size']}", "people": whole["unique_count"],
            "uninterrupted_s": round(whole_s, 2), "s_per_frame": round(per_frame_s, 3),
            "checkpoints": whole["checkpoints"],
            "checkpoint_share": round(whole["checkpoints"]["seconds"] / (per_frame_s * args.frames), 4),
            "stopped_after_frame": stopped, "resume_s": round(resume_s, 2),
            "resume_overhead_s": round(resume_s - (whole_s - per_frame_s * stopped), 2),
            "resumed_tracks_identical": same}))


if __name__ == "__main__":
    main()
