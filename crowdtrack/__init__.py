"""crowdtrack: track and count people in drone video.

The few entry points a user needs, one attribute away (each imports its module the first time it
is used, so ``import crowdtrack`` stays cheap)::

    import crowdtrack as ct

    run = ct.track_video("flight.mp4", out="run", telemetry="flight.SRT")  # what `crowdtrack track` does
    print(run.unique_count, "people")
    results = ct.evaluate("gt/", "predictions/")                            # the paper's metrics

Whole jobs: :func:`track_video`, :func:`track_detections`, :func:`evaluate`,
:func:`evaluate_localisation`, :func:`georeference`, :func:`simulate`, :func:`demo`. Building
blocks: :class:`Tracker` with :class:`TrackerConfig` (and :func:`preset`), stepped with a
:class:`FrameContext` per frame; :class:`Localiser` (:func:`load_localiser`);
:class:`CameraMotionEstimator`; MOT files (:func:`read_mot`, :func:`write_mot`, :class:`MotTable`);
frame sources (:func:`open_source`); the errors (:class:`CrowdtrackError`, :class:`InputError`,
:class:`ConfigError`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crowdtrack._lazy import exports

__version__ = "0.2.0"

_PUBLIC = {
    "track_video": "crowdtrack.jobs.track_video", "Run": "crowdtrack.jobs.track_video",
    "track_detections": "crowdtrack.jobs.track_detections",
    "evaluate": "crowdtrack.jobs.evaluate", "evaluate_localisation": "crowdtrack.jobs.evaluate",
    "Results": "crowdtrack.metrics.evaluate", "EvalConfig": "crowdtrack.metrics.evaluate",
    "georeference": "crowdtrack.jobs.georeference", "GeoOptions": "crowdtrack.jobs.georeference",
    "simulate": "crowdtrack.jobs.simulate", "demo": "crowdtrack.jobs.demo",
    "Tracker": "crowdtrack.track.tracker", "TrackerConfig": "crowdtrack.track.config",
    "preset": "crowdtrack.track.config", "FrameContext": "crowdtrack.types", "TrackedPoints": "crowdtrack.types",
    "MotTable": "crowdtrack.types", "CameraMotionEstimator": "crowdtrack.track.cmc",
    "Localiser": "crowdtrack.localise.infer", "load_localiser": "crowdtrack.io.weights",
    "load_classifier": "crowdtrack.io.weights", "read_mot": "crowdtrack.io.mot", "write_mot": "crowdtrack.io.mot",
    "open_source": "crowdtrack.io.source",
    "CrowdtrackError": "crowdtrack.errors", "InputError": "crowdtrack.errors", "ConfigError": "crowdtrack.errors",
}
__all__ = ["CameraMotionEstimator", "ConfigError", "CrowdtrackError", "EvalConfig", "FrameContext", "GeoOptions",
           "InputError", "Localiser", "MotTable", "Results", "Run", "TrackedPoints", "Tracker", "TrackerConfig",
           "demo", "evaluate", "evaluate_localisation", "georeference", "load_classifier", "load_localiser",
           "open_source", "preset", "read_mot", "simulate", "track_detections", "track_video", "write_mot"]
__getattr__, __dir__ = exports(__name__, _PUBLIC)

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from crowdtrack.errors import ConfigError, CrowdtrackError, InputError
    from crowdtrack.io.mot import read_mot, write_mot
    from crowdtrack.io.source import open_source
    from crowdtrack.io.weights import load_classifier, load_localiser
    from crowdtrack.jobs.demo import demo
    from crowdtrack.jobs.evaluate import evaluate, evaluate_localisation
    from crowdtrack.jobs.georeference import GeoOptions, georeference
    from crowdtrack.jobs.simulate import simulate
    from crowdtrack.jobs.track_detections import track_detections
    from crowdtrack.jobs.track_video import Run, track_video
    from crowdtrack.localise.infer import Localiser
    from crowdtrack.metrics.evaluate import EvalConfig, Results
    from crowdtrack.track.cmc import CameraMotionEstimator
    from crowdtrack.track.config import TrackerConfig, preset
    from crowdtrack.track.tracker import Tracker
    from crowdtrack.types import FrameContext, MotTable, TrackedPoints
