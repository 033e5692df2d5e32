"""An image's size from its header, without decoding it: checking a folder of frames before a run.

Decoding every frame of a ten-thousand-frame folder to check it would take as long as a good part of
the run; reading the few bytes of each header that give the size takes about a second. PNG, JPEG
and BMP are read here (what frame folders hold); other formats return None and are decoded.
"""

from __future__ import annotations

import struct
from pathlib import Path

#: JPEG start-of-frame markers (baseline, progressive, lossless, arithmetic): they carry the size.
_SOF = frozenset({0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF})
#: Markers without a length field.
_STANDALONE = frozenset({0x01, *range(0xD0, 0xD9)})
#: How far into a JPEG to look for its size (EXIF thumbnails come first and can be large).
_JPEG_SEARCH_BYTES = 1 << 20


def image_size(path: str | Path) -> tuple[int, int] | None:
    """(width, height) of a PNG, JPEG or BMP file from its header; None when the file is none of these
    (or its header is damaged: the decoder then says what is wrong).

    >>> import tempfile, cv2, numpy as np
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = cv2.imwrite(f"{d}/a.jpg", np.zeros((6, 10, 3), np.uint8)), cv2.imwrite(f"{d}/a.png", np.zeros((3, 4)))
    ...     image_size(f"{d}/a.jpg"), image_size(f"{d}/a.png")
    ((10, 6), (4, 3))
    """
    with open(path, "rb") as fh:
        head = fh.read(32)
        if head.startswith(b"\x89PNG\r\n\x1a\n") and head[12:16] == b"IHDR" and len(head) >= 24:
            width, height = struct.unpack(">II", head[16:24])
            return _positive(width, height)
        if head.startswith(b"BM") and len(head) >= 26:
            if struct.unpack("<I", head[14:18])[0] == 12:
                width, height = struct.unpack("<HH", head[18:22])
            else:
                width, height = struct.unpack("<ii", head[18:26])
            return _positive(width, abs(height))
        if head.startswith(b"\xff\xd8"):
            fh.seek(0)
            return _jpeg_size(fh.read(_JPEG_SEARCH_BYTES))
    return None


def _positive(width: int, height: int) -> tuple[int, int] | None:
    return (width, height) if width > 0 and height > 0 else None


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    """Walk the JPEG's marker segments up to the first start-of-frame, which holds the size."""
    at = 2
    while at + 4 <= len(data):
        if data[at] != 0xFF:
            return None
        marker = data[at + 1]
        if marker == 0xFF:  # fill byte
            at += 1
            continue
        if marker in _STANDALONE:
            at += 2
            continue
        length = struct.unpack(">H", data[at + 2:at + 4])[0]
        if marker in _SOF:
            if at + 9 > len(data):
                return None
            height, width = struct.unpack(">HH", data[at + 5:at + 9])
            return _positive(width, height)
        if length < 2:
            return None
        at += 2 + length
    return None
