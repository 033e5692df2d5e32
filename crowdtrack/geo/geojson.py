"""GeoJSON features of the ground analytics: density cells, counting lines and zones.

The numbers come from :mod:`crowdtrack.geo.analytics`, :mod:`~crowdtrack.geo.density` and
:mod:`~crowdtrack.geo.lines`; this module only turns them into WGS84 ``[lon, lat]`` geometry
(7 decimals, about 1 cm; RFC 7946's closed, counter-clockwise rings) and plain JSON values (NaN
and infinities as ``null``, which JSON lacks). Writing them is :mod:`crowdtrack.geo.export`'s job.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from crowdtrack.geo.camera import counter_clockwise
from crowdtrack.geo.georef import lon_lat

if TYPE_CHECKING:
    from crowdtrack.geo.density import DensityGrid
    from crowdtrack.geo.lines import LineCount, ZoneStats


def finite(value: float) -> float | None:
    """``value`` as a float, or None where it is NaN or infinite."""
    return float(value) if np.isfinite(value) else None


def rounded(values: np.ndarray, digits: int) -> list:
    """Rounded values as a list, NaN and infinities as None."""
    r = np.round(np.asarray(values, dtype=float), digits)
    return np.where(np.isfinite(r), r, None).tolist()


def closed_ring(ring: np.ndarray) -> list:
    """A ring as RFC 7946 wants it: counter-clockwise, the first position repeated at the end."""
    ring = counter_clockwise(np.asarray(ring))
    return np.round(np.vstack([ring, ring[:1]]), 7).tolist()


def density_features(grid: DensityGrid) -> list[dict]:
    """One Polygon per observed density cell with its persons/m2, observed seconds and mean flow."""
    observed = np.isfinite(grid.density)
    values = [grid.density[observed], grid.observed_s[observed], grid.flow_east_mps[observed],
              grid.flow_north_mps[observed], grid.count[observed]]
    return [{"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [np.round(ring, 7).tolist()]},
             "properties": {"persons_per_m2": round(float(d), 4), "observed_s": round(float(s), 2),
                            "flow_east_mps": finite(e), "flow_north_mps": finite(n), "points": int(c)}}
            for ring, d, s, e, n, c in zip(grid.rings(observed), *values, strict=True)]


def line_zone_features(lines: tuple[LineCount, ...], zones: tuple[ZoneStats, ...], origin_lat: float,
                       origin_lon: float) -> list[dict]:
    """Counting lines (LineStrings with in/out/net per bin) and zones (Polygons with visitors, dwell)."""
    features = []
    for line in lines:
        ends = np.round(lon_lat(np.stack([line.a_m, line.b_m]), origin_lat, origin_lon), 7)
        features.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": ends.tolist()},
                         "properties": {"kind": "counting_line", "name": line.name, "in": line.in_total,
                                        "out": line.out_total, "net": line.net, "bin_s": line.bin_s,
                                        "bin_in": line.bin_in.tolist(), "bin_out": line.bin_out.tolist(),
                                        "observed_fraction": round(line.observed_fraction, 4),
                                        "in_side": "left of the first point -> second point"}})
    for zone in zones:
        ring = closed_ring(lon_lat(zone.polygon_m, origin_lat, origin_lon))
        features.append({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [ring]},
                         "properties": {"kind": "zone", "name": zone.name, "unique_visitors": zone.unique_visitors,
                                        "mean_dwell_s": finite(zone.mean_dwell_s),
                                        "peak_occupancy": int(zone.occupancy.max(initial=0)),
                                        "peak_persons_per_m2": round(float(zone.density.max(initial=0.0)), 4),
                                        "area_m2": round(zone.area_m2, 2),
                                        "observed_fraction": round(zone.observed_fraction, 4)}})
    return features
