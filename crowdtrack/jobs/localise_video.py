"""``crowdtrack localise``: every frame of a video through the localiser, written as MOT detection rows."""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TextIO

import numpy as np

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.mot import format_mot_lines
from crowdtrack.io.outputs import check_output_folder, check_targets, prepare_output_folder
from crowdtrack.io.video import open_video
from crowdtrack.localise.infer import Localiser
from crowdtrack.types import MotTable


def check_localise_outputs(video: Path, out_dir: Path, *, features: bool = False, overwrite: bool = False) -> None:
    """Refuse an ``out_dir`` that cannot be written, or that already holds the files this video's run writes
    (``<stem>.txt``, with ``features`` also ``<stem>_features.npz``) unless ``overwrite``; never write over
    the video itself. The folder may collect the files of other videos."""
    check_output_folder(out_dir, "--out")
    names = [f"{video.stem}.txt", *([f"{video.stem}_features.npz"] if features else [])]
    if any((out_dir / n).resolve() == video.resolve() for n in names):  # a video named like its own output
        raise InputError(video, "is the file this run would write its detections to; name another --out folder")
    check_targets(out_dir, names, "--out", overwrite=overwrite)


def localise_video(localiser: Localiser, video: Path, out_dir: Path, features: bool = False,
                   progress: Callable[[int], None] | None = None, batch: int = 1,
                   warn: Callable[[str], None] | None = None, overwrite: bool = False) -> Path:
    """``out_dir/<video stem>.txt``: MOT detection rows (20 x 20 boxes, id -1
    as in MOTChallenge's det.txt), written as
    each batch of ``batch`` frames is done; with ``features`` also ``<stem>_features.npz`` (one
    float16 array per frame, compressed).

    The video is opened (its first frame decoded) before the output folder is made. A video that
    decodes short of the frames its container lists, or with damaged data, is localised as far as
    it goes and ``warn`` is told (``<video>: <what was found>``). Files an earlier run left in
    ``out_dir`` are refused unless ``overwrite`` (:func:`check_localise_outputs`).
    """
    if batch < 1:
        raise ConfigError("batch", f"must be at least 1, got {batch}")
    check_localise_outputs(Path(video), Path(out_dir), features=features, overwrite=overwrite)
    opened = open_video(Path(video))
    prepare_output_folder(out_dir, "--out")
    path = out_dir / f"{video.stem}.txt"
    archive = zipfile.ZipFile(out_dir / f"{video.stem}_features.npz", "w", zipfile.ZIP_DEFLATED) if features else None

    def write(fh: TextIO, first: int, frames: list[np.ndarray]) -> None:
        for f, (found, feats) in enumerate(localiser.batch(frames), start=first):
            table = MotTable.from_points(np.full(len(found), f), np.full(len(found), -1), found[:, :2],
                                         found[:, 2])
            fh.write("".join(format_mot_lines(table)))
            if archive is not None:
                with archive.open(f"frame_{f:06d}.npy", "w") as member:
                    np.save(member, feats.astype(np.float16))
        fh.flush()
        if progress is not None:
            progress(first + len(frames) - 1)

    try:
        with open(path, "w") as fh:
            for first, frames in _batches(opened.frames, batch):
                write(fh, first, frames)
    finally:
        if archive is not None:
            archive.close()
    problem = opened.report.problem()
    if problem is not None and warn is not None:
        warn(f"{video}: {problem}")
    return path


def _batches(frames: Iterator[np.ndarray], size: int) -> Iterator[tuple[int, list[np.ndarray]]]:
    """(first frame number, up to ``size`` BGR frames) in order; the last batch may be shorter."""
    pending: list[np.ndarray] = []
    first = 1
    for f, rgb in enumerate(frames, start=1):
        pending.append(np.ascontiguousarray(rgb[..., ::-1]))
        if len(pending) == size:
            yield first, pending
            pending, first = [], f + 1
    if pending:
        yield first, pending
