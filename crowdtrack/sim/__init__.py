"""The synthetic drone-crowd renderer (``crowdtrack sim``) and the models that turn real trajectories into
detections (``crowdtrack detsim``) or tracker-like predictions (``crowdtrack perturb``).
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "SimConfig": "crowdtrack.sim.config",
    "load_preset": "crowdtrack.sim.config",
    "simulate_clip": "crowdtrack.sim.clip",
    "ground_truth": "crowdtrack.sim.clip",
    "DetectionNoise": "crowdtrack.sim.detections",
    "CrowdingModel": "crowdtrack.sim.crowding",
    "PeakyModel": "crowdtrack.sim.peaky",
    "noise_preset": "crowdtrack.sim.detections",
    "simulate_detections": "crowdtrack.sim.detections",
    "PerturbConfig": "crowdtrack.sim.perturb",
    "perturb_tracks": "crowdtrack.sim.perturb",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
