"""Geometry: the camera model, pixels to ground and back, WGS84, and the crowd analytics on the ground
(counts, speeds, density, counting lines and zones).
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "Intrinsics": "crowdtrack.geo.camera",
    "Pose": "crowdtrack.geo.camera",
    "project": "crowdtrack.geo.camera",
    "pixel_to_ground": "crowdtrack.geo.camera",
    "FramePoses": "crowdtrack.geo.georef",
    "GroundTracks": "crowdtrack.geo.georef",
    "Georeferenced": "crowdtrack.geo.georef",
    "ground_tracks": "crowdtrack.geo.georef",
    "poses_from_telemetry": "crowdtrack.geo.georef",
    "lon_lat": "crowdtrack.geo.georef",
    "enu": "crowdtrack.geo.georef",
    "Analytics": "crowdtrack.geo.analysis",
    "analyse": "crowdtrack.geo.analysis",
    "CountingLine": "crowdtrack.geo.lines",
    "Zone": "crowdtrack.geo.lines",
    "DensityGrid": "crowdtrack.geo.density",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
