"""MOTChallenge text files: ground truth, predictions and detections.

A line is ``frame,id,x,y,w,h,conf,class,visibility,unused`` with 1-based frames. Both datasets
crowdtrack is built for (DroneCrowd, UP-COUNT-TRACK) store a person as a point inside a 20 x 20
box, so writing turns a point into the box centred on it and reading gives the box back together
with its centre. The box is kept as read, not only its centre: the paper's HOTA is computed on
the boxes as written (``x + w`` exactly as TrackEval does it), and files with other box sizes exist
(the authors' GOG files use 20 x 21).

The reader refuses what TrackEval would misread or crash on, with the file and line: a missing
file, too few columns, a value in any of MOT's ten columns (the optional ones too: TrackEval converts them)
that is not a plain ASCII number (Python's ``float`` would take ``1_000`` and other scripts' digits),
NaN or infinity, a frame below 1 or beyond the sequence length, a non-integer frame or id, a negative
box width or height (the point is the box's centre: it would move), and the same id twice in one
frame. It also
refuses numbers no real file holds, which would overflow later arithmetic: frames beyond
:data:`MAX_FRAME` and coordinates beyond :data:`MAX_COORDINATE` px.

Clean comma-separated files are parsed by pyarrow's CSV reader (``_mot_arrow.py``); any other
file (whitespace-separated, blank lines inside, non-ASCII bytes, a bad value) goes through numpy's
``loadtxt`` and, where that refuses, a line-by-line parser that names the first bad line. All
three give the same values for a file any of them reads.
"""

from __future__ import annotations

import io
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io._mot_arrow import parse_clean
from crowdtrack.types import MotTable

#: Columns every line must have: frame, id, x, y, w, h, confidence.
MIN_COLUMNS = 7

#: Ids above this lose precision in the float32 parser of the authors' TrackEval fork.
MAX_ID = 2**24

#: Detection ids mean nothing (MOTChallenge's det.txt writes -1) and are kept as read, any
#: integer below this magnitude: beyond it float64 no longer holds every integer.
MAX_DETECTION_ID = 2**53

#: Frames beyond this are refused (46 days at 25 fps); it also keeps the frame's cast to int64 exact.
MAX_FRAME = 10**8

#: x, y, w and h beyond this magnitude (px) are refused: no image is that large, and such numbers
#: break the evaluation's arithmetic (a box at 1e300 px ended in an IndexError of its grid join).
MAX_COORDINATE = 1e6

_BOX_COLUMNS = ("x", "y", "w", "h")

_SPLIT_WHITESPACE = re.compile(r"\s+")

#: A number as the fast parsers (pyarrow, numpy) read it: ASCII digits, sign, point and exponent, or
#: NaN and infinity (refused later with their own message). ``float`` alone also takes ``1_000``,
#: Arabic-Indic or full-width digits; the line-by-line parser checks this first, so that all three
#: parsers agree.
_NUMBER = re.compile(r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)",
                     re.IGNORECASE | re.ASCII)

#: The names of MOT's columns, for messages about one of them.
_COLUMN_NAMES = ("frame", "id", "x", "y", "w", "h", "conf", "class", "visibility", "unused")


@dataclass(frozen=True, slots=True)
class _Parsed:
    values: np.ndarray  # (N, MIN_COLUMNS) float64
    line_of_row: np.ndarray  # (N,) 1-based line numbers, for error messages


def read_mot(
    path: str | Path, *, num_frames: int | None = None, what: str = "MOT", unique_ids: bool = True
) -> MotTable:
    """Read a MOTChallenge text file into a :class:`MotTable`.

    Rows are returned grouped by frame (stable: file order inside a frame), which is the order
    TrackEval evaluates them in; it matters for exact tie-breaking in the assignments.

    Args:
        path: the ``.txt`` file. An empty file is a valid, empty table.
        num_frames: when given, frames beyond it are refused (TrackEval refuses them too).
        what: a word for error messages ("ground truth", "prediction").
        unique_ids: ids are track ids: integers in ``[0, MAX_ID)``, none twice in a frame. Off for
            detections, whose ids mean nothing: any integer (MOTChallenge's ``-1`` included),
            repeats allowed.

    Returns:
        The table of rows, frames 1-based.

    Raises:
        InputError: naming the file and line of the first problem found.

    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "s.txt")
    >>> _ = open(p, "w").write("2,7,10,20,20,20,1,-1,-1,-1\\n1,7,12,20,20,20,0.5,-1,-1,-1\\n")
    >>> t = read_mot(p)
    >>> t.frame.tolist(), t.xy.tolist()
    ([1, 2], [[22.0, 30.0], [20.0, 30.0]])
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"{what} file not found")
    return parse_mot(path.read_bytes(), path, num_frames=num_frames, unique_ids=unique_ids)


def parse_mot(data: bytes, path: str | Path, *, first_line: int = 1, num_frames: int | None = None,
              unique_ids: bool = True) -> MotTable:
    """:func:`read_mot` on bytes already read: a whole file, or the lines appended to one since the last
    read (``first_line``: the line number of the first, so that errors name the file's own line).

    Raises:
        InputError: naming ``path`` and the line of the first problem found.
    """
    path = Path(path)
    values = parse_clean(data, MIN_COLUMNS, numeric=len(_COLUMN_NAMES))
    if values is not None:
        parsed = _Parsed(values, np.arange(1, len(values) + 1))
    else:
        parsed = _parse_text(_decode(data, path), path)
    if first_line != 1:
        parsed = _Parsed(parsed.values, parsed.line_of_row + (first_line - 1))
    return _validate(parsed, path, num_frames=num_frames, unique_ids=unique_ids)


def _decode(data: bytes, path: Path) -> str:
    """The file's text with universal newlines (``\\r\\n`` and ``\\r`` read as ``\\n``), as ``open`` reads it."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(path, f"not a text file ({err.reason} at byte {err.start})") from None
    return text.replace("\r\n", "\n").replace("\r", "\n") if "\r" in text else text


def _parse_text(text: str, path: Path) -> _Parsed:
    """Parse all lines: numpy's C reader where it can, a line-by-line parser otherwise."""
    if not text or text.isspace():
        return _Parsed(np.zeros((0, MIN_COLUMNS)), np.zeros(0, dtype=np.int64))
    first_line = text[:text.find("\n")] if "\n" in text else text
    n_lines = text.count("\n") + (not text.endswith("\n"))
    values = _load(io.StringIO(text), "," in first_line)
    if values is not None and len(values) == n_lines:  # no blank line: row i is line i + 1
        return _Parsed(values, np.arange(1, n_lines + 1))
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip()]
    comma = "," in numbered[0][1]
    values = _load([ln for _, ln in numbered], comma)
    if values is not None and len(values) == len(numbered):
        return _Parsed(values, np.fromiter((n for n, _ in numbered), dtype=np.int64, count=len(numbered)))
    return _parse_slow(numbered, comma, path)


def _load(lines: io.StringIO | list[str], comma: bool) -> np.ndarray | None:
    """numpy's C reader on clean input (the same columns on every line, all numbers), else None.

    None sends the file to the line-by-line parser, which names the first bad line. The reader
    skips empty lines, so a row count below the line count sends it there too. Every column is
    read (text beyond MOT's ten sends such files there too), the first :data:`MIN_COLUMNS`
    returned; NaN or infinity in class, visibility or unused also goes to the line-by-line parser,
    which refuses it.
    """
    try:
        values = np.loadtxt(lines, delimiter="," if comma else None, ndmin=2, dtype=np.float64, comments=None)
    except (ValueError, IndexError):
        return None
    if values.shape[1] < MIN_COLUMNS or not np.isfinite(values[:, MIN_COLUMNS:len(_COLUMN_NAMES)]).all():
        return None
    return np.ascontiguousarray(values[:, :MIN_COLUMNS])


def _split(line: str, comma: bool) -> list[str]:
    fields = [f.strip() for f in line.split(",")] if comma else _SPLIT_WHITESPACE.split(line.strip())
    if fields and fields[-1] == "":
        fields = fields[:-1]  # one trailing delimiter is allowed, as in TrackEval
    return fields


def _parse_slow(numbered: list[tuple[int, str]], comma: bool, path: Path) -> _Parsed:
    """Parse line by line, to name the first bad line exactly."""
    rows = np.empty((len(numbered), MIN_COLUMNS))
    for r, (lineno, line) in enumerate(numbered):
        fields = _split(line, comma)
        if len(fields) < MIN_COLUMNS:
            raise InputError(
                path,
                f"{len(fields)} columns, expected at least {MIN_COLUMNS} "
                "(frame,id,x,y,w,h,conf[,class,visibility,unused])",
                line=lineno,
            )
        for c, field in enumerate(fields[:len(_COLUMN_NAMES)]):  # columns MOT does not name may hold anything
            if not _NUMBER.fullmatch(field):
                raise InputError(path, f"column {c + 1}{_named(c)} is not a number: {field[:40]!r}", line=lineno)
            if c < MIN_COLUMNS:
                rows[r, c] = float(field)
            elif not np.isfinite(float(field)):
                raise InputError(path, f"column {c + 1}{_named(c)} is NaN or infinite", line=lineno)
    return _Parsed(rows, np.fromiter((n for n, _ in numbered), dtype=np.int64, count=len(numbered)))


def _named(column: int) -> str:
    """`` (visibility)`` for column index 8: the name of an optional column, for messages about it."""
    return f" ({_COLUMN_NAMES[column]})" if MIN_COLUMNS <= column < len(_COLUMN_NAMES) else ""


def _refuse(bad: np.ndarray, parsed: _Parsed, path: Path, problem: str) -> None:
    """Raise ``problem`` on the first line whose row ``bad`` marks, if any."""
    if bad.any():
        raise InputError(path, problem, line=int(parsed.line_of_row[np.flatnonzero(bad)[0]]))


def _check_frames(frame_f: np.ndarray, parsed: _Parsed, path: Path, num_frames: int | None) -> None:
    _refuse(frame_f != np.floor(frame_f), parsed, path, "frame is not an integer")
    _refuse(frame_f < 1, parsed, path, "frame < 1 (MOT frames are 1-based)")
    if num_frames is not None:
        _refuse(frame_f > num_frames, parsed, path, f"frame beyond the sequence length {num_frames} (seqinfo.ini)")
    _refuse(frame_f > MAX_FRAME, parsed, path, f"frame beyond {MAX_FRAME:,} (MAX_FRAME): not a real frame number")


def _check_ids(id_f: np.ndarray, parsed: _Parsed, path: Path, track_ids: bool) -> None:
    if track_ids:
        bad = (id_f != np.floor(id_f)) | (id_f < 0) | (id_f >= MAX_ID)
        _refuse(bad, parsed, path, f"id must be an integer in [0, {MAX_ID})")
    else:
        bad = (id_f != np.floor(id_f)) | (np.abs(id_f) >= MAX_DETECTION_ID)
        _refuse(bad, parsed, path, "detection id must be an integer of magnitude below 2**53 (MAX_DETECTION_ID)")


def _check_boxes(box: np.ndarray, parsed: _Parsed, path: Path) -> None:
    far = np.abs(box) > MAX_COORDINATE
    bad = far.any(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        col = int(np.flatnonzero(far[row])[0])
        _refuse(bad, parsed, path, f"{_BOX_COLUMNS[col]} = {box[row, col]:g} px is beyond {MAX_COORDINATE:,.0f} px "
                                   "in magnitude (MAX_COORDINATE): no image is that large")
    negative = box[:, 2:4] < 0
    bad = negative.any(axis=1)
    if bad.any():  # a zero-size box is a point, and is kept
        row = int(np.flatnonzero(bad)[0])
        col = 2 + int(np.flatnonzero(negative[row])[0])
        _refuse(bad, parsed, path, f"{_BOX_COLUMNS[col]} = {box[row, col]:g}: a box's width and height cannot be "
                                   "negative (the point read is the box's centre, which it would move)")


def _validate(parsed: _Parsed, path: Path, *, num_frames: int | None, unique_ids: bool) -> MotTable:
    v = parsed.values
    columns = _integer_columns(v, num_frames, unique_ids)
    if columns is None:
        _explain(parsed, path, num_frames, unique_ids)
        raise AssertionError("a row failed the range checks but no check names it")  # unreachable
    frame, ids = columns
    if np.all(frame[1:] >= frame[:-1]):  # the usual case: no reordering, no fancy-index copies
        table = MotTable(frame=frame, id=ids, box=np.ascontiguousarray(v[:, 2:6]), conf=v[:, 6].copy())
        order = None
    else:
        order = np.argsort(frame, kind="stable")
        table = MotTable(frame=frame[order], id=ids[order], box=v[order, 2:6], conf=v[order, 6])
    dup = table.duplicate_mask() if unique_ids else np.zeros(len(table), dtype=bool)
    if dup.any():
        row = int(np.flatnonzero(dup)[0]) if order is None else int(order[np.flatnonzero(dup)[0]])
        raise InputError(
            path, f"id {int(ids[row])} appears twice in frame {int(frame[row])}", line=int(parsed.line_of_row[row])
        )
    return table


def _integer_columns(v: np.ndarray, num_frames: int | None, track_ids: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """Frames and ids as int64 when every row passes every check, else None.

    The usual case is found with one min and one max per column (NaN or infinity anywhere fails the
    comparisons), so a valid file costs no per-check masks; ``_explain`` finds the first bad row
    of a file that fails. The casts come after the range checks: they cannot overflow.
    """
    if len(v) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    top = MAX_FRAME if num_frames is None else min(num_frames, MAX_FRAME)
    id_lo, id_hi = (0, MAX_ID - 1) if track_ids else (1 - MAX_DETECTION_ID, MAX_DETECTION_ID - 1)
    in_range = (1 <= lo[0] and hi[0] <= top and id_lo <= lo[1] and hi[1] <= id_hi
                and lo[2:6].min() >= -MAX_COORDINATE and hi[2:6].max() <= MAX_COORDINATE and lo[4:6].min() >= 0
                and np.isfinite(lo[6]) and np.isfinite(hi[6]))
    if not in_range:
        return None
    frame, ids = v[:, 0].astype(np.int64), v[:, 1].astype(np.int64)
    if not (np.array_equal(frame, v[:, 0]) and np.array_equal(ids, v[:, 1])):  # a fractional frame or id
        return None
    return frame, ids


def _explain(parsed: _Parsed, path: Path, num_frames: int | None, track_ids: bool) -> None:
    """Raise the first failed check, naming its first bad line (checks in a fixed order)."""
    v = parsed.values
    _refuse(~np.isfinite(v).all(axis=1), parsed, path, "NaN or infinite value")
    _check_frames(v[:, 0], parsed, path, num_frames)
    _check_ids(v[:, 1], parsed, path, track_ids)
    _check_boxes(v[:, 2:6], parsed, path)


def format_mot_lines(table: MotTable, visibility: np.ndarray | None = None) -> Iterable[str]:
    """MOT lines for a table: ``frame,id,x,y,w,h,conf,-1,visibility,-1``, floats at full precision.

    Floats are written with Python's shortest round-trip repr (as the authors' writer does), so a
    file read back gives bit-identical boxes. ``visibility`` (one integer per row) fills MOT's
    visibility column, which the evaluation does not read for predictions; -1 without it.
    """
    cols = [table.frame.tolist(), table.id.tolist()] + [table.box[:, k].tolist() for k in range(4)]
    cols.append(table.conf.tolist())
    cols.append([-1] * len(table) if visibility is None else np.asarray(visibility, np.int64).tolist())
    for f, i, x, y, w, h, c, v in zip(*cols, strict=True):
        yield f"{f},{i},{x!r},{y!r},{w!r},{h!r},{c!r},-1,{v},-1\n"


def write_mot(path: str | Path, table: MotTable) -> None:
    """Write a table as a MOT text file (frame order), creating parent folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    order = np.lexsort((table.id, table.frame))
    with path.open("w", encoding="utf-8") as fh:
        fh.writelines(format_mot_lines(table.take(order)))
