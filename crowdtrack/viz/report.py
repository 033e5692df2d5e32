"""The crowd-monitoring report: one self-contained HTML page, the video left and the map right.

Everything the page needs is inside the one file: Leaflet 1.9.4 (vendored under ``static/leaflet``,
BSD-2), the page's script and style, and the data as ``<script type="application/json">``. A page
opened from disk (``file://``) cannot ``fetch()`` files beside it, and a closed network cannot reach a
CDN, so inlining is what makes the report work offline. No request leaves the machine unless the data
names a tile URL. The only file beside the page is the video, ``video.mp4``, in H.264: Chromium plays
no HEVC, which many DJI drones record.

The data layout (``meta``, ``drone``, ``footprints``, ``points``, ``counts``, ``density``, ``flow``,
``lines``, ``zones``, ``speed_hist``; WGS84 ``[lon, lat]``, 1-based frames) is described in
:func:`write_report`. A counting line's "in" side is the left of the line drawn from its first point to
its second, as seen on a north-up map; the page draws an arrow into that side.
"""

from __future__ import annotations

import html
import json
import math
import re
import shutil
import string
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from crowdtrack.errors import InputError, require

STATIC = Path(__file__).parent / "static"
DEFAULT_TITLE = "crowdtrack report"
VIDEO_NAME = "video.mp4"
PAGE_NAME = "report.html"
_REQUIRED = ("meta", "drone", "footprints", "points", "counts")
_OPTIONAL_NULL = ("density", "flow", "speed_hist")
_OPTIONAL_LIST = ("lines", "zones")
_POINT_FIELDS = ("frame", "track", "lon", "lat", "speed_mps")
_META_DEFAULTS: dict[str, Any] = {"start_utc": None, "assumed": [], "tile_url": None, "tile_attribution": None,
                                  "video": None, "unique_count": None, "origin": None, "raster": None}
#: Pixel formats of H.264 that Chromium decodes; High 10 or 4:2:2/4:4:4 streams are transcoded.
_PLAYABLE_PIX_FMTS = ("yuv420p", "yuvj420p")


@dataclass(frozen=True, slots=True)
class ReportConfig:
    """How the page draws people.

    Attributes:
        trail_s: length of each person's trail, s: 2 s shows the walking direction without clutter.
        canvas_above: people are drawn on one ``<canvas>`` when the busiest frame holds more points
            than this; below it SVG keeps one DOM node per marker, which tests can count but which
            slows down beyond a few hundred.
        decimals: decimals of the points' lon/lat kept in the page (7: about 1 cm), which keeps a
            page of a million points near 40 MB instead of 70.
    """

    trail_s: float = 2.0
    canvas_above: int = 300
    decimals: int = 7

    def __post_init__(self) -> None:
        require(self, ["trail_s", "canvas_above"], lambda v: v >= 0, ">= 0")
        require(self, ["decimals"], lambda v: 1 <= v <= 15, "in [1, 15]")


def write_report(out_dir: Path, data: dict, video: Path | None = None, *, title: str = DEFAULT_TITLE,
                 config: ReportConfig | None = None) -> Path:
    """Writes out_dir/report.html (and out_dir/video.mp4 when video is given) and returns the page's path.

    Args:
        out_dir: folder of the report; made when missing.
        data: ``meta`` (``fps``, ``num_frames``, ``origin`` {lat, lon}, and optionally ``title``,
            ``width``, ``height``, ``start_utc``, ``assumed``, ``tile_url``, ``tile_attribution``,
            ``video``, ``unique_count``, and ``raster``, a local background picture as
            :func:`raster_layer` makes it), ``drone`` (per-frame ``lon``, ``lat``, ``alt_m``,
            ``heading_deg``), ``footprints`` (``frames``, ``rings``), ``points`` (parallel
            ``frame``, ``track``, ``lon``, ``lat``, ``speed_mps``), ``counts`` (``per_frame``), and
            the optional ``density``, ``flow``, ``lines``, ``zones``, ``speed_hist``. Arrays may be
            lists or numpy arrays; non-finite numbers become ``null``. ``data`` itself is not changed.
        video: the clip the tracks come from (a video file, or a folder of numbered frames encoded at
            ``meta.fps``); written beside the page as H.264 by :func:`ensure_h264`. Without it
            ``meta.video`` is kept as given (a file the caller put beside the page, or null).
        title: the page's title; left at its default, ``meta.title`` is used when present.
        config: how people are drawn (:class:`ReportConfig`).

    Raises:
        InputError: when ``data`` lacks a required part, the points are inconsistent, or the video
            cannot be read.

    >>> import tempfile
    >>> data = {"meta": {"fps": 10.0, "num_frames": 2, "origin": {"lat": 52.4, "lon": 16.9}},
    ...         "drone": {"lon": [16.9, 16.9], "lat": [52.4, 52.4], "alt_m": [50, 50], "heading_deg": [0, 0]},
    ...         "footprints": {"frames": [], "rings": []}, "counts": {"per_frame": [1, 0]},
    ...         "points": {"frame": [1], "track": [7], "lon": [16.9], "lat": [52.4], "speed_mps": [0.0]}}
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     page = write_report(Path(tmp), data)
    ...     (page.name, 'id="report-data"' in page.read_text())
    ('report.html', True)
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(out_dir, "the report folder is a file; name a folder")
    page_data = prepare_data(data, config or ReportConfig())
    out_dir.mkdir(parents=True, exist_ok=True)
    if video is not None:
        ensure_h264(Path(video), out_dir / VIDEO_NAME, fps=page_data["meta"]["fps"])
        page_data["meta"]["video"] = VIDEO_NAME
    page_title = title if title != DEFAULT_TITLE else str(page_data["meta"].get("title") or title)
    page_data["meta"]["title"] = page_title
    page = out_dir / PAGE_NAME
    page.write_text(render_page(page_data, page_title), encoding="utf-8")
    return page


#: The largest background picture embedded in a report (base64 in the page: a third larger).
MAX_RASTER_BYTES = 64 * 1024**2


def raster_layer(image: Path, bounds: tuple[float, float, float, float]) -> dict[str, Any]:
    """``meta.raster`` for a north-up PNG or JPEG of the ground (an orthophoto, a map export) spanning
    ``bounds`` = (south, west, north, east) in degrees: embedded as a ``data:`` URL, so the page stays
    one offline file.

    Raises:
        InputError: a missing file, not a PNG or JPEG, or bounds out of order or range.
    """
    import base64

    kinds = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}
    image = Path(image)
    if not image.is_file():
        raise InputError(image, "no such background image")
    if image.suffix.lower() not in kinds:
        raise InputError(image, "the background image must be a PNG or JPEG (north up)")
    if image.stat().st_size > MAX_RASTER_BYTES:
        raise InputError(image, f"is {image.stat().st_size / 1024**2:.0f} MB; the background image is embedded in "
                                f"the page, so at most {MAX_RASTER_BYTES // 1024**2} MB")
    data = image.read_bytes()
    if not data.startswith((b"\x89PNG", b"\xff\xd8")):
        raise InputError(image, "not a PNG or JPEG file (its first bytes say otherwise)")
    south, west, north, east = bounds
    if not (-90 <= south < north <= 90 and -180 <= west < east <= 180):
        raise InputError(image, f"bounds must be south < north in [-90, 90], west < east in [-180, 180], got {bounds}")
    uri = f"data:{kinds[image.suffix.lower()]};base64,{base64.b64encode(data).decode('ascii')}"
    return {"image": uri, "bounds": [[south, west], [north, east]]}


def prepare_data(data: dict, config: ReportConfig) -> dict[str, Any]:
    """The page's copy of ``data``: checked, optional parts filled in, points sorted and rounded.

    The page's script indexes the points by frame assuming they are sorted by frame then track, so
    the order is made sure of here, once, with numpy, rather than in every browser.

    >>> d = prepare_data({"meta": {"fps": 25, "num_frames": 1, "origin": {"lat": 0, "lon": 0}}, "drone": {},
    ...                   "footprints": {}, "counts": {}, "points": {k: [] for k in _POINT_FIELDS}}, ReportConfig())
    >>> d["lines"], d["density"], d["view"]
    ([], None, {'trail_s': 2.0, 'canvas_above': 300})
    """
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise InputError("report data", f"missing {', '.join(missing)} (see write_report's docstring)")
    meta = _meta(data["meta"])
    out: dict[str, Any] = {k: data[k] for k in _REQUIRED}
    out.update({k: data.get(k) for k in _OPTIONAL_NULL})
    out.update({k: list(data.get(k) or []) for k in _OPTIONAL_LIST})
    out["meta"] = meta
    out["points"] = _points(data["points"], meta["num_frames"], config.decimals)
    out["view"] = {"trail_s": config.trail_s, "canvas_above": config.canvas_above}
    return out


def _meta(meta: dict) -> dict[str, Any]:
    out = {**_META_DEFAULTS, **meta}
    fps, frames = out.get("fps"), out.get("num_frames")
    if not isinstance(fps, int | float) or not math.isfinite(fps) or fps <= 0:
        raise InputError("report data", f"meta.fps must be a positive number, got {fps!r}")
    if not isinstance(frames, int | np.integer) or frames < 1:
        raise InputError("report data", f"meta.num_frames must be a positive integer, got {frames!r}")
    origin = out["origin"]
    if not isinstance(origin, dict) or not {"lat", "lon"} <= origin.keys():
        raise InputError("report data", "meta.origin must be {'lat': ..., 'lon': ...} (the local metre grid's origin)")
    out["fps"], out["num_frames"], out["assumed"] = float(fps), int(frames), list(out["assumed"] or [])
    if not out.get("metres_per_degree"):  # the page's local plane, on WGS84 (the page has no geodesy)
        from crowdtrack.geo.georef import metres_per_degree

        out["metres_per_degree"] = list(metres_per_degree(float(origin["lat"])))
    return out


def _points(points: dict, num_frames: int, decimals: int) -> dict[str, list]:
    """The points as lists sorted by (frame, track), lon/lat rounded, a non-finite speed as null."""
    missing = [k for k in _POINT_FIELDS if k not in points]
    if missing:
        raise InputError("report data", f"points lacks {', '.join(missing)}")
    cols = {k: np.asarray(points[k]) for k in _POINT_FIELDS}
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        raise InputError("report data", f"the points' arrays differ in length: {lengths}")
    frame, track = cols["frame"].astype(np.int64), cols["track"].astype(np.int64)
    lon, lat = cols["lon"].astype(float), cols["lat"].astype(float)
    if len(frame) and (frame.min() < 1 or frame.max() > num_frames):
        raise InputError("report data", f"point frames {frame.min()}..{frame.max()} outside 1..{num_frames}")
    if not (np.isfinite(lon).all() and np.isfinite(lat).all()):
        raise InputError("report data", "every point needs a finite lon and lat")
    order = np.lexsort((track, frame))
    frame, track, lon, lat = frame[order], track[order], lon[order], lat[order]
    if np.any((np.diff(frame) == 0) & (np.diff(track) == 0)):
        raise InputError("report data", "a track has two points in the same frame")
    speed = cols["speed_mps"].astype(float)[order]
    speed_list = np.where(np.isfinite(speed), speed.round(3), None).tolist()
    return {"frame": frame.tolist(), "track": track.tolist(), "lon": lon.round(decimals).tolist(),
            "lat": lat.round(decimals).tolist(), "speed_mps": speed_list}


def embed_json(data: Any) -> str:
    """``data`` as JSON that can sit inside ``<script>``: every ``<`` is written ``\\u003c``.

    Only ``</script>`` (or ``<!--``) could end or confuse the element early, and ``<`` appears in JSON
    only inside strings, where ``\\u003c`` reads back the same. NaN and infinities, which JSON lacks
    (``JSON.parse`` rejects them), become ``null``; numpy arrays become lists.

    >>> embed_json({"title": "</script><b>", "x": float("nan")})
    '{"title":"\\\\u003c/script>\\\\u003cb>","x":null}'
    """
    try:
        text = json.dumps(data, separators=(",", ":"), allow_nan=False, default=_plain)
    except ValueError:  # a NaN or infinity somewhere: walk the data once more replacing them
        text = json.dumps(_nulls(data), separators=(",", ":"), allow_nan=False, default=_plain)
    return text.replace("<", "\\u003c")


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} cannot be written into the report's JSON")


def _nulls(value: Any) -> Any:
    if isinstance(value, np.ndarray | np.generic):
        value = value.tolist()
    if isinstance(value, dict):
        return {k: _nulls(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_nulls(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def render_page(data: dict[str, Any], title: str) -> str:
    """The page's HTML: the template with the style, the scripts and the data inlined.

    >>> page = render_page({"meta": {"title": "a < b"}}, "a < b")
    >>> "<title>a &lt; b</title>" in page, page.count("</script>")
    (True, 3)
    """
    template = string.Template((STATIC / "report.html").read_text(encoding="utf-8"))
    return template.substitute(
        title=html.escape(title),
        leaflet_css=(STATIC / "leaflet" / "leaflet.css").read_text(encoding="utf-8"),
        report_css=(STATIC / "report.css").read_text(encoding="utf-8"),
        leaflet_js=_inline_script(STATIC / "leaflet" / "leaflet.js"),
        report_js=_inline_script(STATIC / "report.js"),
        data=embed_json(data),
    )


def _inline_script(path: Path) -> str:
    """A script's text for an inline ``<script>``, without its source-map comment (the map is not
    shipped, and developer tools would request it)."""
    text = re.sub(r"^//# sourceMappingURL=.*$", "", path.read_text(encoding="utf-8"), flags=re.MULTILINE)
    if "</script" in text.lower():
        raise ValueError(f"{path} contains '</script', which would end the inline script early")
    return text


def ensure_h264(src: Path, dst: Path, *, fps: float = 25.0) -> Path:
    """dst as H.264 MP4 that Chromium plays: copied when src already is H.264 in MP4/MOV (check the codec
    with PyAV), transcoded otherwise with PyAV's libx264, yuv420p, even dimensions (HEVC/H.265 from DJI
    does not play in Chromium). Also accepts a folder of numbered JPEG/PNG frames (DroneCrowd ships
    sequences so) and encodes them at ``fps``.

    A transcoded video keeps the source's frame rate and frame count (audio is dropped), so frame
    ``k`` of the tracks stays at ``(k - 1) / fps`` s. An odd width or height loses its last column or
    row. The file is written under a temporary name first, so ``src`` may be ``dst``.

    Raises:
        InputError: when src is missing, holds no video stream, or no frame of it can be decoded.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     ensure_h264(Path(tmp) / "missing.mp4", Path(tmp) / "video.mp4")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: ...missing.mp4: no such video file or frames folder
    """
    src, dst = Path(src), Path(dst)
    if src.is_dir():
        from crowdtrack.io.source import open_source  # the tracker's own frame order and checks

        _encode((rgb for _, rgb in open_source(src)), dst, fps, src)
    elif not src.is_file():
        raise InputError(src, "no such video file or frames folder")
    elif _plays_in_chromium(src):
        if not dst.exists() or not src.samefile(dst):
            shutil.copyfile(src, dst)
    else:
        _transcode(src, dst)
    return dst


def video_codec(path: Path) -> tuple[str, str, str]:
    """(codec, pixel format, container format) of a file's first video stream, as FFmpeg names them.

    Raises:
        InputError: when the file is no video FFmpeg reads, or has no video stream.

    >>> import tempfile
    >>> from crowdtrack.io.video import VideoWriter
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     with VideoWriter(Path(tmp) / "a.mp4", 16, 16, 10.0) as writer:
    ...         writer.write(np.zeros((16, 16, 3), np.uint8))
    ...     video_codec(Path(tmp) / "a.mp4")
    ('h264', 'yuv420p', 'mov,mp4,m4a,3gp,3g2,mj2')
    """
    import av

    try:
        with av.open(str(path)) as container:
            if not container.streams.video:
                raise InputError(path, "no video stream in the file")
            context = container.streams.video[0].codec_context
            return context.name, str(context.pix_fmt), container.format.name
    except av.error.FFmpegError as err:
        raise InputError(path, f"not a video FFmpeg can read ({err})") from err


def _plays_in_chromium(path: Path) -> bool:
    codec, pix_fmt, container = video_codec(path)
    return codec == "h264" and pix_fmt in _PLAYABLE_PIX_FMTS and "mp4" in container.split(",")


def _transcode(src: Path, dst: Path) -> None:
    import av

    try:
        with av.open(str(src)) as container:
            stream = container.streams.video[0]
            fps = float(stream.average_rate or stream.guessed_rate or 25)
            frames = (frame.to_ndarray(format="rgb24") for frame in container.decode(stream))
            _encode(frames, dst, fps, src)
    except av.error.FFmpegError as err:
        raise InputError(src, f"the video could not be decoded ({err})") from err


def _encode(frames: Iterator[np.ndarray], dst: Path, fps: float, source: Path) -> None:
    """Frames (RGB, all one size) to dst through crowdtrack's H.264 writer, via a temporary file."""
    from crowdtrack.io.video import VideoWriter

    first = next(frames, None)
    if first is None:
        raise InputError(source, "no frame could be decoded")
    shape = first.shape
    height, width = shape[0] // 2 * 2, shape[1] // 2 * 2  # yuv420p halves both sizes, so both must be even
    part = dst.with_name(f".{dst.stem}.part{dst.suffix or '.mp4'}")  # the suffix tells PyAV the container
    try:
        with VideoWriter(part, width, height, fps) as writer:
            writer.write(first[:height, :width])
            for index, frame in enumerate(frames, start=2):
                if frame.shape != shape:
                    raise InputError(source, f"frame {index} is {frame.shape[1]} x {frame.shape[0]}, the first "
                                             f"{shape[1]} x {shape[0]}; all frames must have one size")
                writer.write(frame[:height, :width])
        part.replace(dst)
    finally:
        part.unlink(missing_ok=True)  # only left when writing failed
