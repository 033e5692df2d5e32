"""``crowdtrack geo`` at scale, files included: 2,000 tracks over 10,000 frames from disk to report.

Usage::

    python benchmarks/geo_files.py [--tracks 2000] [--frames 10000] [--out DIR]

Writes the scene of ``benchmarks/geo_speed.py`` (a drifting, turning nadir camera at 60 m over
2,000 people; about 1.9 million tracked points) as the files a user has: ``tracks.txt`` (MOT),
``telemetry.csv`` (crowdtrack's), ``camera.json`` and ``seqinfo.ini``; then runs ``georeference`` on
them and prints the seconds of each stage (reading and geo-referencing, analytics, the GeoJSON/CSV
files, the report page) and the size of every file.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import geo_speed  # noqa: E402

from crowdtrack.geo.georef import ground_to_pixel  # noqa: E402
from crowdtrack.io.mot import write_mot  # noqa: E402
from crowdtrack.jobs.georeference import georeference, video_facts  # noqa: E402
from crowdtrack.types import MotTable  # noqa: E402


def write_inputs(folder: Path, tracks: int, frames: int) -> int:
    """The scene's files in ``folder``; returns the number of tracked points."""
    poses = geo_speed.camera(frames)
    people = geo_speed.people(poses, tracks, np.random.default_rng(0))
    uv = ground_to_pixel(poses, people.frame, np.column_stack([people.east_m, people.north_m]), 1.7)
    write_mot(folder / "tracks.txt", MotTable.from_points(people.frame, people.track_id, uv, people.score))
    lat, lon = poses.lat_lon()
    rows = (f"{i + 1},{i / geo_speed.FPS!r},{a!r},{b!r},{h!r},{psi % 360.0!r},-90.0\n" for i, (a, b, h, psi) in
            enumerate(zip(lat.tolist(), lon.tolist(), poses.alt_m.tolist(), poses.heading_deg.tolist(), strict=True)))
    with open(folder / "telemetry.csv", "w") as fh:
        fh.write("frame,time_s,lat,lon,alt_m,heading_deg,gimbal_pitch_deg\n")
        fh.writelines(rows)
    (folder / "camera.json").write_text(json.dumps({"width": 1920, "height": 1080, "hfov_deg": 69.0}))
    (folder / "seqinfo.ini").write_text(f"[Sequence]\nframeRate={geo_speed.FPS:g}\nseqLength={frames}\n"
                                        "imWidth=1920\nimHeight=1080\n")
    return len(people)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracks", type=int, default=2000)
    parser.add_argument("--frames", type=int, default=10000)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    folder = args.out or Path(tempfile.mkdtemp())
    folder.mkdir(parents=True, exist_ok=True)
    points = write_inputs(folder, args.tracks, args.frames)
    t0 = time.perf_counter()
    facts = video_facts(folder / "tracks.txt", folder / "telemetry.csv")
    summary = georeference(folder / "tracks.txt", folder / "telemetry.csv", folder / "out",
                         camera=folder / "camera.json", facts=facts)
    print(f"{points:,} points of {summary['unique_count']:,} tracks over {args.frames:,} frames: "
          f"{time.perf_counter() - t0:.1f} s in all")
    print("seconds:", summary["seconds"])
    for name in summary["files"]:
        print(f"  {name:20s} {(folder / 'out' / name).stat().st_size / 1e6:8.1f} MB")


if __name__ == "__main__":
    main()
