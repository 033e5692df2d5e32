"""Put a run's tracks on the map as GeoJSON and count the people crossing a line.

Usage: python examples/counting_line_geojson.py

A simulated flight is tracked (its telemetry and camera file come with it) and put on the map; a
counting line is then drawn north-south through the middle of the crowd, in latitude and longitude,
and ``ct.georeference`` writes ``tracks.geojson`` (every tracked point: open it in QGIS),
``lines_zones.geojson`` and the line's counts of people crossing it eastwards (in) and westwards
(out).
"""

from __future__ import annotations

import csv
import statistics
import tempfile
from pathlib import Path

import crowdtrack as ct

#: Half the line's length in degrees of latitude (1e-5 degrees is about 1.1 m).
HALF_LENGTH_DEG = 2e-4


def main() -> None:
    work = Path(tempfile.mkdtemp(prefix="crowdtrack-example-"))
    clip = ct.simulate("tiny", work, seed=11, frames=100)
    run = ct.track_video(clip / "tiny.mp4", work / "run", telemetry=clip / "telemetry.csv", report=False)
    with open(work / "run" / "tracks.csv", encoding="utf-8") as rows:  # written by the map step of the run
        points = [(float(r["lat"]), float(r["lon"])) for r in csv.DictReader(rows)]
    lat, lon = statistics.median(p[0] for p in points), statistics.median(p[1] for p in points)
    line = work / "line.yaml"
    line.write_text(f"lines:\n  - name: middle\n    points: [[{lat - HALF_LENGTH_DEG}, {lon}], "
                    f"[{lat + HALF_LENGTH_DEG}, {lon}]]\n", encoding="utf-8")
    summary = ct.georeference(run.tracks_file, clip / "telemetry.csv", work / "map", camera=clip / "camera.json",
                              lines=line, report=False)
    print(f"{run.unique_count} people tracked; {summary['points']} points in {work / 'map' / 'tracks.geojson'}")
    for counted in summary["lines"]:
        print(f"line {counted['name']}: {counted['in']} in, {counted['out']} out")


if __name__ == "__main__":
    main()
