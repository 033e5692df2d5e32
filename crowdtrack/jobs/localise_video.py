"""``crowdtrack localise``: every frame of a video through the localiser, written as MOT detection rows."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

import numpy as np

from crowdtrack.errors import ConfigError
from crowdtrack.io.mot import format_mot_lines
from crowdtrack.io.outputs import prepare_output_folder
from crowdtrack.io.video import read_frames
from crowdtrack.localise.infer import Localiser
from crowdtrack.types import MotTable


def localise_video(localiser: Localiser, video: Path, out_dir: Path, features: bool = False,
                   progress: Callable[[int], None] | None = None, batch: int = 1) -> Path:
    """``out_dir/<video stem>.txt``: MOT detection rows (20 x 20 boxes, id -1
    as in MOTChallenge's det.txt), written as
    each batch of ``batch`` frames is done; with ``features`` also ``<stem>_features.npz`` (one
    float16 array per frame, compressed)."""
    if batch < 1:
        raise ConfigError("batch", f"must be at least 1, got {batch}")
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
            pending: list[np.ndarray] = []
            for f, rgb in enumerate(read_frames(video), start=1):
                pending.append(np.ascontiguousarray(rgb[..., ::-1]))
                if len(pending) == batch:
                    write(fh, f - batch + 1, pending)
                    pending = []
            if pending:
                write(fh, f - len(pending) + 1, pending)
    finally:
        if archive is not None:
            archive.close()
    return path
