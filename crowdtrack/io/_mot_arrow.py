"""The fast path of the MOT reader: pyarrow's C++ CSV parser on clean, comma-separated files.

``read_mot`` used numpy's ``loadtxt`` (2 - 4 s for 1.9 million rows); pyarrow's parser reads the
same file in about 0.6 s on one core. It is used only where its result is, by construction, the
one the line-by-line reader in ``mot.py`` gives, so that the two never disagree on a file:

* printable ASCII, tabs and line ends only: no byte that Python's ``str.splitlines`` takes for a
  line end (form feed, ``\\x1c`` ...) or that might not decode, so lines are the same in both;
* a comma in the first line (the comma dialect; whitespace-separated files take the slow path);
* every line a row of the same number of columns, at least seven: empty lines are not skipped
  but make the parse fail, so row ``i`` is line ``i + 1`` and errors name the right line;
* no quoting, no null spellings: ``"1"`` or an empty field fails the parse as it fails ``float``;
* the optional columns MOT names (class, visibility, unused) numbers too, though only the first
  ``columns`` are returned; where the first line ends in a delimiter (allowed once, as TrackEval
  allows it), the last column must be empty on every line;
* every value finite: NaN, infinity and overflowing exponents go to the slow path, which names
  the line and the problem exactly as before.

Anything else returns ``None`` and the caller falls back. pyarrow parses decimal text to the
nearest double (fast_float), as Python's ``float`` does, so the values are bit-identical;
``tests/io/test_mot_fuzz.py`` checks both claims against the slow path on random files.

Why pyarrow: pandas' C parser is a little faster per row, but before pandas 3.1 it rounded about
one in six 17-digit floats to a neighbouring double (measured on 2.2.3 and 3.0.0), and importing it
takes 0.5 s per process; pyarrow rounds correctly from 16.0 (the first release for numpy 2) on and
imports in 0.05 s. polars is as exact and as fast, with a larger and less settled API.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Bytes a clean file may hold: printable ASCII, tab, LF and CR.
_CLEAN_BYTES = bytes(range(0x20, 0x7F)) + b"\t\n\r"

#: Files this large are parsed on all cores (smaller ones parse in well under 0.1 s on one).
_THREADED_BYTES = 32 << 20


def parse_clean(data: bytes, columns: int, numeric: int | None = None) -> np.ndarray | None:
    """The first ``columns`` columns of a clean comma-separated file, or None when it is not clean.

    Args:
        data: the file's bytes.
        columns: how many leading columns to return (the rest are split off but not converted).
        numeric: how many leading columns, where a line has them, must be numbers (checked but not
            returned beyond ``columns``; default ``columns``). Columns after these may hold anything.

    Returns:
        ``(N, columns)`` float64, row ``i`` read from line ``i + 1``; None when the file is not one
        this parser reads exactly as the line-by-line reader would (see the module docstring).

    >>> parse_clean(b"1,2,3\\r\\n4,5,6e1\\n", 3).tolist()
    [[1.0, 2.0, 3.0], [4.0, 5.0, 60.0]]
    >>> parse_clean(b"1,2,3\\n\\n4,5,6\\n", 3) is None  # a blank line: the slow path numbers lines
    True
    >>> parse_clean(b"1,2,3,x\\n", 3), parse_clean(b"1,2,3,x\\n", 3, numeric=4)  # x: a number wanted
    (array([[1., 2., 3.]]), None)
    """
    if data.translate(None, _CLEAN_BYTES):
        return None
    end = len(data)
    while end and data[end - 1] in b" \t\r\n":  # trailing blank lines carry no row ...
        end -= 1
    first_break = min((i for i in (data.find(b"\n", 0, end), data.find(b"\r", 0, end)) if i >= 0), default=end)
    if end == 0 or b"," not in data[:first_break]:
        return None
    every = data[:first_break].count(b",") + 1
    # One delimiter ending a line is allowed (as in TrackEval): its empty column is no number.
    trailing = data[:first_break].rstrip(b" \t").endswith(b",")
    converted = max(columns, min(every - trailing, numeric or columns))
    if trailing and every - 1 < converted:
        return None  # fewer columns than wanted, or the empty one among the numbers: the slow path says which
    # ... but pyarrow needs the last line's end (it infers the columns from a terminated line).
    end += 2 if data[end:end + 2] == b"\r\n" else data[end:end + 1] in (b"\n", b"\r")
    table = _read_table(memoryview(data)[:end], converted, f"f{every - 1}" if trailing else None)
    if table is None or (trailing and not _all_empty(table.column(f"f{every - 1}"))):
        return None
    values = np.empty((table.num_rows, columns), order="F")  # column-major: each column is written and read whole
    for c in range(converted):
        column = _float_column(table.column(f"f{c}"))
        if column is None or not np.isfinite(column).all():
            return None
        if c < columns:
            values[:, c] = column
    return values


def _read_table(data: memoryview, converted: int, empty: str | None) -> Any:
    """pyarrow's table of the first ``converted`` columns as float64 (and ``empty``, the column a
    trailing delimiter makes, as text), or None where the file does not parse so."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    types = {f"f{c}": pa.float64() for c in range(converted)}
    if empty is not None:
        types[empty] = pa.string()
    try:
        return pcsv.read_csv(
            pa.py_buffer(data),
            read_options=pcsv.ReadOptions(autogenerate_column_names=True, use_threads=len(data) >= _THREADED_BYTES),
            parse_options=pcsv.ParseOptions(delimiter=",", quote_char=False, double_quote=False, escape_char=False,
                                            newlines_in_values=False, ignore_empty_lines=False),
            convert_options=pcsv.ConvertOptions(include_columns=list(types), column_types=types,
                                                null_values=[], strings_can_be_null=False,
                                                quoted_strings_can_be_null=False),
        )
    except (pa.ArrowInvalid, pa.ArrowKeyError):  # unparsable, or fewer columns than asked for
        return None


def _float_column(column: Any) -> np.ndarray | None:
    """A float64 pyarrow column as one numpy array (None where it holds a null)."""
    if column.null_count:
        return None
    out = np.empty(len(column))
    start = 0
    for chunk in column.chunks:
        # The data buffer as such: Array.to_numpy would import pandas where it is installed (0.5 s).
        data_buffer = np.frombuffer(chunk.buffers()[1], dtype=np.float64)
        out[start:start + len(chunk)] = data_buffer[chunk.offset:chunk.offset + len(chunk)]
        start += len(chunk)
    return out


def _all_empty(column: Any) -> bool:
    """Whether every string of a pyarrow string column is empty, read from its offsets (equal first and
    last offsets in each chunk); a blank one sends the file to the slow path, which strips it."""
    for chunk in column.chunks:
        offsets = np.frombuffer(chunk.buffers()[1], dtype=np.int32)
        if offsets[chunk.offset + len(chunk)] != offsets[chunk.offset]:
            return False
    return True
