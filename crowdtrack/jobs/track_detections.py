"""``crowdtrack track-dets``: a folder of detection files in, one tracks file per sequence out, written as it goes."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from crowdtrack.datasets import dronecrowd_altitude
from crowdtrack.errors import InputError
from crowdtrack.io.mot import read_mot, write_mot
from crowdtrack.io.telemetry import check_altitudes
from crowdtrack.io.track_file import TrackFileWriter
from crowdtrack.offline.gog import GOGConfig, gog_tracks
from crowdtrack.track.config import TrackerConfig
from crowdtrack.track.sequence import track_sequence
from crowdtrack.types import TrackedPoints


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
    try:
        return np.full(num_frames, _positive(float(spec), spec))
    except ValueError:
        pass
    path = _altitude_file(spec, name)
    try:
        values = np.loadtxt(path, ndmin=1, comments="#")
    except ValueError as err:
        raise InputError(path, f"not a column of numbers ({err})") from None
    if len(values) != num_frames:
        raise InputError(path, f"{len(values)} altitudes for {num_frames} frames")
    check_altitudes(path, values, first_line=1)
    return values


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
    if not (np.isfinite(value) and value > 0):
        raise InputError("--altitude", f"must be a positive number of metres, got {spec}")
    return value


def track_detections(det_dir: str | Path, out_dir: str | Path, config: TrackerConfig | GOGConfig, *,
                 altitude: str | None = None, num_frames: dict[str, int] | None = None,
                 frame_size: tuple[int, int] | dict[str, tuple[int, int]] | None = None,
                 progress: Callable[[str, int, int], None] | None = None,
                 lag: int | dict[str, int] = 0) -> list[Path]:
    """Track every ``<seq>.txt`` of a detection folder into ``out_dir/<seq>.txt``.

    Args:
        config: the online tracker's configuration, or GOG's for the offline baseline (which
            writes each sequence once it is solved, and ignores the altitude).
        num_frames: sequence lengths (default: each file's last frame).
        frame_size: (width, height) of the images, one for all sequences or per sequence (tracks
            coasting out of the image are then dropped, with ``drop_outside``).
        progress: called with (sequence, frame, frames) after every frame.
        lag: frames each frame is written late, settled by hindsight (``crowdtrack.track.lag``),
            one for all sequences or per sequence; 0: the strict online output.
    """
    det_dir, out_dir = Path(det_dir), Path(out_dir)
    files = sorted(det_dir.glob("*.txt")) if det_dir.is_dir() else []
    if not files:
        raise InputError(det_dir, "holds no detection file (<seq>.txt)")
    if altitude is not None:  # fail before any work on an altitude that cannot be had for some sequence
        for path in files:
            if altitude == "dronecrowd" or _is_number(altitude):
                sequence_altitude(path.stem, altitude, 0)
            else:
                _altitude_file(altitude, path.stem)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for path in files:
        name = path.stem
        det = read_mot(path, what="detection", unique_ids=False)
        n = (num_frames or {}).get(name, int(det.frame.max()) if len(det) else 0)
        alt = sequence_altitude(name, altitude, n)
        target = out_dir / f"{name}.txt"
        if isinstance(config, GOGConfig):
            write_mot(target, gog_tracks(det, config))
            if progress is not None:
                progress(name, n, n)
            written.append(target)
            continue
        with TrackFileWriter(target) as writer:

            def sink(points: TrackedPoints, writer: TrackFileWriter = writer, name: str = name, n: int = n) -> None:
                writer.write(points)
                if progress is not None:
                    progress(name, points.frame, n)

            size = frame_size.get(name) if isinstance(frame_size, dict) else frame_size
            track_sequence(det, n, config, alt, sink, frame_size=size,
                           lag=lag.get(name, 0) if isinstance(lag, dict) else lag)
        written.append(target)
    return written
