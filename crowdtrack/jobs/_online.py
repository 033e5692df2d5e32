"""The online system, video to trajectories: decode, localise, compensate camera motion, track.

``run(source, out_dir, settings, localiser)`` takes frames from a ``FrameSource`` (video file, frame folder
or live stream) and, per frame: the localiser gives points and its 16-channel feature map (on
the frame shrunk by ``Settings.input_scale``); CMC estimates the camera's motion from the image
(corners away from the detections); the tracker steps with the altitude-aware gate, the crop
classifier and the correlation filters on those features, each switchable (``Settings``).
Decoding, the localiser and the rest run side by side, in threads joined by bounded queues
(:mod:`crowdtrack.jobs._pipeline`), each taking the frames in order, so the results are those of
one step after the other. It writes as it goes:

* ``tracks.txt``: MOT rows of the confirmed tracks (20 x 20 boxes; visibility 1 matched, 0 shown
  coasting), each frame ``Settings.lag_s`` late and settled by the frames since
  (:mod:`crowdtrack.track.lag`: tracks written back from their first detection, coasting gaps
  corrected; 0 s: the strict online output), flushed every frame, so an interrupted run keeps every
  frame it finished;
* ``summary.json``: unique count, count per frame, settings, frames per second and milliseconds
  per frame of each stage, dropped frames of a live source; written (whole, by a rename) before
  the first frame, then at least once a second and at the end, its ``frames`` the last frame
  complete in ``tracks.txt`` when it was written;
* ``checkpoint.npz``: with each summary, the state the run can continue from (the tracker's
  arrays, the correlation filters, the camera motion estimator's previous frame and corners, the
  counts, and how many bytes of ``tracks.txt`` belong to the frames done), see
  :mod:`crowdtrack.track.snapshot`; ``run(..., resume=...)`` continues from it and gives the same
  ``tracks.txt``, byte for byte, as a run that was never interrupted; removed once the run is
  finished;
* with ``video``: ``tracks.mp4``, the frames with each confirmed person's point and trail as the
  tracker showed them at that frame (the live view, not waiting for the lag).

A ``stop`` callback (a SIGINT handler's flag) is asked after every frame: when it says so, the run
writes its checkpoint and summary at that frame boundary and returns unfinished.

Memory stays flat over a long video: only the tracker's state, the previous frame's features, the
trails of the last ``TRAIL_FRAMES`` frames and one count per frame are kept (``benchmarks/long_run.py``:
+12 MB over 18,000 frames after warm-up).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import cast

import numpy as np
import torch

from crowdtrack.errors import InputError, check_range
from crowdtrack.io.checkpoint import write_checkpoint
from crowdtrack.io.outputs import write_json
from crowdtrack.io.source import FrameSource
from crowdtrack.io.track_file import TrackFileWriter
from crowdtrack.jobs._pipeline import Chain, Latency, Stage
from crowdtrack.localise.infer import Localiser
from crowdtrack.localise.scale import ScaledLocaliser
from crowdtrack.track.classify import CropClassifier
from crowdtrack.track.cmc import CameraMotionEstimator, CmcConfig
from crowdtrack.track.config import TrackerConfig, preset
from crowdtrack.track.lag import DEFAULT_LAG_S, LaggedOutput, lag_frames
from crowdtrack.track.snapshot import SnapshotError, capture, rederived, restore
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, TrackedPoints
from crowdtrack.viz.annotate import TRAIL_FRAMES, annotate


@dataclass(frozen=True, slots=True)
class Settings:
    """What the online system runs.

    Attributes:
        tracker: the tracker's configuration (``classify`` and ``ddcf`` switch CLS and DDCF).
        cmc: estimate and compensate the camera's motion.
        cmc_config: its settings.
        altitude_m: altitude of every frame when there is no telemetry (None: unknown, the gate
            stays at its base).
        video: also write the annotated video.
        lag_s: write each frame this many seconds late, settled by what came after
            (:class:`crowdtrack.track.lag.LaggedOutput`); 0: strictly online.
        checkpoint_s: write the summary and the checkpoint at least this often, s.
        input_scale: the localiser sees each frame shrunk by this (where people are large enough:
            :mod:`crowdtrack.localise.scale`); points and tracks stay in the frame's pixels.
        precision: the arithmetic the localiser given to :func:`run` computes in (fp32, or bf16 where
            the CPU has it: :mod:`crowdtrack.localise.precision`), as reported.
    """

    tracker: TrackerConfig = field(default_factory=lambda: preset("crowdtrack").with_modules(cls=True, ddcf=True))
    cmc: bool = True
    cmc_config: CmcConfig = field(default_factory=CmcConfig)
    altitude_m: float | None = None
    video: bool = False
    lag_s: float = DEFAULT_LAG_S
    checkpoint_s: float = 1.0
    input_scale: float = 1.0
    precision: str = "fp32"

    def __post_init__(self) -> None:
        if self.altitude_m is not None:
            check_range(self.altitude_m, "altitude", 0.0, MAX_ALTITUDE_M, low_open=True)
        check_range(self.checkpoint_s, "checkpoint_s", 0.0, 3600.0, low_open=True)
        check_range(self.input_scale, "input_scale", 0.0, 1.0, low_open=True)
        lag_frames(self.lag_s, 1.0)  # refuses a bad lag

    def to_dict(self) -> dict[str, object]:
        """The settings as JSON values (``summary.json``'s, and what a resumed run must match)."""
        return {"tracker": asdict(self.tracker), "cmc": self.cmc, "cmc_config": asdict(self.cmc_config),
                "altitude_m": self.altitude_m, "video": self.video, "lag_s": self.lag_s,
                "input_scale": self.input_scale, "precision": self.precision}


#: The highest altitude taken, m (telemetry's own bound: no drone flies higher above the crowd).
MAX_ALTITUDE_M = 2000.0

STAGES = ("decode", "localise", "cmc", "track", "write")

#: The run's checkpoint in its folder.
CHECKPOINT = "checkpoint.npz"
#: Version of the checkpoint's layout (a checkpoint of another is not resumed).
CHECKPOINT_VERSION = 2
#: Tracker state a checkpoint leaves out because a resumed run computes it again, exactly: the
#: localiser's feature map of the checkpoint's frame, which the correlation filters compare the next
#: frame with (16 channels at half resolution, 33 MB at 1080p: writing it every second cost 7 % of the
#: run; the resumed run decodes that frame and localises it once more instead).
REDERIVED = ("_previous_features",)


@dataclass(frozen=True, slots=True)
class OnlineProgress:
    """Where a run stands after a frame (what the progress line shows).

    Attributes:
        frame: the frame just tracked.
        fps: frames tracked per second so far, end to end.
        latency_ms: from that frame's decoding to its tracks shown, ms.
        dropped: frames a live source skipped so far.
        queued: frames waiting in front of the localiser and of the tracker.
    """

    frame: int
    fps: float
    latency_ms: float
    dropped: int
    queued: tuple[int, ...]


#: ``on_frame(index, shown, settled, rgb)`` of :func:`run`: a frame's number, what the tracker shows in it now,
#: the frames it settled (``Settings.lag_s`` back), and the frame itself.
FrameObserver = Callable[[int, TrackedPoints, list[TrackedPoints], np.ndarray], None]


def altitude_at(altitudes: np.ndarray | None, index: int, default: float | None = None) -> float | None:
    """Frame ``index``'s altitude from per-frame telemetry (index 0 for frame 1; frames beyond it keep
    the last value), or ``default`` without telemetry."""
    if altitudes is None:
        return default
    return float(altitudes[min(index, len(altitudes)) - 1])


class _Online:
    """One run's state: the tracker, CMC, the stage clocks, the counts and the annotated video."""

    def __init__(self, source: FrameSource, out_dir: Path, settings: Settings, localiser: Localiser,
                 classifier: CropClassifier | None, altitudes: np.ndarray | None,
                 about: dict[str, object] | None = None) -> None:
        self.source, self.out_dir, self.settings = source, out_dir, settings
        self.localiser, self.classifier, self.altitudes = localiser, classifier, altitudes
        self.scaled = ScaledLocaliser(localiser, settings.input_scale)
        self.about = dict(about or {})
        self.tracker = Tracker(settings.tracker, classifier=classifier)
        self.lag = lag_frames(settings.lag_s, source.fps or 25.0)
        self.lagged = LaggedOutput(self.tracker, self.lag)
        self.stepped = 0  # frames the tracker has seen (the written ones are up to ``lag`` behind)
        self.cmc = CameraMotionEstimator(settings.cmc_config) if settings.cmc else None
        self.seconds = dict.fromkeys(STAGES, 0.0)  # of the runs this one resumes; the chain's clock adds this run's
        self.chain: Chain | None = None
        self.processed = 0  # frames localised and tracked (a live source's skipped frames are not)
        self.latency = {"shown": Latency(), "written": Latency()}
        self.captured: deque[float] = deque()  # when each frame still waiting for the lag was decoded
        self.depth_sum = [0, 0]  # summed queue depths in front of the localiser and the tracker
        self.tracking_s: list[float] = []  # when this run tracked its first and its last frame
        # the localiser: for a file, two workers on their own frames when there are two cores or more,
        # each with half of PyTorch's threads (two one-thread localisers outrun one two-thread localiser
        # by about a sixth, but each frame takes twice as long); for a live source, one worker with
        # every thread, so that what is shown is as close to now as the localiser allows
        self.localise_workers = 2 if torch.get_num_threads() >= 2 and not source.live else 1
        self.threads_per_worker = max(1, torch.get_num_threads() // self.localise_workers)
        self.counts: list[int] = []
        self.cmc_failures = 0
        self.writer: object | None = None
        self.trails: deque[TrackedPoints] = deque(maxlen=TRAIL_FRAMES)
        self.started = time.perf_counter()
        self.earlier_wall = 0.0  # seconds of the runs this one resumes
        self.resumed_at: list[int] = []
        self.finished = False
        self.interrupted = False
        self.tracks_bytes = 0  # bytes of tracks.txt that hold the frames done
        self.checkpoints = {"count": 0, "seconds": 0.0, "last_bytes": 0}  # what checkpointing costs
        self.frame_size: list[int] | None = None  # [width, height], for geo-referencing the tracks later
        self.processed_before = 0  # frames of the runs this one resumes
        self.seconds_before = dict(self.seconds)

    @property
    def frames_done(self) -> int:
        """Frames the tracker has stepped (where a resumed run goes on from)."""
        return self.stepped

    @property
    def frames_written(self) -> int:
        """Frames complete in ``tracks.txt``."""
        return len(self.counts)

    def localise(self, item: _InFlight) -> _InFlight:
        """The localiser's stage: the frame's people and feature map (in the localiser's thread)."""
        item.found, item.features = self.scaled(np.ascontiguousarray(item.rgb[..., ::-1]))
        return item

    def frame(self, item: _InFlight) -> tuple[TrackedPoints, list[TrackedPoints]]:
        """Compensate and track one localised frame; returns what is shown in it now and the frames
        settled by it (``lag`` frames back)."""
        index, rgb, found = item.index, item.rgb, item.found
        self.frame_size = self.frame_size or [int(rgb.shape[1]), int(rgb.shape[0])]
        if [rgb.shape[1], rgb.shape[0]] != self.frame_size:
            raise InputError(self.source.name, f"frame {index} is {rgb.shape[1]} x {rgb.shape[0]} px, the frames "
                                               f"before it {self.frame_size[0]} x {self.frame_size[1]}")
        t1 = time.perf_counter()
        warp = None
        if self.cmc is not None:
            motion = self.cmc.update(rgb, exclude=found[:, :2])
            warp = motion.warp if motion.ok else None
            self.cmc_failures += self.processed > 0 and not motion.ok
        t2 = time.perf_counter()
        altitude = altitude_at(self.altitudes, index, self.settings.altitude_m)
        shown, settled = self.lagged.step(FrameContext.from_localiser(index, rgb, found, item.features, altitude,
                                                                      warp))
        t3 = time.perf_counter()
        self.seconds["cmc"] += t2 - t1
        self.seconds["track"] += t3 - t2
        self.stepped = index
        self.processed += 1
        self.counts.extend(len(s) for s in settled)
        self.latency["shown"].add(t3 - item.decoded)
        self.tracking_s = [self.tracking_s[0] if self.tracking_s else t3, t3]
        self.captured.append(item.decoded)
        for _ in settled:
            self.latency["written"].add(t3 - self.captured.popleft())
        return shown, settled

    def stage_seconds(self) -> dict[str, float]:
        """Working seconds of each stage, this run's and those of the runs it resumes."""
        busy = self.chain.clock.busy_s if self.chain is not None else {}
        return {k: self.seconds[k] + busy.get(k, 0.0) for k in STAGES}

    def pipeline(self) -> dict[str, object]:
        """How the stages shared the work: per-frame working ms, queue depths, latency."""
        frames = max(self.processed - self.processed_before, 1)
        busy = self.chain.clock.busy_s if self.chain is not None else {}
        span = self.tracking_s[1] - self.tracking_s[0] if self.tracking_s else 0.0
        return {"fps_while_tracking": (frames - 1) / span if span > 0 else None,
                "stage_ms": {k: 1e3 * busy.get(k, 0.0) / frames for k in ("decode", "localise")}
                | {k: 1e3 * (self.seconds[k] - self.seconds_before[k]) / frames for k in ("cmc", "track", "write")},
                "queue_depth": {"localise": self.depth_sum[0] / frames, "track": self.depth_sum[1] / frames},
                "latency_ms": {k: v.to_dict() for k, v in self.latency.items()},
                "input_scale": self.settings.input_scale,
                "localise_workers": self.localise_workers, "threads_per_worker": self.threads_per_worker}

    def draw(self, rgb: np.ndarray, shown: TrackedPoints) -> None:
        """Append the frame, annotated, to ``tracks.mp4``."""
        h, w = rgb.shape[0] // 2 * 2, rgb.shape[1] // 2 * 2  # H.264 wants even sizes
        if self.writer is None:
            from crowdtrack.io.video import VideoWriter

            self.writer = VideoWriter(self.out_dir / "tracks.mp4", w, h, self.source.fps)
        self.trails.append(shown)
        self.writer.write(annotate(rgb[:h, :w], self.trails))  # type: ignore[attr-defined]

    def summary(self) -> dict[str, object]:
        frames = self.frames_written
        wall = time.perf_counter() - self.started + self.earlier_wall
        report = self.source.report
        return {
            "source": self.source.name, "frames": frames, "finished": self.finished,
            "interrupted": self.interrupted, "resumed_at": self.resumed_at, "source_fps": self.source.fps,
            "frame_size": self.frame_size,
            "unique_count": int(self.tracker.next_id - 1), "count_per_frame": self.counts,
            "lag_frames": self.lag, "frames_tracked": self.stepped, "frames_processed": self.processed,
            "fps": self.processed / wall if wall > 0 else 0.0,
            "ms_per_frame": {k: 1e3 * v / max(self.processed, 1) for k, v in self.stage_seconds().items()},
            "pipeline": self.pipeline(),
            "dropped_frames": self.source.dropped, "skip_stride": self.source.stride,
            "source_behind_s": {"now": self.source.behind_s[0], "max": self.source.behind_s[1]} if self.source.live
            else None, "cmc_failures": self.cmc_failures,
            "decoding": report.to_dict() if report is not None else None, "checkpoints": dict(self.checkpoints),
            "settings": {**self.settings.to_dict(), "telemetry": self.altitudes is not None,
                         "classifier": self.classifier.source if self.classifier is not None else None},
            **self.about,
        }

    def checkpoint(self) -> None:
        """Write ``checkpoint.npz`` and then ``summary.json`` for the frames done (each whole, by a rename;
        a run killed between the two resumes from the checkpoint, which is the newer)."""
        t0 = time.perf_counter()
        manifest, arrays = capture(self.tracker, REDERIVED)
        state: dict[str, object] = {"version": CHECKPOINT_VERSION, "frame": self.frames_done,
                                    "tracks_bytes": self.tracks_bytes, "tracker": manifest,
                                    "cmc_failures": self.cmc_failures, "seconds": self.stage_seconds(),
                                    "frame_size": self.frame_size, "resumed_at": self.resumed_at,
                                    "wall_s": time.perf_counter() - self.started + self.earlier_wall,
                                    "settings": self.summary()["settings"], "about": self.about}
        named = {f"tracker:{k}": v for k, v in arrays.items()}
        if self.cmc is not None:
            cmc_manifest, cmc_arrays = capture(self.cmc)
            state["cmc"] = cmc_manifest
            named.update({f"cmc:{k}": v for k, v in cmc_arrays.items()})
        named.update({f"lag:{k}": v for k, v in self.lagged.state().items()})
        named["counts"] = np.asarray(self.counts, np.int64)
        size = write_checkpoint(self.out_dir / CHECKPOINT, state, named)
        self.checkpoints["count"] += 1
        self.checkpoints["seconds"] += time.perf_counter() - t0
        self.checkpoints["last_bytes"] = size
        write_json(self.out_dir / "summary.json", self.summary())

    def rederive(self, names: list[str], rgb: np.ndarray) -> None:
        """Compute the left-out state again from the checkpoint's own frame (see :data:`REDERIVED`)."""
        if names:
            _, features = self.scaled(np.ascontiguousarray(rgb[..., ::-1]))
            for name in names:
                setattr(self.tracker, name, features)

    def restore(self, state: dict, arrays: dict[str, np.ndarray]) -> None:
        """Take up a checkpoint's state (its settings already checked to be this run's)."""
        def part(prefix: str) -> dict[str, np.ndarray]:
            return {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}

        restore(self.tracker, state["tracker"], part("tracker:"))
        if self.cmc is not None:
            restore(self.cmc, state["cmc"], part("cmc:"))
        self.lagged.load_state(part("lag:"))
        self.counts = [int(c) for c in arrays["counts"]]
        self.stepped = self.processed = self.processed_before = int(state["frame"])
        self.cmc_failures = int(state["cmc_failures"])
        self.seconds = {k: float(state["seconds"].get(k, 0.0)) for k in STAGES}
        self.seconds_before = dict(self.seconds)
        self.frame_size = state["frame_size"]
        self.tracks_bytes = int(state["tracks_bytes"])
        self.earlier_wall = float(state["wall_s"])
        self.resumed_at = [*state["resumed_at"], self.frames_done]


def run(source: FrameSource, out_dir: Path, settings: Settings, localiser: Localiser,
        classifier: CropClassifier | None = None, altitudes: np.ndarray | None = None,
        progress: Callable[[OnlineProgress], None] | None = None, *,
        resume: tuple[dict, dict[str, np.ndarray]] | None = None, stop: Callable[[], bool] | None = None,
        about: dict[str, object] | None = None, on_frame: FrameObserver | None = None) -> dict[str, object]:
    """Track the people of ``source`` into ``out_dir``; return the summary (also in ``summary.json``).

    Args:
        altitudes: per-frame altitude (telemetry), index 0 for frame 1; frames beyond it keep the
            last value.
        progress: called after every frame with where the run stands (:class:`OnlineProgress`).
        resume: a checkpoint (:func:`crowdtrack.io.checkpoint.read_checkpoint`) of an earlier run of
            this source with these settings into ``out_dir``; ``source`` must start at the
            checkpoint's frame (``open_source(..., start=max(frame, 1))``), which is decoded again to
            recompute the state the checkpoint left out.
        stop: asked after every frame; True ends the run there (checkpointed, unfinished).
        about: more entries for the summary (what the caller knows of the source).
        on_frame: called after every frame with its number, what the tracker shows in it now, the
            frames settled by it and the RGB frame (the live monitor of ``--serve``); it must be quick,
            since the next frame waits for it.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in (CHECKPOINT, "summary.json"):  # what a run killed while writing them left half-written
        (out_dir / f"{name}.tmp").unlink(missing_ok=True)
    online = _Online(source, out_dir, settings, localiser, classifier, altitudes, about)
    if resume is not None:
        try:
            online.restore(*resume)
        except (KeyError, TypeError, ValueError, AttributeError, SnapshotError) as err:  # a damaged checkpoint
            raise InputError(out_dir / CHECKPOINT, f"does not hold this run's state ({type(err).__name__}: "
                                                   f"{' '.join(str(err).split())[:120]}); start the run again with "
                                                   "--overwrite") from None
        if source.first != max(online.frames_done, 1):
            raise ValueError(f"the source starts at frame {source.first}, the checkpoint is at {online.frames_done}")
    frames = iter(source)
    if resume is not None and online.frames_done > 0:
        item = next(frames, None)
        if item is None:
            raise InputError(source.name, f"has fewer frames than the {online.frames_done} the run had done")
        with torch_threads(online.threads_per_worker):  # as the frames after it will be localised
            online.rederive(rederived(resume[0]["tracker"]), item[1])
    online.checkpoint()
    try:
        with torch_threads(online.threads_per_worker):
            _loop(online, frames, progress, stop, on_frame)
    finally:  # an interrupted run still leaves a playable video and a summary of what it did
        if online.writer is not None:
            online.writer.close()  # type: ignore[attr-defined]
        if online.finished:
            write_json(out_dir / "summary.json", online.summary())
            (out_dir / CHECKPOINT).unlink(missing_ok=True)
    return online.summary()


class _InFlight:
    """A frame on its way through the stages."""

    __slots__ = ("decoded", "features", "found", "index", "rgb")

    def __init__(self, index: int, rgb: np.ndarray) -> None:
        self.index, self.rgb = index, rgb
        self.decoded = time.perf_counter()
        self.found: np.ndarray = np.zeros((0, 3))
        self.features: np.ndarray | None = None


#: Frames each queue between two stages holds (a live source: one, so that no frame waits behind another).
QUEUE_DEPTH, LIVE_QUEUE_DEPTH = 2, 1


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """PyTorch's intra-op threads set to ``threads`` for the block (each calling thread gets a team of them)."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _loop(online: _Online, frames: Iterator[tuple[int, np.ndarray]], progress: Callable[[OnlineProgress], None] | None,
          stop: Callable[[], bool] | None, on_frame: FrameObserver | None = None) -> None:
    settings, out_dir = online.settings, online.out_dir
    last_checkpoint = time.monotonic()
    decoded = (_InFlight(index, rgb) for index, rgb in frames)
    localise = cast(Callable[[object], object], online.localise)
    chain = online.chain = Chain(decoded, [Stage("localise", localise, workers=online.localise_workers)],
                                 depth=LIVE_QUEUE_DEPTH if online.source.live else QUEUE_DEPTH)
    started, first = time.perf_counter(), online.processed
    try:
        with TrackFileWriter(out_dir / "tracks.txt", keep_bytes=online.tracks_bytes) as tracks_file:
            for taken in chain:
                item = cast(_InFlight, taken)
                depths = chain.depths()
                online.depth_sum[0] += depths[0]
                online.depth_sum[1] += depths[1]
                shown, settled = online.frame(item)
                t1 = time.perf_counter()
                for points in settled:
                    online.tracks_bytes = tracks_file.write(points)
                if settings.video:
                    online.draw(item.rgb, shown)
                online.seconds["write"] += time.perf_counter() - t1
                if on_frame is not None:
                    on_frame(item.index, shown, settled, item.rgb)
                if stop is not None and stop():
                    online.interrupted = True
                    online.checkpoint()
                    return
                if time.monotonic() - last_checkpoint >= settings.checkpoint_s:
                    online.checkpoint()
                    last_checkpoint = time.monotonic()
                if progress is not None:
                    now = time.perf_counter()
                    progress(OnlineProgress(item.index, (online.processed - first) / (now - started),
                                            1e3 * (now - item.decoded), online.source.dropped, tuple(depths)))
            rest = online.lagged.flush()  # the source has ended: the frames still waiting are settled
            online.counts.extend(len(s) for s in rest)
            for points in rest:
                online.tracks_bytes = tracks_file.write(points)
    finally:
        chain.close()
    online.finished = True
