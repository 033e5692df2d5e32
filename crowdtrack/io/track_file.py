"""The tracks file a run writes as it goes: MOT rows of each frame's confirmed tracks.

Rows are 20 x 20 boxes around the points (the datasets' convention, which the evaluation reads
back), one frame at a time, flushed after each so that an interrupted run keeps every frame it
finished.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import TextIO

import numpy as np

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
    """Appends each frame's tracks to a MOT file and flushes, so the file always ends on a whole frame.

    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "tracks.txt")
    >>> with TrackFileWriter(path) as out:
    ...     out.write(TrackedPoints(1, np.array([7]), np.array([[10.0, 20.0]]), np.array([0.9]), np.array([False])))
    >>> open(path).read()
    '1,7,0.0,10.0,20.0,20.0,0.9,-1,1,-1\\n'
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: TextIO | None = None

    def __enter__(self) -> TrackFileWriter:
        self._file = self.path.open("w", encoding="utf-8")
        return self

    def write(self, points: TrackedPoints) -> None:
        """One frame's rows, flushed."""
        assert self._file is not None, "use TrackFileWriter as a context manager"
        self._file.write(mot_lines(points))
        self._file.flush()

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
