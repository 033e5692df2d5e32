"""Whole jobs, each a function that checks its inputs and outputs, then does the work: what the
``crowdtrack`` commands run.
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "track_video": "crowdtrack.jobs.track_video",
    "Run": "crowdtrack.jobs.track_video",
    "LiveRequest": "crowdtrack.jobs.live",
    "track_detections": "crowdtrack.jobs.track_detections",
    "evaluate": "crowdtrack.jobs.evaluate",
    "evaluate_localisation": "crowdtrack.jobs.evaluate",
    "georeference": "crowdtrack.jobs.georeference",
    "GeoOptions": "crowdtrack.jobs.georeference",
    "ablation": "crowdtrack.jobs.ablation",
    "plan_batch": "crowdtrack.jobs.batch",
    "run_batch": "crowdtrack.jobs.batch",
    "localise_video": "crowdtrack.jobs.localise_video",
    "train_localiser": "crowdtrack.jobs.train",
    "train_crop_classifier": "crowdtrack.jobs.train",
    "simulate": "crowdtrack.jobs.simulate",
    "demo": "crowdtrack.jobs.demo",
    "perturb_folder": "crowdtrack.jobs.derive",
    "detsim_folder": "crowdtrack.jobs.derive",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
