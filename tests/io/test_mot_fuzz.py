"""Property tests of the MOT reader: round trips, random bytes and random edits of valid files.

The reader has a fast path (pyarrow, ``crowdtrack/io/_mot_arrow.py``) and the slower one it had
before (numpy's loadtxt, then a line-by-line parser). Every file must come out of both the same:
the same table bit for bit, or the same ``InputError`` naming the same line; and nothing but an
``InputError`` may escape. A dedicated run draws more examples::

    CROWDTRACK_FUZZ_EXAMPLES=2000 python -m pytest -q tests/io/test_mot_fuzz.py
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crowdtrack.errors import InputError
from crowdtrack.io import mot
from crowdtrack.io.mot import read_mot, write_mot
from crowdtrack.types import MotTable

#: Examples per property; the default keeps the suite fast, a stress run raises it.
FUZZ_EXAMPLES = int(os.environ.get("CROWDTRACK_FUZZ_EXAMPLES", "100"))

FUZZ = settings(max_examples=FUZZ_EXAMPLES, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

coordinates = st.floats(-mot.MAX_COORDINATE, mot.MAX_COORDINATE, allow_nan=False)
confidences = st.floats(allow_nan=False, allow_infinity=False)
frames = st.one_of(st.integers(1, 30), st.integers(1, mot.MAX_FRAME))


@st.composite
def tables(draw: st.DrawFn, detections: bool = False) -> MotTable:
    """Random valid tables: unique (frame, id) pairs for tracks, any integer ids for detections."""
    if detections:
        ids = st.integers(1 - mot.MAX_DETECTION_ID, mot.MAX_DETECTION_ID - 1)
        keys = draw(st.lists(st.tuples(frames, st.one_of(st.just(-1), ids)), max_size=40))
    else:
        ids = st.one_of(st.integers(0, 20), st.integers(0, mot.MAX_ID - 1))
        keys = draw(st.lists(st.tuples(frames, ids), max_size=40, unique=True))
    n = len(keys)
    sizes = st.floats(0, mot.MAX_COORDINATE)  # a box's width and height are never negative
    box = np.array(draw(st.lists(st.tuples(coordinates, coordinates, sizes, sizes), min_size=n, max_size=n)),
                   dtype=np.float64)
    conf = np.array(draw(st.lists(confidences, min_size=n, max_size=n)), dtype=np.float64)
    key = np.array(keys, dtype=np.int64).reshape(n, 2)
    return MotTable(key[:, 0].copy(), key[:, 1].copy(), box.reshape(n, 4), conf)


def _assert_same(a: MotTable, b: MotTable) -> None:
    np.testing.assert_array_equal(a.frame, b.frame)
    np.testing.assert_array_equal(a.id, b.id)
    np.testing.assert_array_equal(a.box.view(np.int64), b.box.view(np.int64))
    np.testing.assert_array_equal(a.conf.view(np.int64), b.conf.view(np.int64))


@FUZZ
@given(detections=st.booleans(), data=st.data())
def test_written_tables_read_back_bit_identical(tmp_path: Path, detections: bool, data: st.DataObject) -> None:
    t = data.draw(tables(detections))
    write_mot(tmp_path / "t.txt", t)
    back = read_mot(tmp_path / "t.txt", unique_ids=not detections)
    _assert_same(back, t.take(np.lexsort((t.id, t.frame))))  # write_mot writes in (frame, id) order


def _outcome(read: object) -> MotTable | str:
    """A table, or the text of the ``InputError`` raised; any other exception propagates."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # an overflowing cast would warn
            return read()  # type: ignore[operator,no-any-return]
    except InputError as err:
        return f"{err} @ {err.line}"


def _reference(path: Path, num_frames: int | None, unique_ids: bool) -> MotTable:
    """The reader without its fast path: numpy's loadtxt, then the line-by-line parser."""
    parsed = mot._parse_text(mot._decode(path.read_bytes(), path), path)
    return mot._validate(parsed, path, num_frames=num_frames, unique_ids=unique_ids)


def _check_invariants(t: MotTable, num_frames: int | None, unique_ids: bool) -> None:
    """What every table the reader returns must satisfy, however it was parsed."""
    assert np.all(t.frame >= 1) and np.all(t.frame <= (num_frames or mot.MAX_FRAME))
    assert np.all(t.frame[1:] >= t.frame[:-1])
    assert np.all(np.abs(t.box) <= mot.MAX_COORDINATE) and np.isfinite(t.conf).all()
    if unique_ids:
        assert np.all((t.id >= 0) & (t.id < mot.MAX_ID)) and not t.duplicate_mask().any()
    else:
        assert np.all(np.abs(t.id) < mot.MAX_DETECTION_ID)


def _read_both_ways(path: Path, data: bytes, num_frames: int | None, unique_ids: bool) -> None:
    path.write_bytes(data)
    got = _outcome(lambda: read_mot(path, num_frames=num_frames, unique_ids=unique_ids))
    want = _outcome(lambda: _reference(path, num_frames, unique_ids))
    if isinstance(want, str) or isinstance(got, str):
        assert got == want
    else:
        _assert_same(got, want)
        _check_invariants(got, num_frames, unique_ids)


@FUZZ
@given(data=st.one_of(st.binary(max_size=400), st.text(st.sampled_from("0123456789,.-+eE \t\n\r"), max_size=400)
                      .map(str.encode)),
       num_frames=st.one_of(st.none(), st.integers(1, 40)), unique_ids=st.booleans())
def test_random_bytes_read_or_raise_input_error(tmp_path: Path, data: bytes, num_frames: int | None,
                                                unique_ids: bool) -> None:
    _read_both_ways(tmp_path / "r.txt", data, num_frames, unique_ids)


#: What the edits insert: separators, line ends, letters, extreme or odd numbers, control bytes, non-ASCII.
TOKENS = [",", ",,", " ", "\t", "\n", "\r", "\r\n", "\n\n", "a", "e", "E", "x", ".", "-", "+", "_", '"', "#",
          "1e300", "-1e300", "1e400", "-1e400", "9" * 40, "0." + "3" * 40, "nan", "inf", "-inf", "NaN", "Infinity",
          "1e-400", "5e-324", "0", "-0", "1.5", "16777216", "100000001", "1000001", "-1", "\x00", "\x0b", "\x0c",
          "\x1c", "\x1f", "\x7f", "\u00e9", "\ufeff", "\u2028", "\u00a0"]


@st.composite
def edited_files(draw: st.DrawFn) -> bytes:
    """A valid file (comma, CRLF, trailing-comma or whitespace dialect) with random edits."""
    t = draw(tables(detections=draw(st.booleans())))
    text = "".join(mot.format_mot_lines(t))
    dialect = draw(st.sampled_from(["plain", "crlf", "cr", "trailing-comma", "whitespace", "spaces"]))
    text = {"plain": text, "crlf": text.replace("\n", "\r\n"), "cr": text.replace("\n", "\r"),
            "trailing-comma": text.replace("\n", ",\n"), "whitespace": text.replace(",", " "),
            "spaces": text.replace(",", ", ")}[dialect]
    for kind, where, token in draw(st.lists(st.tuples(
            st.sampled_from(["truncate", "delete", "duplicate", "insert", "field"]), st.floats(0, 1),
            st.sampled_from(TOKENS)), max_size=4)):
        at = int(where * len(text))
        if kind == "truncate":
            text = text[:at]
        elif kind == "delete":
            text = text[:at] + text[at + 1:]
        elif kind == "duplicate":
            text = text[:at + 1] + text[at:]
        elif kind == "insert":
            text = text[:at] + token + text[at:]
        else:  # replace the field the position falls in by the token
            start = max(text.rfind(",", 0, at), text.rfind("\n", 0, at)) + 1
            stop = min((i for i in (text.find(",", at), text.find("\n", at)) if i >= 0), default=len(text))
            text = text[:start] + token + text[stop:]
    return text.encode("utf-8")


@FUZZ
@given(data=edited_files(), num_frames=st.one_of(st.none(), st.integers(1, 40)), unique_ids=st.booleans())
def test_edited_files_read_as_the_line_by_line_reader_reads_them(tmp_path: Path, data: bytes,
                                                                 num_frames: int | None, unique_ids: bool) -> None:
    _read_both_ways(tmp_path / "e.txt", data, num_frames, unique_ids)
