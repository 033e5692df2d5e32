"""Training data on disk: frames with point labels in the MOTChallenge layout.

``DIR/<seq>/img1/000001.jpg`` (or .jpeg, .png) ... with ``DIR/<seq>/gt/gt.txt``: the layout in
which the authors release DroneCrowd and UP-COUNT-TRACK once their frames are extracted, which
``crowdtrack sim --images`` and ``crowdtrack annotate`` write. Image names are the 1-based frame
numbers of ``gt.txt``; rows with confidence 0 (people hidden under canopies) are not targets.
Beside them a sequence may hold ``telemetry.csv`` (the flight altitude, for the crop
classifier's crop size) and ``gt/clutter.txt`` (head-like clutter, the classifier's hard
negatives), as ``crowdtrack sim`` writes them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io.images import image_size
from crowdtrack.io.mot import read_mot
from crowdtrack.io.sequences import read_seqinfo
from crowdtrack.io.source import read_image
from crowdtrack.io.telemetry import read_altitudes
from crowdtrack.localise.train import LabelledFrames

#: Image files a training folder may hold.
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


def read_labelled_frames(root: str | Path, *, skip_last: bool = False, only_last: bool = False) -> LabelledFrames:
    """Every frame under ``root`` with its points (or all sequences but the last, or only the last:
    the split training makes when no validation folder is given).

    Raises:
        InputError: no sequences, an image not named by its frame number, not an image, or of
            another size than its sequence's seqinfo.ini (or first image) gives (each is checked
            here, from its header, so that a bad one is not found hours into training), an
            unreadable ``gt.txt``, seqinfo.ini or telemetry, or a split asked of a single sequence.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(root, "no such training folder")
    seqs = sorted(p.parent for p in root.glob("*/img1") if p.is_dir())
    if not seqs:
        raise InputError(root, "no <seq>/img1/ frame folders (render with `crowdtrack sim --images`)")
    if skip_last or only_last:
        if len(seqs) < 2:
            raise InputError(root, "holding out a validation sequence needs two sequences; give --val")
        seqs = seqs[-1:] if only_last else seqs[:-1]
    names: list[str] = []
    paths: list[Path] = []
    points: list[np.ndarray] = []
    altitudes: list[float | None] = []
    clutter: list[np.ndarray | None] = []
    for seq in seqs:
        gt = read_mot(seq / "gt" / "gt.txt")
        visible = gt.conf > 0
        by_frame = {int(f): gt.xy[visible & (gt.frame == f)] for f in np.unique(gt.frame)}
        alt = read_altitudes(seq / "telemetry.csv") if (seq / "telemetry.csv").is_file() else None
        listed = read_mot(seq / "gt" / "clutter.txt") if (seq / "gt" / "clutter.txt").is_file() else None
        expected = _declared_size(seq)
        for path in sorted(p for p in (seq / "img1").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES):
            if not path.stem.isdigit():
                raise InputError(path, "image names must be frame numbers like 000001.jpg (gt.txt's frame column)")
            expected = _check_size(path, expected)
            frame = int(path.stem)
            names.append(f"{seq.name}/{path.name}")
            paths.append(path)
            points.append(by_frame.get(frame, np.zeros((0, 2))))
            altitudes.append(float(alt[min(frame, len(alt)) - 1]) if alt is not None and frame >= 1 else None)
            clutter.append(listed.xy[listed.frame == frame] if listed is not None else None)
    if not paths:
        raise InputError(root, "the <seq>/img1/ folders hold no .jpg, .jpeg or .png frames")
    return LabelledFrames(names, points, lambda i: read_rgb(paths[i]), altitudes, clutter)


def _declared_size(seq: Path) -> tuple[tuple[int, int], str] | None:
    """The (width, height) the sequence's seqinfo.ini declares, with where it came from (None: no
    seqinfo.ini, or one without imWidth and imHeight)."""
    if not (seq / "seqinfo.ini").is_file():
        return None
    info = read_seqinfo(seq / "seqinfo.ini", seq.name)
    if info.width is None or info.height is None:
        return None
    return (info.width, info.height), f"{seq / 'seqinfo.ini'} declares"


def _check_size(path: Path, expected: tuple[tuple[int, int], str] | None) -> tuple[tuple[int, int], str]:
    """Refuse an image whose size is not its sequence's (seqinfo.ini's, else its first image's): gt.txt's
    points are pixels of that size, so they would mark the wrong places on it. The size comes from
    the header; an image without a PNG/JPEG header is decoded now, not when training samples it.

    Returns:
        the size the next images must have, and where it came from.
    """
    size = image_size(path)
    if size is None:
        height, width = read_rgb(path).shape[:2]
        size = (width, height)
    if expected is None:
        return size, f"{path.name} is"
    if size != expected[0]:
        (w, h), source = expected
        raise InputError(path, f"is {size[0]} x {size[1]} px but {source} {w} x {h}; every image of a sequence "
                               "must have the size its gt.txt points are measured in")
    return expected


def read_rgb(path: str | Path) -> np.ndarray:
    """An image file as RGB uint8 (the decoder's own messages kept off the terminal).

    Raises:
        InputError: when the file is missing or not an image OpenCV can read.
    """
    if not Path(path).is_file():
        raise InputError(path, "no such image")
    return read_image(Path(path))
