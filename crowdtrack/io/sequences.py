"""Sets of sequences on disk: ground-truth folders, sequence maps and prediction folders.

Layouts (MOTChallenge, as TrackEval reads them)::

    GT_DIR/<seq>/seqinfo.ini      [Sequence] seqLength = N  (imWidth, imHeight, frameRate optional)
    GT_DIR/<seq>/gt/gt.txt
    PRED_DIR/<seq>.txt            one prediction file per sequence (an empty file is valid)
    SEQMAP                        a header line ``name``, then one sequence name per line
"""

from __future__ import annotations

import configparser
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from crowdtrack.errors import InputError
from crowdtrack.io.mot import read_mot
from crowdtrack.types import MotTable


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
    """Read a ``seqinfo.ini`` (keys are case-insensitive, as in the datasets' ``seqlength``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "seqinfo.ini not found (needs [Sequence] with seqLength)")
    parser = configparser.ConfigParser()
    try:
        parser.read_string(path.read_text(encoding="utf-8"))
    except (configparser.Error, UnicodeDecodeError) as err:
        raise InputError(path, f"not a valid ini file: {err}") from None
    if not parser.has_section("Sequence"):
        raise InputError(path, "no [Sequence] section")
    sec = parser["Sequence"]

    def number(key: str, kind: type, required: bool = False) -> int | float | None:
        if key not in sec:
            if required:
                raise InputError(path, f"[Sequence] has no {key}")
            return None
        try:
            value = kind(sec[key])
        except ValueError:
            raise InputError(path, f"{key} is not a number: {sec[key]!r}") from None
        if value <= 0:
            raise InputError(path, f"{key} must be positive, got {sec[key]!r}")
        return value

    length = number("seqlength", int, required=True)
    assert isinstance(length, int)
    width = number("imwidth", int)
    height = number("imheight", int)
    rate = number("framerate", float)
    return SequenceInfo(
        name=name or sec.get("name", path.parent.name),
        length=length,
        width=int(width) if width is not None else None,
        height=int(height) if height is not None else None,
        frame_rate=float(rate) if rate is not None else None,
    )


def read_seqmap(path: str | Path) -> list[str]:
    """Sequence names of a TrackEval seqmap file (first line is the header ``name``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "sequence map file not found")
    lines = [ln.strip() for ln in path.read_text(encoding="utf-8").splitlines()]
    if not lines or lines[0].lower() != "name":
        raise InputError(path, "a sequence map starts with the header line 'name'", line=1)
    names = [ln.split(",")[0].strip() for ln in lines[1:] if ln]
    seen: set[str] = set()
    for i, n in enumerate(names):
        if n in seen:
            raise InputError(path, f"sequence {n!r} listed twice", line=i + 2)
        seen.add(n)
    if not names:
        raise InputError(path, "lists no sequence")
    return names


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
    table = read_mot(root / "gt" / "gt.txt", num_frames=info.length, what="ground-truth")
    return GroundTruthSequence(info, table)


def prediction_files(pred_dir: str | Path, names: list[str], *, allow_missing: bool = False) -> dict[str, Path | None]:
    """Map each sequence to its prediction file, checking the folder matches the ground truth.

    Raises:
        InputError: for a prediction file with no ground-truth sequence, or (unless
            ``allow_missing``) a sequence with no prediction file.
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
        elif allow_missing:
            files[n] = None
        else:
            raise InputError(p, "no prediction file for this ground-truth sequence "
                                "(--allow-missing scores it as empty)")
    return files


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
