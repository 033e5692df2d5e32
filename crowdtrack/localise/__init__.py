"""The localiser: the paper's DOT and the CPU-sized DOT-lite (points with confidences and a 16-channel
feature map per frame), their post-processing, loss and training. Weights are read by
:mod:`crowdtrack.io.weights`.
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "Localiser": "crowdtrack.localise.infer",
    "DotLite": "crowdtrack.localise.dot_lite",
    "DotLiteConfig": "crowdtrack.localise.dot_lite",
    "DotModel": "crowdtrack.localise.dot",
    "TrainConfig": "crowdtrack.localise.train",
    "LabelledFrames": "crowdtrack.localise.train",
    "train": "crowdtrack.localise.train",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
