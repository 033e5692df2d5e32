"""Offline (whole-sequence) trackers: the GOG baseline.
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "gog_tracks": "crowdtrack.offline.gog",
    "GOGConfig": "crowdtrack.offline.gog",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
