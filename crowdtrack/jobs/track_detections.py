"""``crowdtrack track-dets``: a folder of detection files in, one tracks file per sequence out.

Every detection file and altitude file is read (and so checked) before the first track file is
written, so that a bad file anywhere leaves nothing behind. The run's folder holds one run:
``track-dets.json`` (written first) records what was asked and which sequences are done; each
sequence is tracked into ``<seq>.txt.partial`` and renamed to ``<seq>.txt`` when it is complete,
so a ``<seq>.txt`` is always a whole sequence. An interrupted run (Ctrl-C, a kill) continues with
``resume``: the sequences done are kept, the one under way is tracked again from its start (the
tracker is deterministic, so the files are the same bytes as an uninterrupted run's).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdtrack.datasets import dronecrowd_altitude
from crowdtrack.errors import MAX_FRAMES, ConfigError, InputError
from crowdtrack.io.mot import read_mot, write_mot
from crowdtrack.io.outputs import check_not_an_input, check_output_folder, make_output_folder, write_json
from crowdtrack.io.telemetry import check_altitudes
from crowdtrack.io.track_file import TrackFileWriter
from crowdtrack.offline.gog import GOGConfig, gog_tracks
from crowdtrack.track.config import TrackerConfig
from crowdtrack.track.lag import LaggedOutput
from crowdtrack.track.sequence import iter_frames
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import MotTable

#: The run's record in its folder.
MANIFEST = "track-dets.json"
#: The highest altitude taken, m.
MAX_ALTITUDE_M = 2000.0


def sequence_altitude(name: str, spec: str | None, num_frames: int) -> np.ndarray | None:
    """Per-frame altitude of a sequence from ``--altitude``: none, ``dronecrowd``, metres, or a folder.

    A folder holds ``<seq>.txt`` with one altitude in metres per frame.
    """
    if spec is None:
        return None
    if spec == "dronecrowd":
        alt = dronecrowd_altitude(name)
        if alt is None:
            raise InputError(name, "not a DroneCrowd test sequence (like '011' or 'dronecrowd-011'), so its emulated "
                                   "altitude is unknown; give --altitude in metres or a folder of altitude files")
        return np.full(num_frames, alt)
    if _is_number(spec):
        return np.full(num_frames, _positive(float(spec), spec))
    path = _altitude_file(spec, name)
    values = read_altitude_column(path)
    if len(values) != num_frames:
        raise InputError(path, f"{len(values)} altitudes for {num_frames} frames")
    check_altitudes(path, values, first_line=1)
    return values


def read_altitude_column(path: Path) -> np.ndarray:
    """One number per line (``#`` starts a comment), as the altitude files of ``--altitude FOLDER`` hold.

    Raises:
        InputError: a file that is not UTF-8, or a line that is not one number (naming the line).
    """
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(path, "not UTF-8 text", line=raw[:err.start].count(b"\n") + 1) from None
    numbered = [(i, ln.split("#", 1)[0].strip()) for i, ln in enumerate(text.splitlines(), start=1)]
    numbered = [(i, ln) for i, ln in numbered if ln]
    try:
        return np.array([float(ln) for _, ln in numbered], dtype=np.float64)
    except ValueError:
        line, value = next((i, ln) for i, ln in numbered if not _is_number(ln))
        raise InputError(path, f"{value[:40]!r} is not a number: one altitude in metres per line", line=line) from None


def _altitude_file(folder: str, name: str) -> Path:
    path = Path(folder) / f"{name}.txt"
    if not path.is_file():
        raise InputError(path, "altitude file not found (expected one altitude in metres per frame)")
    return path


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _positive(value: float, spec: str) -> float:
    if not (np.isfinite(value) and 0 < value <= MAX_ALTITUDE_M):
        raise InputError("--altitude", f"must be a positive number of metres up to {MAX_ALTITUDE_M:g}, got {spec}")
    return value


@dataclass(frozen=True, slots=True, eq=False)
class _Sequence:
    """One sequence's inputs, read and checked."""

    name: str
    detections: MotTable
    num_frames: int
    altitude: np.ndarray | None
    frame_size: tuple[int, int] | None


def track_detections(det_dir: str | Path, out_dir: str | Path, config: TrackerConfig | GOGConfig, *,
                     altitude: str | None = None, num_frames: dict[str, int] | None = None,
                     frame_size: tuple[int, int] | dict[str, tuple[int, int]] | None = None,
                     progress: Callable[[str, int, int], None] | None = None, overwrite: bool = False,
                     resume: bool = False, lag: int | dict[str, int] = 0) -> list[Path]:
    """Track every ``<seq>.txt`` of a detection folder into ``out_dir/<seq>.txt``.

    Args:
        config: the online tracker's configuration, or GOG's for the offline baseline (which
            ignores the altitude and the frame size).
        num_frames: sequence lengths (default: each file's last frame).
        frame_size: (width, height) of the images, one for all sequences or per sequence. The
            online tracker needs it where it drops tracks that coast out of the image
            (``drop_outside``, as the crowdtrack preset does); it is refused rather than guessed.
        progress: called with (sequence, frame, frames) after every frame.
        overwrite: replace the earlier run in ``out_dir``.
        resume: continue the interrupted run in ``out_dir`` (the same inputs and settings).
        lag: frames each frame is written late, settled by hindsight (``crowdtrack.track.lag``),
            one for all sequences or per sequence; 0: the strict online output.

    Raises:
        InputError, ConfigError: for any bad file or setting, before anything is written.
    """
    det_dir, out_dir = Path(det_dir), Path(out_dir)
    folder = None if altitude is None or altitude == "dronecrowd" or _is_number(altitude) else altitude
    # Even with --overwrite (which empties --out) or --resume (which writes <seq>.txt there): the inputs must
    # survive the run.
    check_not_an_input(out_dir, "--out", {"--dets": det_dir, "--altitude": folder}, holds=True)
    if resume and overwrite:
        raise ConfigError("--resume", "continues the run in --out; --overwrite would replace it: give one of them")
    files = sorted(p for p in det_dir.glob("*.txt") if p.is_file()) if det_dir.is_dir() else []
    if not files:
        raise InputError(det_dir, "holds no detection file (<seq>.txt)")
    if altitude is not None:  # fail before any reading on an altitude that cannot be had for some sequence
        for path in files:
            if altitude == "dronecrowd" or _is_number(altitude):
                sequence_altitude(path.stem, altitude, 0)
            else:
                _altitude_file(altitude, path.stem)
    if not resume:
        check_output_folder(out_dir, "--out", fresh=True, overwrite=overwrite)
    sequences = [_read_sequence(path, config, altitude, num_frames, frame_size) for path in files]
    record = _record(config, sequences, altitude, lag)
    done = _resumed(out_dir, record) if resume else []
    make_output_folder(out_dir, clear=overwrite)
    write_json(out_dir / MANIFEST, {**record, "done": done, "finished": False})
    for seq in sequences:
        if seq.name in done:
            continue
        _track_one(seq, out_dir, config, progress, lag.get(seq.name, 0) if isinstance(lag, dict) else lag)
        done.append(seq.name)
        write_json(out_dir / MANIFEST, {**record, "done": done, "finished": False})
    write_json(out_dir / MANIFEST, {**record, "done": done, "finished": True})
    return [out_dir / f"{seq.name}.txt" for seq in sequences]


def _read_sequence(path: Path, config: TrackerConfig | GOGConfig, altitude: str | None,
                   num_frames: dict[str, int] | None, frame_size: tuple[int, int] | dict | None) -> _Sequence:
    name = path.stem
    given = (num_frames or {}).get(name)
    det = read_mot(path, what="detection", unique_ids=False, num_frames=given)
    n = given if given is not None else (int(det.frame.max()) if len(det) else 0)
    if n > MAX_FRAMES:
        what = f"a sequence length of {n}" if given is not None else f"frame {n}"
        raise InputError(path, f"{what} is beyond the {MAX_FRAMES:,} frames a sequence may have")
    size = frame_size.get(name) if isinstance(frame_size, dict) else frame_size
    if size is not None:
        _check_inside_frame(path, det, size)
    if size is None and isinstance(config, TrackerConfig) and _uses_frame_size(config):
        raise ConfigError("--frame-size", f"the image size of {name} is unknown, and this tracker drops tracks that "
                                          "leave the image: give --frame-size WIDTHxHEIGHT (or --gt with imWidth and "
                                          "imHeight in seqinfo.ini), or --set lifecycle.drop_outside=false")
    return _Sequence(name, det, n, sequence_altitude(name, altitude, n), size)


#: How far beyond the image a detection may lie, in image sizes. A detector finds people inside the frame,
#: so a point two frame widths or heights outside cannot come from images of that size (--frame-size, or
#: --gt's seqinfo.ini): it catches a size that is wrong altogether (10x10 for a 320x180 clip). Detections
#: at twice the size (a 4K original of Full HD video) still pass: the tracker is then told a wrong border,
#: which it survives, and no coordinate comes near what readers refuse.
OUTSIDE_MARGIN = 2.0


def _check_inside_frame(path: Path, det: MotTable, size: tuple[int, int]) -> None:
    """Refuse detections that lie far outside the ``size`` (width, height) image."""
    if not len(det):
        return
    width, height = size
    xy = det.xy
    outside = ((xy[:, 0] < -OUTSIDE_MARGIN * width) | (xy[:, 0] > (1 + OUTSIDE_MARGIN) * width)
               | (xy[:, 1] < -OUTSIDE_MARGIN * height) | (xy[:, 1] > (1 + OUTSIDE_MARGIN) * height))
    if outside.any():
        i = int(np.argmax(outside))
        raise InputError(path, f"{int(outside.sum())} detections lie far outside the {width}x{height} image (frame "
                               f"{int(det.frame[i])}: {xy[i, 0]:.0f}, {xy[i, 1]:.0f}); give the frame size of the "
                               "images they come from (--frame-size, or --gt's seqinfo.ini)")


def _uses_frame_size(config: object) -> bool:
    """Whether a tracker configuration drops tracks at the image border (``drop_outside``, wherever the
    configuration keeps it)."""
    if not dataclasses.is_dataclass(config):
        return False
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if (f.name == "drop_outside" and value is True) or _uses_frame_size(value):
            return True
    return False


def _record(config: TrackerConfig | GOGConfig, sequences: list[_Sequence], altitude: str | None,
            lag: int | dict[str, int]) -> dict:
    """What the run is, for ``track-dets.json``: a resumed run must be the same."""
    return {"method": "gog" if isinstance(config, GOGConfig) else "online",
            "config": _plain(dataclasses.asdict(config)), "altitude": altitude,
            "lag": {s.name: lag.get(s.name, 0) if isinstance(lag, dict) else lag for s in sequences},
            "sequences": {s.name: {"frames": s.num_frames, "detections": len(s.detections),
                                   "frame_size": list(s.frame_size) if s.frame_size else None} for s in sequences}}


def _plain(value: object) -> object:
    """Tuples as lists, as JSON gives them back."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _resumed(out_dir: Path, record: dict) -> list[str]:
    """The sequences an interrupted run in ``out_dir`` finished, after checking it was this run."""
    from crowdtrack.config import parse_json, read_text

    path = out_dir / MANIFEST
    if not path.is_file():
        raise InputError(out_dir, f"holds no track-dets run to resume (no {MANIFEST}); start it without --resume")
    earlier = parse_json(read_text(path, MANIFEST), path)
    if not isinstance(earlier, dict) or {k: earlier.get(k) for k in record} != record:
        raise InputError(path, "the run there was started with other detections or settings; resume it with the "
                               "options it was started with")
    done = earlier.get("done")
    if not (isinstance(done, list) and all(isinstance(n, str) for n in done) and set(done) <= set(record["sequences"])):
        raise InputError(path, "lists sequences it does not hold; start the run again with --overwrite")
    for partial in (*out_dir.glob("*.txt.partial"), out_dir / f"{MANIFEST}.tmp"):
        partial.unlink(missing_ok=True)
    return [name for name in done if (out_dir / f"{name}.txt").is_file()]


def _track_one(seq: _Sequence, out_dir: Path, config: TrackerConfig | GOGConfig,
               progress: Callable[[str, int, int], None] | None, lag: int) -> None:
    """Track one sequence into ``<seq>.txt.partial``, then rename it to ``<seq>.txt``."""
    partial, target = out_dir / f"{seq.name}.txt.partial", out_dir / f"{seq.name}.txt"
    if isinstance(config, GOGConfig):
        write_mot(partial, gog_tracks(seq.detections, config))
        if progress is not None:
            progress(seq.name, seq.num_frames, seq.num_frames)
    else:
        tracker = Tracker(config)
        lagged = LaggedOutput(tracker, lag)
        last = int(seq.detections.frame.max()) if len(seq.detections) else 0
        with TrackFileWriter(partial) as writer:
            for ctx in iter_frames(seq.detections, seq.num_frames, seq.altitude, seq.frame_size):
                for points in lagged.step(ctx)[1]:
                    writer.write(points)
                if progress is not None:
                    progress(seq.name, ctx.index, seq.num_frames)
                if ctx.index >= last and len(tracker.mean) == 0:
                    break  # no detection and no track left: every later frame is empty
            for points in lagged.flush():
                writer.write(points)
    os.replace(partial, target)
