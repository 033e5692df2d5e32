"""The paper's evaluation as pure functions: HOTA, T-mAP and T-AP, CLEAR (MOTA, ID switches), identity
(IDF1), DroneCrowd's localisation L-AP, and the combination over sequences (Tr-MAE, Tr-nMAE); beside
them the count errors (people in view per frame, and the unique count's error split into causes).
No file is read here: :mod:`crowdtrack.jobs.evaluate` reads the folders.
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "evaluate_sequence": "crowdtrack.metrics.evaluate",
    "combine": "crowdtrack.metrics.evaluate",
    "EvalConfig": "crowdtrack.metrics.evaluate",
    "Results": "crowdtrack.metrics.evaluate",
    "SequenceResult": "crowdtrack.metrics.evaluate",
    "compute_hota": "crowdtrack.metrics.hota",
    "HOTAResult": "crowdtrack.metrics.hota",
    "compute_clear": "crowdtrack.metrics.clear",
    "ClearResult": "crowdtrack.metrics.clear",
    "compute_identity": "crowdtrack.metrics.identity",
    "IdentityResult": "crowdtrack.metrics.identity",
    "track_ap_sequence": "crowdtrack.metrics.tmap",
    "pooled_track_ap": "crowdtrack.metrics.tmap",
    "TrackAPResult": "crowdtrack.metrics.tmap",
    "localisation_ap": "crowdtrack.metrics.localisation",
    "frame_counts": "crowdtrack.metrics.counting",
    "FrameCounts": "crowdtrack.metrics.counting",
    "explain_counts": "crowdtrack.metrics.counting",
    "CountBreakdown": "crowdtrack.metrics.counting",
    "LocalisationResult": "crowdtrack.metrics.localisation",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
