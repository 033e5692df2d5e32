"""Every ground analytic of a geo-referenced run in one call: counts, speeds, density, lines, zones.

The pieces live in :mod:`~crowdtrack.geo.analytics` (counts, speeds), :mod:`~crowdtrack.geo.density`
(density and flow) and :mod:`~crowdtrack.geo.lines` (counting lines and zones); this module runs
them in the order they depend on each other (the speeds feed the density grid's flow) and keeps
the results together, for the files, the summary and the report page.
"""

from __future__ import annotations

from dataclasses import dataclass

from crowdtrack.geo.analytics import PeopleCounts, SpeedHistogram, Speeds, count_people, ground_speeds, speed_histogram
from crowdtrack.geo.density import DensityConfig, DensityGrid, density_grid
from crowdtrack.geo.georef import Georeferenced
from crowdtrack.geo.lines import CountingLine, LineConfig, LineCount, Zone, ZoneStats, count_lines, zone_stats


@dataclass(frozen=True, slots=True, eq=False)
class Analytics:
    """Everything computed on the ground, for the files and the page."""

    counts: PeopleCounts
    speeds: Speeds
    histogram: SpeedHistogram
    density: DensityGrid
    lines: tuple[LineCount, ...]
    zones: tuple[ZoneStats, ...]


def analyse(geo: Georeferenced, lines: tuple[CountingLine, ...] = (), zones: tuple[Zone, ...] = (), *,
            cell_m: float = 2.0, bin_s: float = 10.0, min_frames: int = 3) -> Analytics:
    """Counts, speeds, density and flow of ``geo``'s tracks, and the crossings of ``lines`` and the
    occupancy of ``zones``.

    Args:
        cell_m: side of the density grid's cells, m.
        bin_s: time bins of the counting lines, s.
        min_frames: points a track must stay on a line's new side for a crossing to count.
    """
    speeds = ground_speeds(geo.tracks)
    line_config = LineConfig(min_frames=min_frames, bin_s=bin_s)
    return Analytics(count_people(geo.tracks), speeds, speed_histogram(speeds),
                     density_grid(geo.tracks, geo.poses, speeds, DensityConfig(cell_m=cell_m)),
                     count_lines(geo.tracks, geo.poses, lines, line_config) if lines else (),
                     zone_stats(geo.tracks, geo.poses, zones) if zones else ())
