"""What native libraries print: FFmpeg's and OpenCV's messages kept off the user's terminal.

FFmpeg (inside OpenCV's video reader) and OpenCV itself write their diagnostics straight to file
descriptor 2 (``moov atom not found``, ``error while decoding MB 3 4``, ``[ WARN:0@0.1] ...``), past
Python's ``sys.stderr``, so that they reach the terminal before crowdtrack's own one-line message,
or instead of it. Their log levels can be set only before the library first starts (an environment
variable read once per process), which a library cannot promise; so around each native call that
may talk, :class:`NativeStderr` points descriptor 2 at a temporary file and back. The text is kept:
it is how a damaged video is recognised (the decoder says so only there), and its first line makes
the error message more specific.

The redirection is process-wide while it lasts, so it is only used around calls on the thread that
owns the terminal's output (a live stream's reader thread is left alone).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from types import TracebackType

#: FFmpeg's prefix of a message, ``[mov,mp4,m4a,3gp,3g2,mj2 @ 0x55d0c0a3e940] ``, and OpenCV's
#: ``[ WARN:0@0.031] global cap_ffmpeg_impl.hpp (1234) open ``.
_PREFIX = re.compile(r"^\s*(\[[^\]]*@\s*0x[0-9a-f]+\]\s*"
                     r"|\[\s*(WARN|ERROR|INFO)[^\]]*\]\s*(global\s+\S+\s+(\(\d+\)\s+)?\S*\s*)?)", re.IGNORECASE)


class NativeStderr:
    """Descriptor 2 redirected into a temporary file while the ``with`` block runs (re-entrant use is
    not supported; use one instance per reader and enter it around each call).

    Attributes:
        calls_with_output: how many ``with`` blocks native code wrote something in.
        first_message: the first line written, without FFmpeg's or OpenCV's prefix.
    """

    def __init__(self) -> None:
        self._file = tempfile.TemporaryFile()
        self._saved: int | None = None
        self.calls_with_output = 0
        self.first_message = ""

    def __enter__(self) -> NativeStderr:
        sys.stderr.flush()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        assert self._saved is not None
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._saved = None
        size = os.fstat(self._file.fileno()).st_size
        if size:
            self.calls_with_output += 1
            if not self.first_message:
                self._file.seek(0)
                self.first_message = first_line(self._file.read(4096).decode("utf-8", errors="replace"))
            self._file.seek(0)
            self._file.truncate()

    def close(self) -> None:
        """Remove the temporary file."""
        self._file.close()


def first_line(text: str) -> str:
    """The first non-empty line of a library's output, without its ``[... @ 0x...]`` prefix.

    >>> first_line("[mov,mp4,m4a,3gp,3g2,mj2 @ 0x5630a6531940] moov atom not found\\n")
    'moov atom not found'
    >>> first_line("[ WARN:0@0.033] global loadsave.cpp:279 findDecoder imread_('x'): can't open/read file\\n")
    "imread_('x'): can't open/read file"
    """
    for line in text.splitlines():
        line = _PREFIX.sub("", line).strip()
        if line:
            return line[:160]
    return ""
