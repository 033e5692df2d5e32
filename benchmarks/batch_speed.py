"""``crowdtrack batch`` against ``crowdtrack track`` run one clip after another, and the batch's per-task overhead.

Renders eight short clips (``--preset``, ``--frames``), then tracks them three ways, each with the
same options (``--no-report``):

* **serial CLI**: ``crowdtrack track`` once per clip, one after another, each a process of its own
  that loads the networks and uses every core, as a user would run it;
* **serial library**: :func:`crowdtrack.jobs.track_video.track_video` in one process, one clip
  after another (the networks loaded once), a lower bound for running them one at a time;
* **batch**: ``crowdtrack batch`` with ``--workers`` workers (default 2), Ray's start-up included.

It checks the batch's ``tracks.txt`` are the serial CLI's byte for byte, then prints the wall
times, the ratios, and from ``batch.json`` the per-task overhead: a task's time as the driver saw it
(sent to result back) minus the tracking inside it (``track_s``), for the tasks that were not a
worker's first (a first task also waits for its worker to start and load the networks, reported
apart as ``worker_load_s``); and that overhead against the processing time of a one-minute video
(1500 frames at the measured seconds per frame of one worker). Prints one JSON line last::

    nice -n 5 python benchmarks/batch_speed.py --frames 40 [--rounds 3]

The machine's load (``/proc/loadavg``) before, after each round and at the end is printed with the
numbers: on a shared machine the ratio moves with what else runs (``--rounds`` runs the three ways in
turn several times and reports medians, so that a change of load does not fall on one way only).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENTRY = "from crowdtrack.cli.app import main; main()"
OPTIONS = ("--no-report",)


def crowdtrack(*argv: str, check: bool = True) -> float:
    """Run the command line in a subprocess; returns its wall time."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", ENTRY, *argv], check=check, capture_output=True)
    return time.perf_counter() - t0


def load() -> str:
    return Path("/proc/loadavg").read_text().strip() if Path("/proc/loadavg").is_file() else "?"


def serial_library(clips: list[Path], out: Path) -> float:
    from crowdtrack.jobs.track_video import track_video

    t0 = time.perf_counter()
    for clip in clips:
        track_video(clip / f"{clip.name}.mp4", out / clip.name, telemetry=clip / "telemetry.csv", report=False)
    return time.perf_counter() - t0


def overheads(doc: dict) -> dict:
    """Per-task overhead (driver's task time minus the tracking in it) of the tasks after each worker's
    first, and the tracking's seconds per frame."""
    first: set[int] = set()
    later, per_frame = [], []
    for r in sorted(doc["sources"], key=lambda r: r["started_at"]):
        per_frame.append(r["track_s"] / max(r["frames"], 1))
        if r["pid"] in first:
            later.append(r["task_s"] - r["track_s"])
        first.add(r["pid"])
    later.sort()
    return {"overhead_s_median": later[len(later) // 2] if later else None, "overhead_s_max": max(later, default=None),
            "tasks_after_first": len(later), "s_per_frame": sum(per_frame) / len(per_frame)}


def one_round(clips: list[Path], root: Path, workers: int) -> dict:
    """The three ways once, in this order, each into fresh folders; their wall times and the batch's record."""
    serial_cli_s = 0.0
    for clip in clips:
        serial_cli_s += crowdtrack("track", str(clip / f"{clip.name}.mp4"), "--out", str(root / "serial" / clip.name),
                                   "--telemetry", str(clip / "telemetry.csv"), *OPTIONS)
    library_s = serial_library(clips, root / "library")
    batch_s = crowdtrack("batch", str(clips[0].parent), "--out", str(root / "batch"), "--workers", str(workers),
                         *OPTIONS, check=False)
    doc = json.loads((root / "batch" / "batch.json").read_text())
    same = all((root / "batch" / c.name / "tracks.txt").read_bytes()
               == (root / "serial" / c.name / "tracks.txt").read_bytes() for c in clips)
    return {"serial_cli_s": serial_cli_s, "serial_library_s": library_s, "batch_s": batch_s, "doc": doc,
            "same": same, "load": load()}


def median(values: list[float]) -> float:
    return sorted(values)[len(values) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--preset", default="demo")
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--clips", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=1, help="the three ways in turn, this many times (medians)")
    args = parser.parse_args()
    before = load()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for i in range(args.clips):
            crowdtrack("sim", "--preset", args.preset, "--frames", str(args.frames), "--seed", str(i),
                       "--name", f"clip{i}", "--out", str(root / "clips"))
        clips = sorted((root / "clips").iterdir())
        rounds = [one_round(clips, root / f"round{r}", args.workers) for r in range(args.rounds)]
    doc = rounds[-1]["doc"]
    cost = overheads(doc)
    minute_s = 1500 * cost["s_per_frame"]
    serial_cli_s = median([r["serial_cli_s"] for r in rounds])
    library_s = median([r["serial_library_s"] for r in rounds])
    batch_s = median([r["batch_s"] for r in rounds])
    start_s = doc["ray_start_s"] + max(doc["worker_load_s"])
    result = {
        "preset": args.preset, "frames": args.frames, "clips": args.clips, "workers": args.workers,
        "rounds": [{k: (round(v, 2) if isinstance(v, float) else v) for k, v in r.items() if k != "doc"}
                   for r in rounds],
        "serial_cli_s": round(serial_cli_s, 2), "serial_library_s": round(library_s, 2), "batch_s": round(batch_s, 2),
        "ratio_vs_cli": round(serial_cli_s / batch_s, 3), "ratio_vs_library": round(library_s / batch_s, 3),
        "ray_start_s": round(doc["ray_start_s"], 2), "batch_inner_s": round(doc["wall_s"], 2),
        "worker_load_s": doc["worker_load_s"], "done": doc["done"],
        "same_tracks_as_track": all(r["same"] for r in rounds),
        "overhead_s_median": cost["overhead_s_median"], "overhead_s_max": cost["overhead_s_max"],
        "tasks_after_first": cost["tasks_after_first"], "one_minute_video_s": round(minute_s, 1),
        "overhead_pct_of_one_minute_video": (round(100 * cost["overhead_s_max"] / minute_s, 3)
                                             if cost["overhead_s_max"] is not None else None),
        "startup_pct_of_one_minute_video": round(100 * start_s / minute_s, 2),
        "load_before": before, "load_after": load(),
    }
    print(f"serial crowdtrack track: {serial_cli_s:.1f} s; serial track_video: {library_s:.1f} s; "
          f"crowdtrack batch --workers {args.workers}: {batch_s:.1f} s (Ray start {doc['ray_start_s']:.1f} s) -> "
          f"{result['ratio_vs_cli']:.2f}x / {result['ratio_vs_library']:.2f}x less wall time (medians of "
          f"{args.rounds} rounds)")
    print(f"per-task overhead {cost['overhead_s_max']} s at most over {cost['tasks_after_first']} tasks, each "
          f"worker's model load {doc['worker_load_s']} s, Ray start {doc['ray_start_s']:.1f} s, against "
          f"{minute_s:.0f} s for a one-minute video")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
