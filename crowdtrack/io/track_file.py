"""The tracks file a run writes as it goes: MOT rows of each frame's confirmed tracks.

Rows are 20 x 20 boxes around the points (the datasets' convention, which the evaluation reads
back), one frame at a time, each frame's rows handed to the system in one unbuffered write, so that
an interrupted run keeps every frame it finished.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import BinaryIO

import numpy as np

from crowdtrack.errors import InputError
from crowdtrack.io.mot import format_mot_lines
from crowdtrack.types import MotTable, TrackedPoints


def mot_lines(points: TrackedPoints) -> str:
    """MOT rows (20 x 20 boxes around the points) for one frame's output.

    The visibility column carries the track's state: 1 where a detection was matched in this
    frame, 0 where the track is shown coasting at its prediction (the evaluation ignores it).
    """
    table = MotTable.from_points(np.full(len(points), points.frame), points.id, points.xy, points.score)
    return "".join(format_mot_lines(table, visibility=~points.coasting))


class TrackFileWriter:
    """Appends each frame's tracks to a MOT file, one write per frame, so that the file holds whole frames.

    ``write`` returns the file's length after the frame: a checkpoint records it, and a resumed run
    opens the file with ``keep_bytes`` to cut away what was written after the checkpoint and go on
    from there.

    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "tracks.txt")
    >>> with TrackFileWriter(path) as out:
    ...     out.write(TrackedPoints(1, np.array([7]), np.array([[10.0, 20.0]]), np.array([0.9]), np.array([False])))
    35
    >>> open(path).read()
    '1,7,0.0,10.0,20.0,20.0,0.9,-1,1,-1\\n'
    """

    def __init__(self, path: str | Path, keep_bytes: int = 0) -> None:
        self.path = Path(path)
        self.keep_bytes = keep_bytes
        self._file: BinaryIO | None = None
        self._length = 0

    def __enter__(self) -> TrackFileWriter:
        if self.keep_bytes:
            if not self.path.is_file() or self.path.stat().st_size < self.keep_bytes:
                raise InputError(self.path, f"holds fewer than the {self.keep_bytes} bytes the checkpoint counts; "
                                            "it was changed after the run: start again with --overwrite")
            self._file = self.path.open("r+b", buffering=0)
            self._file.truncate(self.keep_bytes)
            self._file.seek(self.keep_bytes)
        else:
            self._file = self.path.open("wb", buffering=0)
        self._length = self.keep_bytes
        return self

    def write(self, points: TrackedPoints) -> int:
        """One frame's rows; returns the file's length in bytes after them."""
        assert self._file is not None, "use TrackFileWriter as a context manager"
        data = memoryview(mot_lines(points).encode("utf-8"))
        while data:  # an unbuffered write may take less than it was given
            done = self._file.write(data)
            data = data[done or 0:]
        self._length = self._file.tell()
        return self._length

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
