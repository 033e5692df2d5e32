"""The data the report page embeds, from a geo-referenced run and its ground analytics.

The page (:mod:`crowdtrack.viz.report`) draws what this gives it: the drone's path and footprints,
every tracked point with its speed, the counts, the density layer with flow arrows, the counting
lines and zones and the speed histogram, in WGS84 ``[lon, lat]`` rounded to 7 decimals (about
1 cm) and with NaN as ``null``.
"""

from __future__ import annotations

import numpy as np

from crowdtrack.geo.analysis import Analytics
from crowdtrack.geo.density import DensityGrid
from crowdtrack.geo.geojson import closed_ring, finite, rounded
from crowdtrack.geo.georef import Georeferenced, lon_lat

#: The report redraws the footprint this often (the exports keep one a second): a climbing
#: drone's view grows visibly within a second.
REPORT_FOOTPRINT_EVERY_S = 0.2


def flow_arrows(grid: DensityGrid, min_points: int = 10) -> list[dict]:
    """One arrow per density cell with enough points: from the cell's centre along its mean velocity,
    the fastest cell's arrow 0.9 cells long."""
    speed = np.hypot(grid.flow_east_mps, grid.flow_north_mps)
    keep = (grid.count >= min_points) & np.isfinite(speed) & (speed > 0.05)
    if not keep.any():
        return []
    rows, cols = np.nonzero(keep)
    centre = np.column_stack([grid.east0_m + (cols + 0.5) * grid.cell_m, grid.north0_m + (rows + 0.5) * grid.cell_m])
    scale = 0.9 * grid.cell_m / speed[keep].max()
    tip = centre + scale * np.column_stack([grid.flow_east_mps[keep], grid.flow_north_mps[keep]])
    start = np.round(lon_lat(centre, grid.origin_lat, grid.origin_lon), 7).tolist()
    end = np.round(lon_lat(tip, grid.origin_lat, grid.origin_lon), 7).tolist()
    return [{"from": a, "to": b, "speed_mps": round(float(v), 3)} for a, b, v in zip(start, end, speed[keep],
                                                                                     strict=True)]


def _density_layer(grid: DensityGrid) -> dict:
    observed = np.isfinite(grid.density)
    return {"cell_m": grid.cell_m, "max": float(np.nanmax(grid.density)) if observed.any() else 0.0,
            "cells": [{"ring": np.round(r, 7).tolist(), "persons_per_m2": round(float(d), 4),
                       "observed_s": round(float(s), 2)}
                      for r, d, s in zip(grid.rings(observed), grid.density[observed], grid.observed_s[observed],
                                         strict=True)]}


def _lines_and_zones(stats: Analytics, origin: tuple[float, float]) -> dict:
    return {
        "lines": [{"name": ln.name, "coords": np.round(lon_lat(np.stack([ln.a_m, ln.b_m]), *origin), 7).tolist(),
                   "in": ln.in_total, "out": ln.out_total, "observed_fraction": round(ln.observed_fraction, 4),
                   "bin_s": ln.bin_s, "bins": {"start_s": (np.arange(len(ln.bin_in)) * ln.bin_s).tolist(),
                                               "in": ln.bin_in.tolist(), "out": ln.bin_out.tolist()}}
                  for ln in stats.lines],
        "zones": [{"name": z.name, "ring": np.round(lon_lat(z.polygon_m, *origin), 7).tolist(),
                   "unique_visitors": z.unique_visitors, "mean_dwell_s": finite(z.mean_dwell_s),
                   "occupancy": z.occupancy.tolist()} for z in stats.zones],
    }


def report_data(geo: Georeferenced, stats: Analytics, *, title: str, video_name: str | None,
                tile_url: str | None = None, raster: dict | None = None) -> dict:
    """The data the report page embeds (its layout is ``crowdtrack.viz.report.write_report``'s)."""
    poses, tracks = geo.poses, geo.tracks
    lat, lon = poses.lat_lon()
    every = max(1, round(REPORT_FOOTPRINT_EVERY_S * poses.fps))
    hist = stats.histogram
    edges = np.where(np.isfinite(hist.edges), hist.edges, hist.edges[-2] + (hist.edges[-2] - hist.edges[-3]))
    return {
        "meta": {"title": title, "fps": poses.fps, "num_frames": len(poses), "width": poses.intr.width,
                 "height": poses.intr.height, "start_utc": geo.start_utc.isoformat().replace("+00:00", "Z")
                 if geo.start_utc else None, "origin": {"lat": poses.origin_lat, "lon": poses.origin_lon},
                 "assumed": list(geo.assumed), "tile_url": tile_url, "tile_attribution": None,
                 "video": video_name, "unique_count": int(stats.counts.unique), "raster": raster},
        "drone": {"lon": rounded(lon, 7), "lat": rounded(lat, 7), "alt_m": rounded(poses.alt_m, 2),
                  "heading_deg": rounded(poses.heading_deg, 2)},
        "footprints": {"frames": list(range(1, len(poses) + 1, every)),
                       "rings": [closed_ring(r) for r in geo.footprints_lonlat[::every]]},
        "points": {"frame": tracks.frame.tolist(), "track": tracks.track_id.tolist(), "lon": rounded(tracks.lon, 7),
                   "lat": rounded(tracks.lat, 7), "speed_mps": rounded(stats.speeds.speed_mps, 2)},
        "counts": {"per_frame": stats.counts.per_frame.tolist()},
        "density": _density_layer(stats.density),
        "flow": flow_arrows(stats.density),
        **_lines_and_zones(stats, (poses.origin_lat, poses.origin_lon)),
        "speed_hist": {"edges": rounded(edges, 3), "counts": hist.counts.tolist()},
    }
