"""Everything that reads or writes files: MOT files and sequence folders, videos, frame folders and
streams, telemetry, camera files, lines and zones, weights, training data, and the outputs of a run.
"""

from crowdtrack._lazy import exports

_PUBLIC = {
    "read_mot": "crowdtrack.io.mot",
    "write_mot": "crowdtrack.io.mot",
    "open_source": "crowdtrack.io.source",
    "FrameSource": "crowdtrack.io.source",
    "read_seqinfo": "crowdtrack.io.sequences",
    "read_gt_sequence": "crowdtrack.io.sequences",
    "read_camera": "crowdtrack.io.camera_file",
    "read_lines_and_zones": "crowdtrack.io.zones",
    "load_localiser": "crowdtrack.io.weights",
    "load_classifier": "crowdtrack.io.weights",
    "read_labelled_frames": "crowdtrack.io.training_data",
    "TrackFileWriter": "crowdtrack.io.track_file",
    "VideoWriter": "crowdtrack.io.video",
}
__all__ = sorted(_PUBLIC)
__getattr__, __dir__ = exports(__name__, _PUBLIC)
