"""Online point tracking: the batched Kalman filter, gated assignment, the tracker and its presets, camera
motion compensation, the crop classifier and the correlation filters.
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "Tracker": "crowdtrack.track.tracker",
    "TrackerConfig": "crowdtrack.track.config",
    "preset": "crowdtrack.track.config",
    "PRESETS": "crowdtrack.track.config",
    "parse_settings": "crowdtrack.track.config",
    "with_overrides": "crowdtrack.track.config",
    "KalmanParams": "crowdtrack.track.kalman",
    "DcfConfig": "crowdtrack.track.dcf",
    "CameraMotionEstimator": "crowdtrack.track.cmc",
    "CmcConfig": "crowdtrack.track.cmc",
    "CameraMotion": "crowdtrack.track.cmc",
    "CropClassifier": "crowdtrack.track.classify",
    "object_radius": "crowdtrack.track.classify",
    "track_sequence": "crowdtrack.track.sequence",
    "tracks_table": "crowdtrack.track.sequence",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
