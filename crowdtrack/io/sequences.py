"""Sets of sequences on disk: ground-truth folders, sequence maps and prediction folders.

Layouts (MOTChallenge, as TrackEval reads them)::

    GT_DIR/<seq>/seqinfo.ini      [Sequence] seqLength = N  (imWidth, imHeight, frameRate optional)
    GT_DIR/<seq>/gt/gt.txt
    PRED_DIR/<seq>.txt            one prediction file per sequence (an empty file is valid)
    SEQMAP                        a header line ``name``, then one sequence name per line
"""

from __future__ import annotations

import configparser
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdtrack.config import read_text
from crowdtrack.errors import MAX_FRAMES, InputError
from crowdtrack.io.mot import read_mot
from crowdtrack.types import MotTable

#: The largest image side a seqinfo.ini may give, px (as ``--frame-size`` takes).
MAX_IMAGE_SIDE = 100_000
#: The highest frame rate a seqinfo.ini may give.
MAX_FRAME_RATE = 10_000.0
#: How far outside the image seqinfo.ini declares a ground-truth point may lie, as a share of the image's
#: side: an annotated person is in the image, give or take a box's half at its edge; a point half an
#: image beyond it means the declared size is not the images' (or the file is another sequence's).
OUTSIDE_IMAGE_SHARE = 0.5
#: The keys as the datasets write them (configparser lowers them).
_KEYS = {"seqlength": "seqLength", "imwidth": "imWidth", "imheight": "imHeight", "framerate": "frameRate"}


@dataclass(frozen=True, slots=True)
class SequenceInfo:
    """What ``seqinfo.ini`` says about a sequence (image size and frame rate when present)."""

    name: str
    length: int
    width: int | None = None
    height: int | None = None
    frame_rate: float | None = None


@dataclass(frozen=True, slots=True, eq=False)
class GroundTruthSequence:
    """One ground-truth sequence: its info and its rows."""

    info: SequenceInfo
    table: MotTable


def read_seqinfo(path: str | Path, name: str | None = None) -> SequenceInfo:
    """Read a ``seqinfo.ini`` (keys are case-insensitive, as in the datasets' ``seqlength``).

    Raises:
        InputError: a missing, non-UTF-8 or malformed file (naming its line), no ``[Sequence]``
            section or ``seqLength``, a value that is not a positive finite number, a length
            above :data:`~crowdtrack.errors.MAX_FRAMES` or an image side above
            :data:`MAX_IMAGE_SIDE` (arrays are sized by them).
    """
    path = Path(path)
    if not path.is_file() and not path.is_dir():
        raise InputError(path, "seqinfo.ini not found (needs [Sequence] with seqLength)")
    parser = configparser.ConfigParser(interpolation=None)  # a '%' in a value is text, not a reference
    try:
        parser.read_string(read_text(path, "seqinfo.ini"))
    except configparser.Error as err:
        raise _ini_error(path, err) from None
    if not parser.has_section("Sequence"):
        raise InputError(path, "no [Sequence] section")
    sec = parser["Sequence"]

    def number(key: str, kind: type, required: bool = False, most: float | None = None) -> int | float | None:
        shown = _KEYS[key]
        if key not in sec:
            if required:
                raise InputError(path, f"[Sequence] has no {shown}")
            return None
        try:
            value = kind(sec[key])
        except ValueError:
            raise InputError(path, f"{shown} is not {'a whole number' if kind is int else 'a number'}: "
                                   f"{sec[key][:40]!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise InputError(path, f"{shown} must be a positive number, got {sec[key][:40]!r}")
        if most is not None and value > most:
            raise InputError(path, f"{shown} = {sec[key][:40]} is more than crowdtrack takes ({most:,.0f}); is it a "
                                   "typo?")
        return value

    length = number("seqlength", int, required=True, most=MAX_FRAMES)
    assert isinstance(length, int)
    width = number("imwidth", int, most=MAX_IMAGE_SIDE)
    height = number("imheight", int, most=MAX_IMAGE_SIDE)
    rate = number("framerate", float, most=MAX_FRAME_RATE)
    return SequenceInfo(
        name=name or sec.get("name", path.parent.name),
        length=length,
        width=int(width) if width is not None else None,
        height=int(height) if height is not None else None,
        frame_rate=float(rate) if rate is not None else None,
    )


def _ini_error(path: Path, err: configparser.Error) -> InputError:
    """One line for configparser's error (its own text spans lines and repeats the file name)."""
    if isinstance(err, configparser.MissingSectionHeaderError):
        return InputError(path, "not an ini file: it must start with a section header like [Sequence]",
                          line=err.lineno)
    if isinstance(err, configparser.DuplicateOptionError):
        return InputError(path, f"{err.option!r} is given twice in [{err.section}]", line=err.lineno)
    if isinstance(err, configparser.DuplicateSectionError):
        return InputError(path, f"section [{err.section}] appears twice", line=err.lineno)
    if isinstance(err, configparser.ParsingError) and err.errors:
        lineno, line = err.errors[0][0], err.errors[0][1]
        return InputError(path, f"not an ini file: cannot read {line.strip()[:60]!r} (expected key = value)",
                          line=lineno)
    return InputError(path, f"not a valid ini file: {' '.join(str(err).split())[:200]}")


def read_seqmap(path: str | Path) -> list[str]:
    """Sequence names of a TrackEval seqmap file (first line is the header ``name``).

    Raises:
        InputError: a missing or non-UTF-8 file, no ``name`` header, no sequence, a sequence listed
            twice, or a name that is not a plain folder name (naming the line).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "sequence map file not found" if not path.is_dir() else
                         "is a folder, not a sequence map file")
    lines = [ln.strip() for ln in read_text(path, "sequence map").splitlines()]
    if not lines or lines[0].lower() != "name":
        raise InputError(path, "a sequence map starts with the header line 'name'", line=1)
    names = [(i + 2, ln.split(",")[0].strip()) for i, ln in enumerate(lines[1:]) if ln]
    seen: set[str] = set()
    for line, n in names:
        if n in seen:
            raise InputError(path, f"sequence {n!r} listed twice", line=line)
        if not n or n in (".", "..") or "/" in n or "\\" in n or "\x00" in n:
            raise InputError(path, f"{n!r} is not a sequence folder name", line=line)
        seen.add(n)
    if not names:
        raise InputError(path, "lists no sequence")
    return [n for _, n in names]


def list_gt_sequences(gt_dir: str | Path, seqmap: str | Path | None = None) -> list[str]:
    """Names of the sequences to evaluate, sorted (or in seqmap order when a seqmap is given)."""
    gt_dir = Path(gt_dir)
    if not gt_dir.is_dir():
        raise InputError(gt_dir, "ground-truth folder not found")
    if seqmap is not None:
        names = read_seqmap(seqmap)
        for n in names:
            if not (gt_dir / n).is_dir():
                raise InputError(seqmap, f"sequence {n!r} has no folder in {gt_dir}")
        return names
    names = sorted(p.name for p in gt_dir.iterdir() if (p / "gt" / "gt.txt").is_file())
    if not names:
        raise InputError(gt_dir, "holds no sequence (expected <seq>/gt/gt.txt and <seq>/seqinfo.ini)")
    return names


def read_gt_sequence(gt_dir: str | Path, name: str) -> GroundTruthSequence:
    """Read ``GT_DIR/<name>/seqinfo.ini`` and ``gt/gt.txt``."""
    root = Path(gt_dir) / name
    info = read_seqinfo(root / "seqinfo.ini", name=name)
    table = read_mot(root / "gt" / "gt.txt", what="ground-truth")
    check_against_seqinfo(info, table, root / "seqinfo.ini", root / "gt" / "gt.txt")
    return GroundTruthSequence(info, table)


def check_against_seqinfo(info: SequenceInfo, table: MotTable, seqinfo: Path, gt: Path) -> None:
    """Refuse a seqinfo.ini its ground truth contradicts: frames beyond ``seqLength`` (which TrackEval
    refuses too), or points far outside the ``imWidth`` x ``imHeight`` image it declares (the size
    decides which tracks leave the image). A ``seqLength`` beyond the last annotated frame is fine:
    the frames after it have nobody in them.

    Raises:
        InputError: naming ``seqinfo``, the value and what in ``gt`` contradicts it.
    """
    if len(table) and int(table.frame[-1]) > info.length:
        raise InputError(seqinfo, f"seqLength = {info.length}, but {gt} has rows up to frame {int(table.frame[-1])}: "
                                  "the ground truth is longer than the sequence it declares")
    for axis, key, side in ((0, "imWidth", info.width), (1, "imHeight", info.height)):
        if side is None or not len(table):
            continue
        at = table.xy[:, axis]
        margin = OUTSIDE_IMAGE_SHARE * side
        far = (at < -margin) | (at > side + margin)
        if far.any():
            k = int(np.flatnonzero(far)[0])
            raise InputError(seqinfo, f"{key} = {side} px, but {gt} has a point at {'xy'[axis]} = {at[k]:g} px "
                                      f"(frame {int(table.frame[k])}), far outside that image: is {key} the images' "
                                      "size?")


def prediction_files(pred_dir: str | Path, names: list[str], *, allow_missing: bool = False) -> dict[str, Path | None]:
    """Map each sequence to its prediction file, checking the folder matches the ground truth.

    Raises:
        InputError: for a prediction file with no ground-truth sequence, a name there that is not a
            regular file (a dangling link, a FIFO, a device: not "missing" even with
            ``allow_missing``), or (unless ``allow_missing``) a sequence with no prediction file.
    """
    pred_dir = Path(pred_dir)
    if not pred_dir.is_dir():
        raise InputError(pred_dir, "prediction folder not found")
    wanted = set(names)
    for p in sorted(pred_dir.glob("*.txt")):
        if p.stem not in wanted:
            raise InputError(p, "prediction for a sequence that has no ground truth (or is not in the seqmap)")
    files: dict[str, Path | None] = {}
    for n in names:
        p = pred_dir / f"{n}.txt"
        if p.is_file():
            files[n] = p
        elif p.is_symlink() or p.exists():
            # --allow-missing scores a sequence without a file as empty; a name that is there but is no
            # file to read (a dangling link, a folder, a FIFO, a device) is a mistake, not a missing run
            raise InputError(p, f"is {_kind(p)}, not a prediction file (a regular file, which may be empty)")
        elif allow_missing:
            files[n] = None
        else:
            raise InputError(p, "no prediction file for this ground-truth sequence "
                                "(--allow-missing scores it as empty)")
    return files


def _kind(path: Path) -> str:
    """What a path that is not a regular file is, for a message."""
    if not path.exists():
        return "a link to nothing (dangling symlink)"
    if path.is_dir():
        return "a folder"
    if path.is_fifo():
        return "a named pipe (FIFO)"
    if path.is_char_device() or path.is_block_device():
        return "a device" + (f" ({path.resolve()})" if path.is_symlink() else "")
    return "not a regular file"


def sequence_plan(
    gt_dir: str | Path, pred_dir: str | Path, *, seqmap: str | Path | None = None, allow_missing: bool = False
) -> list[tuple[str, Path | None]]:
    """The sequences to evaluate and their prediction files, checked before any work starts."""
    names = list_gt_sequences(gt_dir, seqmap)
    files = prediction_files(pred_dir, names, allow_missing=allow_missing)
    return [(n, files[n]) for n in names]


def read_sequence_pair(
    gt_dir: str | Path, name: str, pred_path: Path | None, *, detections: bool = False
) -> tuple[GroundTruthSequence, MotTable]:
    """Ground truth of one sequence and its predictions (empty when there is no file).

    With ``detections`` the file holds per-frame detections: ids are ignored (so a repeated id
    in a frame is no error).
    """
    gt = read_gt_sequence(gt_dir, name)
    if pred_path is None:
        return gt, MotTable.empty()
    what = "detection" if detections else "prediction"
    return gt, read_mot(pred_path, num_frames=gt.info.length, what=what, unique_ids=not detections)


def iter_sequence_pairs(
    gt_dir: str | Path,
    pred_dir: str | Path,
    *,
    seqmap: str | Path | None = None,
    allow_missing: bool = False,
    detections: bool = False,
) -> Iterator[tuple[GroundTruthSequence, MotTable]]:
    """Yield (ground truth, predictions) per sequence, after checking the whole set up front."""
    for name, path in sequence_plan(gt_dir, pred_dir, seqmap=seqmap, allow_missing=allow_missing):
        yield read_sequence_pair(gt_dir, name, path, detections=detections)
