"""Text-level helpers shared by the telemetry readers: decoding, line numbers, numbers with their line.

Telemetry files come from phones, desktop exporters and drones, so the encoding is whatever the
tool used: DJI subtitles are sometimes UTF-16 (little- or big-endian, with a byte-order mark),
FlightReader / TXTlogToCSVtool CSVs can hold NUL bytes and ISO-8859-1 text. Every reader goes
through :func:`read_text` so that they all see the same clean ``str`` with ``\\n`` line ends, and
through :func:`to_floats` so that a bad number is reported the same way everywhere: the file, the
line and what the value should have been.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from crowdtrack.errors import InputError

_BOMS = ((b"\xef\xbb\xbf", "utf-8-sig"), (b"\xff\xfe", "utf-16-le"), (b"\xfe\xff", "utf-16-be"))


def decode(raw: bytes) -> str:
    """Text of a telemetry file's bytes, with NULs dropped and ``\\n`` line ends.

    The byte-order mark decides when there is one. Without it, UTF-16 shows as NULs in every other
    byte (ASCII text), and ISO-8859-1 is the last resort because it accepts any byte.

    >>> decode("1,2\\r\\n".encode("utf-16-be"))
    '1,2\\n'
    >>> decode(b"OSD.height [m]\\x00,\\xb0\\n")
    'OSD.height [m],°\\n'
    """
    for bom, encoding in _BOMS:
        if raw.startswith(bom):
            text = raw[len(bom):].decode(encoding.removesuffix("-sig"), errors="replace")
            break
    else:
        text = _decode_without_bom(raw)
    return text.replace("\x00", "").replace("\r\n", "\n").replace("\r", "\n")


def _decode_without_bom(raw: bytes) -> str:
    sample = raw[:4096]
    half = max(1, len(sample) // 2)
    even, odd = sample[0::2].count(0), sample[1::2].count(0)  # ASCII as UTF-16: NULs on one side only
    if odd > 0.4 * half and even < 0.05 * half:
        return raw.decode("utf-16-le", errors="replace")
    if even > 0.4 * half and odd < 0.05 * half:
        return raw.decode("utf-16-be", errors="replace")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("iso-8859-1")


#: The largest telemetry file read, bytes (a two-hour flight's DJI subtitles are about 10 MB, its
#: FlightReader log some 100 MB; the text is held as code points, four bytes a character).
MAX_TELEMETRY_BYTES = 512 * 1024**2


def read_bytes(path: Path) -> bytes:
    """The bytes of a telemetry file, refusing a missing one or one too large to be a flight's log."""
    if not path.is_file():
        raise InputError(path, "no such telemetry file" if not path.is_dir() else "is a folder, not a telemetry file")
    size = path.stat().st_size
    if size > MAX_TELEMETRY_BYTES:
        raise InputError(path, f"is {size / 1024**2:.0f} MB; a telemetry file is at most "
                               f"{MAX_TELEMETRY_BYTES // 1024**2} MB")
    return path.read_bytes()


def read_text(path: Path) -> str:
    """The decoded text of ``path`` (see :func:`decode`).

    Raises:
        InputError: when there is no such file, it is too large, or it holds nothing but white space.
    """
    text = decode(read_bytes(path))
    if not text.strip():
        raise InputError(path, "empty file")
    return text


def codepoints(text: str) -> np.ndarray:
    """(len(text),) uint32 code points of ``text``, for vectorised looks at its characters."""
    return np.frombuffer(text.encode("utf-32-le"), dtype=np.uint32)


def line_starts(text: str | np.ndarray) -> np.ndarray:
    """Offsets at which the lines of ``text`` (or of its :func:`codepoints`) start, for :func:`line_at`."""
    codes = codepoints(text) if isinstance(text, str) else text
    return np.concatenate([[0], np.flatnonzero(codes == 10) + 1])


def line_at(starts: np.ndarray, offsets: np.ndarray | Sequence[int]) -> np.ndarray:
    """1-based line numbers of character ``offsets``, given the :func:`line_starts` of the text.

    >>> line_at(line_starts("a\\nbb\\nc"), [0, 2, 3, 5]).tolist()
    [1, 2, 2, 3]
    """
    return np.searchsorted(starts, np.asarray(offsets), side="right").astype(np.int64)


def to_floats(values: Sequence[str], lines: np.ndarray, path: Path, what: str) -> np.ndarray:
    """``values`` as float64, in one vectorised conversion; the first bad one is an error naming its line.

    Args:
        values: the numbers as written (surrounding white space allowed).
        lines: (N,) 1-based file line of each value.
        path: the file, for the error.
        what: what the value is (``"latitude"``, ``"column 'alt_m'"``), for the error.

    Raises:
        InputError: a value that is not a number, or is NaN or infinite.

    >>> to_floats(["1.5", " 2"], np.array([3, 4]), Path("t.csv"), "latitude").tolist()
    [1.5, 2.0]
    >>> to_floats(["1.5", "n/a"], np.array([3, 4]), Path("t.csv"), "latitude")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: t.csv:4: latitude is 'n/a', not a number
    """
    try:
        out = np.array(values, dtype=np.float64)
    except ValueError:
        for value, line in zip(values, lines, strict=True):
            try:
                float(value)
            except ValueError:
                raise InputError(path, f"{what} is {value.strip()!r}, not a number", line=int(line)) from None
        raise  # unreachable: numpy refused a value that float() accepts
    bad = np.flatnonzero(~np.isfinite(out))
    if len(bad):
        kind = "NaN" if np.isnan(out[bad[0]]) else "infinite"
        raise InputError(path, f"{what} is {kind}", line=int(lines[bad[0]]))
    return out


def decimal_step(values: Sequence[str]) -> float:
    """The step the written digits allow: ``10**-d`` for the median number ``d`` of decimals.

    The median, not the minimum: full-precision writers (Python's ``repr``) drop trailing zeros, so a
    few values of a full-precision file have few decimals, while quantised writers (DJI's ``%.4f``)
    give every value the same count.

    >>> decimal_step(["52.4064", "52.4065", "52.4066"])
    0.0001
    >>> decimal_step(["52.40640011931358", "52.4064", "52.406400125988355"])
    1e-14
    """
    arr = np.char.strip(np.asarray(values, dtype=str))
    if len(arr) == 0:
        return 1e-15
    lower = np.char.lower(arr)
    exponent = np.char.find(lower, "e") >= 0
    dot = np.char.find(arr, ".")
    decimals = np.where(dot >= 0, np.char.str_len(arr) - dot - 1, 0)
    decimals = np.where(exponent, 15, np.minimum(decimals, 15))
    return float(10.0 ** -int(np.median(decimals)))


def csv_table(text: str, path: Path, skip: int = 0) -> tuple[list[str], list[list[str]], np.ndarray]:
    """Header (names stripped), data rows and the (R,) 1-based line of each row of a CSV text.

    Blank rows are dropped; a row with a different number of fields than the header is an error.
    ``skip`` lines before the header are ignored (FlightReader's ``sep=,``).

    Raises:
        InputError: no header, or a row of the wrong length.
    """
    reader = csv.reader(io.StringIO(text))
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    for row in reader:
        if reader.line_num <= skip or not any(cell.strip() for cell in row):
            continue
        if header is None:
            header = [cell.strip() for cell in row]
            continue
        if len(row) != len(header):
            raise InputError(path, f"{len(row)} fields, the header has {len(header)}", line=reader.line_num)
        rows.append(row)
        lines.append(reader.line_num)
    if header is None:
        raise InputError(path, "empty file")
    return header, rows, np.asarray(lines, dtype=np.int64)
