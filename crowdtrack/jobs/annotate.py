"""``crowdtrack annotate``: a few frames of the user's own video, pre-filled with the localiser's points,
put right in the browser and saved as training data for ``crowdtrack train localiser``.

What a save writes (``DIR/<seq>/``, the MOT training layout that
:func:`~crowdtrack.io.training_data.read_labelled_frames` reads; ``<seq>`` is the video's stem)::

    img1/000001.jpg ...   the chosen frames, renumbered 1..N, full resolution, JPEG quality 95
    gt/gt.txt             one row per head: a 20 x 20 box centred on the point, conf 1, ids 1..k per frame
    seqinfo.ini           seqLength N, imWidth, imHeight, frameRate (the video's), name
    frames.json           provenance: the video, and which of its frames each image is

Each file is written whole (a temporary file renamed over it), ``gt.txt`` last, so saving again
replaces them and a reader never sees half a file. Frames are the middles of N equal parts of the
video (:func:`choose_frames`), so they spread over the whole flight and differ from run to run
only when N does.

A sequence folder left by an earlier ``crowdtrack annotate`` of the same frames is taken up again:
its saved ``gt.txt`` pre-fills the page instead of the localiser, so work is never lost to a
second run. A folder that holds anything else (another video's frames, other files) is refused
rather than overwritten.

Without a server (``--no-serve``) the images, ``seqinfo.ini``, ``frames.json`` and the page
``annotate.html`` are written at once; the page, opened from disk, cannot write files, so its Save
downloads ``gt.txt``, which the user moves to ``DIR/<seq>/gt/gt.txt``.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.mot import format_mot_lines, read_mot
from crowdtrack.io.outputs import check_output_folder, write_json
from crowdtrack.io.source import FrameSource, open_source
from crowdtrack.types import MotTable
from crowdtrack.viz.annotate_page import AnnotationServer, PageContent, render_page

#: Frames shown when ``--frames`` is not given: enough to adapt the localiser to a new look.
DEFAULT_FRAMES = 10
JPEG_QUALITY = 95
PAGE_NAME = "annotate.html"
PROVENANCE_NAME = "frames.json"
#: Side of the box written around each point, px (DroneCrowd's and UP-COUNT-TRACK's 20 x 20).
BOX_PX = 20.0

#: Called with (frames done, frames in all) while the frames are read and localised.
Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class FrameSet:
    """The frames being annotated and the points they start with.

    Attributes:
        name: the sequence's name (the video's stem).
        folder: where saves go, ``DIR/<name>``.
        source: the video file or frame folder.
        fps: the video's frame rate (``seqinfo.ini``'s frameRate).
        frame_count: frames in the video.
        source_frames: the 1-based frame of the video each image is.
        width, height: the frames' size, px.
        jpegs: each frame as JPEG bytes (what the page shows and a save writes).
        points: each frame's starting (k, 2) points, x, y in px.
        prefill: where the starting points come from, for the user.
    """

    name: str
    folder: Path
    source: Path
    fps: float
    frame_count: int
    source_frames: tuple[int, ...]
    width: int
    height: int
    jpegs: tuple[bytes, ...]
    points: tuple[np.ndarray, ...]
    prefill: str

    @property
    def image_names(self) -> list[str]:
        """``000001.jpg`` ... for the frames in order."""
        return [f"{k:06d}.jpg" for k in range(1, len(self.jpegs) + 1)]


def choose_frames(count: int, n: int) -> np.ndarray:
    """The 1-based frame numbers of ``n`` frames spread evenly over ``count``: the middle frame of each
    of ``n`` equal parts (never two alike, and all of them when ``n == count``).

    >>> choose_frames(20, 4).tolist(), choose_frames(3, 3).tolist()
    ([3, 8, 13, 18], [1, 2, 3])
    """
    i = np.arange(n, dtype=np.int64)
    return (2 * i + 1) * count // (2 * n) + 1


@dataclass(eq=False)
class AnnotationSession:
    """A prepared annotation: the frames, and the bound server (or the page written for ``--no-serve``).

    Use it as a context manager, or call :meth:`close`: it releases the port.
    """

    frames: FrameSet
    server: AnnotationServer | None = None
    page: Path | None = None

    @property
    def url(self) -> str | None:
        """The page's address when served."""
        return self.server.url if self.server is not None else None

    def serve_forever(self) -> None:
        """Serve the page until :meth:`shutdown` (from another thread) or Ctrl+C."""
        if self.server is None:
            raise RuntimeError("this session wrote a page (serve=False); there is nothing to serve")
        self.server.serve_forever()

    def shutdown(self) -> None:
        """Stop :meth:`serve_forever` running in another thread."""
        if self.server is not None:
            self.server.shutdown()

    def close(self) -> None:
        """Release the port."""
        if self.server is not None:
            self.server.close()

    def __enter__(self) -> AnnotationSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def annotate(video: str | Path, out: str | Path, *, frames: int = DEFAULT_FRAMES, weights: str | Path | None = None,
             port: int = 0, serve: bool = True, progress: Progress | None = None,
             log: Callable[[str], None] | None = None) -> AnnotationSession:
    """Prepare ``frames`` frames of ``video`` for annotation in the browser (see the module docstring).

    Every input is checked before the slow part (reading and localising the frames), and nothing is
    written before the user saves (or, with ``serve=False``, before the checks pass).

    Args:
        video: a video file or a folder of numbered frames.
        out: the training folder; saves go to ``out/<video stem>/``.
        frames: frames to annotate, 1 to the frames the video has.
        weights: the localiser that pre-fills the points (None: the shipped DOT-lite).
        port: port on 127.0.0.1 (0: any free one).
        serve: bind the server (run :meth:`AnnotationSession.serve_forever`); False writes
            ``out/<seq>/annotate.html`` and the frames instead.
        progress: called with (frames done, frames in all).
        log: told of each save.

    Returns:
        The session: its ``url`` (served) or ``page`` (written).

    Raises:
        ConfigError: ``frames`` below 1 or above the video's frames, a port out of range or in use.
        InputError: a missing or unreadable video, bad weights, an output folder that cannot be
            written or holds something else, an unreadable earlier ``gt.txt``.
    """
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise ConfigError("--frames", f"must be a whole number >= 1, got {frames}")
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ConfigError("--port", f"must be a port number in [0, 65535] (0: any free port), got {port}")
    if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*://", str(video)):
        raise InputError(video, "annotate reads a video file or a folder of frames, not a stream")
    video, out = Path(video), Path(out)
    check_output_folder(out, "--out")
    source = open_source(video)
    count = source.frame_count or _count_frames(video)
    chosen = _choose(count, frames, video)
    folder = out / source.name
    _check_not_the_source(folder, video)
    saved = _earlier_points(folder, chosen, count)
    _check_writable(folder)
    localiser = _localiser(weights)  # loaded even when saved points pre-fill the page: bad weights are refused
    server = _bind(port) if serve else None
    with ExitStack() as on_failure:
        if server is not None:
            on_failure.callback(server.close)
        frame_set = _read(video, source, folder, count, chosen, localiser, saved, weights, progress)
        on_failure.pop_all()
    session = AnnotationSession(frame_set, server)
    if server is not None:
        images = dict(zip(frame_set.image_names, frame_set.jpegs, strict=True))
        server.publish(PageContent(_page_data(frame_set, "frames/"), images, lambda pts: _saved(frame_set, pts, log)))
    else:
        session.page = write_offline(frame_set)
    return session


def save_points(frames: FrameSet, points: Sequence[np.ndarray]) -> Path:
    """Write ``frames`` with ``points`` (one (k, 2) array of x, y px per frame) in the training layout
    of the module docstring; returns the sequence folder.

    Raises:
        InputError: when ``points`` does not hold one (k, 2) array per frame.
        OSError: when a file cannot be written (the earlier files stay whole).
    """
    if len(points) != len(frames.jpegs) or any(np.ndim(p) != 2 or np.shape(p)[1] != 2 for p in points):
        raise InputError("points", f"expected one (k, 2) array per frame, {len(frames.jpegs)} in all")
    _write_frames(frames)
    xy = np.concatenate([np.asarray(p, np.float64).reshape(-1, 2) for p in points])
    frame = np.repeat(np.arange(1, len(points) + 1), [len(p) for p in points])
    ids = np.concatenate([np.arange(1, len(p) + 1) for p in points])
    table = MotTable.from_points(frame, ids, xy, np.ones(len(xy)), box_size=BOX_PX)
    gt = frames.folder / "gt"
    gt.mkdir(parents=True, exist_ok=True)
    _write_whole(gt / "gt.txt", "".join(format_mot_lines(table)).encode("utf-8"))
    return frames.folder


def write_offline(frames: FrameSet) -> Path:
    """The frames, ``seqinfo.ini``, ``frames.json`` and ``annotate.html`` (a page that works opened
    from disk, whose Save downloads ``gt.txt``); returns the page's path."""
    _write_frames(frames)
    page = frames.folder / PAGE_NAME
    _write_whole(page, render_page({**_page_data(frames, "img1/"), "mode": "file"}).encode("utf-8"))
    return page


# ---- checks ---------------------------------------------------------------------------------------------------------


def _count_frames(video: Path) -> int:
    """Frames in a video whose container does not say, by reading them."""
    return sum(1 for _ in open_source(video))


def _choose(count: int, n: int, video: Path) -> np.ndarray:
    if n > count:
        raise ConfigError("--frames", f"must be at most the {count} frames {video} has, got {n}")
    return choose_frames(count, n)


def _check_not_the_source(folder: Path, video: Path) -> None:
    """Refuse to save over the frames being read (a MOT sequence folder annotated into its own parent)."""
    here, there = folder.resolve(), video.resolve()
    if here == there or here in there.parents:
        raise InputError(folder, f"is where {video} is read from; name another --out")


def _check_writable(folder: Path) -> None:
    """Refuse a folder that cannot be written, by making (and removing) an empty folder in the deepest
    part of it that exists: permission bits say too little (root, read-only mounts, ``/proc``), and a
    refusal must come before the user's clicks, not at Save."""
    anchor = next(p for p in (folder, *folder.parents) if p.exists())
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".crowdtrack-", dir=anchor))
    except OSError as err:
        raise InputError(folder, f"cannot be written: no new file can be made in {anchor} "
                                 f"({err.strerror or err}) (--out)") from None


def _earlier_points(folder: Path, chosen: np.ndarray, count: int) -> list[np.ndarray] | None:
    """The points of an earlier annotation of the same frames (None: there is none, or no gt.txt yet).

    Raises:
        InputError: the folder holds something else, or an unreadable ``frames.json`` / ``gt.txt``.
    """
    if folder.exists() and not folder.is_dir():
        raise InputError(folder, "is a file; the sequence folder goes here (name another --out)")
    if not folder.is_dir() or not any(folder.iterdir()):
        return None
    provenance = folder / PROVENANCE_NAME
    if not provenance.is_file():
        raise InputError(folder, "holds files that crowdtrack annotate did not write (no frames.json); name another "
                                 "--out")
    try:
        doc = json.loads(provenance.read_text(encoding="utf-8"))
        earlier = [int(f["source_frame"]) for f in doc["frames"]]
        earlier_count = int(doc["frame_count"])
    except (UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
        raise InputError(provenance, f"not a frames.json crowdtrack annotate wrote ({err})") from None
    if earlier != chosen.tolist() or earlier_count != count:
        raise InputError(folder, f"holds an earlier annotation of other frames ({len(earlier)} of {earlier_count}); "
                                 "give the same --frames, name another --out, or remove the folder to start over")
    gt = folder / "gt" / "gt.txt"
    if not gt.is_file():
        return None
    table = read_mot(gt, num_frames=len(chosen), what="ground truth")
    table = table.take(table.conf > 0)
    return [table.xy[table.frame == k] for k in range(1, len(chosen) + 1)]


def _localiser(weights: str | Path | None) -> Any:
    from crowdtrack.io.weights import load_localiser

    return load_localiser(weights)


def _bind(port: int) -> AnnotationServer:
    try:
        return AnnotationServer(port)
    except OSError as err:
        raise ConfigError("--port", f"cannot listen on 127.0.0.1:{port} ({err.strerror or err}); give another port, "
                                    "or 0 for any free one") from None


# ---- reading the frames ---------------------------------------------------------------------------------------------


def _read(video: Path, source: FrameSource, folder: Path, count: int, chosen: np.ndarray, localiser: Any,
          saved: list[np.ndarray] | None, weights: str | Path | None, progress: Progress | None) -> FrameSet:
    """Decode, encode and localise the chosen frames (a second pass when the video held fewer frames
    than its container said)."""
    got = _decode(source, chosen, localiser if saved is None else None, progress)
    if isinstance(got, int):  # the video ended early at ``got`` frames
        chosen = _choose(got, len(chosen), video)
        count = got
        saved = _earlier_points(folder, chosen, count)
        got = _decode(open_source(video), chosen, localiser if saved is None else None, progress)
        if isinstance(got, int):
            raise InputError(video, f"held {count} frames at first reading and {got} at the second")
    jpegs, found, (height, width) = got
    if saved is not None:
        prefill = "the points saved in gt.txt before"
    else:
        prefill = f"the localiser ({'the shipped weights' if weights is None else weights})"
    return FrameSet(source.name, folder, video, source.fps, count, tuple(chosen.tolist()), width, height,
                    tuple(jpegs), tuple(saved if saved is not None else found), prefill)


def _decode(source: FrameSource, chosen: np.ndarray, localiser: Any, progress: Progress | None
            ) -> tuple[list[bytes], list[np.ndarray], tuple[int, int]] | int:
    """JPEG bytes and localised points of the chosen frames, and their (height, width); or the number
    of frames the source had when it ended before the last chosen one."""
    jpegs: list[bytes] = []
    found: list[np.ndarray] = []
    shape: tuple[int, int] | None = None
    wanted = set(chosen.tolist())
    last = 0
    for last, rgb in source:
        if last not in wanted:
            continue
        if shape is not None and rgb.shape[:2] != shape:
            raise InputError(source.name, f"frames of different sizes ({shape[1]} x {shape[0]} and {rgb.shape[1]} x "
                                          f"{rgb.shape[0]}); annotate one size at a time")
        shape = rgb.shape[:2]
        bgr = np.ascontiguousarray(rgb[..., ::-1])
        ok, encoded = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise InputError(source.name, f"frame {last} could not be encoded as JPEG")
        jpegs.append(encoded.tobytes())
        found.append(localiser(bgr)[0][:, :2].astype(np.float64) if localiser is not None else np.zeros((0, 2)))
        if progress is not None:
            progress(len(jpegs), len(chosen))
        if len(jpegs) == len(chosen):
            assert shape is not None
            return jpegs, found, (int(shape[0]), int(shape[1]))
    return last


# ---- writing --------------------------------------------------------------------------------------------------------


def _saved(frames: FrameSet, points: list[np.ndarray], log: Callable[[str], None] | None) -> dict[str, Any]:
    """Save one request's points; what the page is told."""
    folder = save_points(frames, points)
    total = int(sum(len(p) for p in points))
    if log is not None:
        log(f"saved {total} heads in {len(points)} frames to {folder}")
    return {"folder": str(folder), "frames": len(points), "points": total}


def _page_data(frames: FrameSet, prefix: str) -> dict[str, Any]:
    return {
        "name": frames.name, "width": frames.width, "height": frames.height, "folder": str(frames.folder),
        "prefill": frames.prefill,
        "frames": [{"image": prefix + name, "source_frame": k, "points": p.tolist()}
                   for name, k, p in zip(frames.image_names, frames.source_frames, frames.points, strict=True)],
    }


def _write_frames(frames: FrameSet) -> None:
    """The images, ``seqinfo.ini`` and ``frames.json`` of the layout (everything but ``gt.txt``)."""
    img1 = frames.folder / "img1"
    img1.mkdir(parents=True, exist_ok=True)
    for name, data in zip(frames.image_names, frames.jpegs, strict=True):
        _write_whole(img1 / name, data)
    info = (f"[Sequence]\nname={frames.name}\nimDir=img1\nframeRate={frames.fps:g}\nseqLength={len(frames.jpegs)}\n"
            f"imWidth={frames.width}\nimHeight={frames.height}\nimExt=.jpg\n")
    _write_whole(frames.folder / "seqinfo.ini", info.encode("utf-8"))
    write_json(frames.folder / PROVENANCE_NAME, {
        "source": str(frames.source.resolve()), "frame_count": frames.frame_count, "fps": frames.fps,
        "width": frames.width, "height": frames.height, "prefilled_by": frames.prefill,
        "frames": [{"image": name, "source_frame": k} for name, k in zip(frames.image_names, frames.source_frames,
                                                                          strict=True)],
    })


def _write_whole(path: Path, data: bytes) -> None:
    """``data`` to ``path`` whole or not at all: a hidden temporary file beside it, synced, renamed over it."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
