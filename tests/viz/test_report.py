"""The report page without a browser: what is inlined, the embedded JSON, and the video it plays."""

from __future__ import annotations

import json
import math
import re
from contextlib import nullcontext as does_not_raise
from pathlib import Path

import av
import cv2
import numpy as np
import pytest

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.video import VideoWriter
from crowdtrack.viz import ReportConfig, ensure_h264, write_report
from crowdtrack.viz.report import prepare_data

ORIGIN = {"lat": 52.4064, "lon": 16.9252}
M_PER_DEG_LAT = 6378137 * math.pi / 180
M_PER_DEG_LON = M_PER_DEG_LAT * math.cos(math.radians(ORIGIN["lat"]))
#: (track, first frame, last frame, start east m, start north m, velocity east m/s, velocity north m/s):
#: at frame 10 tracks 1 and 2 are in view, at 25 all three, at 40 tracks 1 and 3.
TRACKS = ((1, 1, 50, -10.0, 0.0, 1.2, 0.0), (2, 1, 30, 5.0, -12.0, 0.0, 1.0), (3, 20, 50, 12.0, 10.0, -0.8, -0.6))


def lonlat(east: float, north: float) -> list[float]:
    """WGS84 [lon, lat] of a point east/north of ORIGIN, m."""
    return [ORIGIN["lon"] + east / M_PER_DEG_LON, ORIGIN["lat"] + north / M_PER_DEG_LAT]


def rect(east: float, north: float, half_e: float, half_n: float) -> list[list[float]]:
    """A closed counter-clockwise rectangle ring around (east, north)."""
    corners = [(-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)]
    return [lonlat(east + se * half_e, north + sn * half_n) for se, sn in corners]


def synthetic_points(tracks=TRACKS, fps: float = 10.0) -> dict[str, list]:
    """Points of straight walks, sorted by frame then track."""
    rows = []
    for track, first, last, e0, n0, ve, vn in tracks:
        for frame in range(first, last + 1):
            t = (frame - first) / fps
            rows.append((frame, track, *lonlat(e0 + ve * t, n0 + vn * t), math.hypot(ve, vn)))
    rows.sort()
    return {k: [r[i] for r in rows] for i, k in enumerate(("frame", "track", "lon", "lat", "speed_mps"))}


def synthetic_data(num_frames: int = 50, fps: float = 10.0, **meta: object) -> dict:
    """A small report with every layer: a drone drifting east over three walkers, a line and a zone."""
    points = synthetic_points(fps=fps)
    frames = np.asarray(points["frame"])
    drone_east = [0.1 * k for k in range(1, num_frames + 1)]
    return {
        "meta": {"title": "synthetic", "fps": fps, "num_frames": num_frames, "width": 64, "height": 48,
                 "start_utc": "2026-01-01T12:00:00Z", "origin": ORIGIN, "assumed": ["heading_deg"],
                 "tile_url": None, "tile_attribution": None, "video": None, "unique_count": 3, **meta},
        "drone": {"lon": [lonlat(e, 0)[0] for e in drone_east], "lat": [lonlat(e, 0)[1] for e in drone_east],
                  "alt_m": [50.0] * num_frames, "heading_deg": [30.0] * num_frames},
        "footprints": {"frames": list(range(1, num_frames + 1, 5)),
                       "rings": [rect(drone_east[k - 1], 0, 25, 18) for k in range(1, num_frames + 1, 5)]},
        "points": points,
        "counts": {"per_frame": [int((frames == k).sum()) for k in range(1, num_frames + 1)]},
        "density": {"cell_m": 5.0, "max": 0.08, "cells": [
            {"ring": rect(e, n, 2.5, 2.5), "persons_per_m2": 0.02 * ((i + j) % 5), "observed_s": 4.0}
            for i, e in enumerate(range(-10, 15, 5)) for j, n in enumerate(range(-10, 15, 5))]},
        "flow": [{"from": lonlat(e, -5), "to": lonlat(e + 3, -3), "speed_mps": 1.0} for e in (-10, 0, 10)],
        "lines": [{"name": "gate A", "coords": [lonlat(0, -15), lonlat(0, 15)], "in": 2, "out": 1,
                   "observed_fraction": 0.9, "bin_s": 2.0, "bins": {"start_s": [0, 2], "in": [1, 1], "out": [0, 1]}}],
        "zones": [{"name": "square", "ring": rect(8, 8, 6, 6), "unique_visitors": 1, "mean_dwell_s": 2.5,
                   "occupancy": [int(20 <= k <= 30) for k in range(1, num_frames + 1)]}],
        "speed_hist": {"edges": [0.0, 0.5, 1.0, 1.5, 2.0], "counts": [0, 0, 76, 20]},
    }


def embedded(page: Path) -> dict:
    """The JSON inside the page's report-data element, parsed back."""
    text = page.read_text(encoding="utf-8")
    match = re.search(r'<script type="application/json" id="report-data">(.*?)</script>', text, re.DOTALL)
    assert match is not None
    return json.loads(match.group(1))


def test_page_loads_nothing_from_the_network(tmp_path: Path) -> None:
    text = write_report(tmp_path, synthetic_data()).read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]*\ssrc=", text)  # every script inlined
    assert not re.search(r"<link[^>]*href=[\"']?https?:", text)
    assert not re.search(r"url\(\s*[\"']?https?:|@import", text)
    assert "sourceMappingURL" not in text
    assert "Leaflet 1.9.4" in text


def test_embedded_json_reads_back(tmp_path: Path) -> None:
    data = synthetic_data()
    back = embedded(write_report(tmp_path, data))
    assert back["points"]["track"] == data["points"]["track"]
    np.testing.assert_allclose(back["points"]["lon"], data["points"]["lon"], atol=1e-7)
    assert back["lines"] == data["lines"] and back["zones"] == data["zones"]
    assert back["meta"]["title"] == "synthetic"  # the default title gives way to meta.title
    assert back["view"] == {"trail_s": 2.0, "canvas_above": 300}


def test_a_script_end_tag_in_the_title_cannot_break_the_page(tmp_path: Path) -> None:
    title = "</script><script>alert(1)</script> & <!--"
    page = write_report(tmp_path, synthetic_data(), title=title)
    text = page.read_text(encoding="utf-8")
    assert text.count("</script>") == 3  # the data, Leaflet and the page's script: nothing else ends one
    assert "<title>&lt;/script&gt;&lt;script&gt;alert(1)&lt;/script&gt; &amp; &lt;!--</title>" in text
    assert embedded(page)["meta"]["title"] == title


def test_non_finite_numbers_become_null(tmp_path: Path) -> None:
    data = synthetic_data()
    data["drone"]["heading_deg"][3] = float("nan")
    data["points"]["speed_mps"][0] = float("inf")
    back = embedded(write_report(tmp_path, data))
    assert back["drone"]["heading_deg"][3] is None and back["points"]["speed_mps"][0] is None
    assert data["drone"]["heading_deg"][3] != data["drone"]["heading_deg"][3]  # the caller's data is unchanged


def test_points_are_sorted_by_frame_then_track() -> None:
    points = {"frame": np.array([2, 1, 1]), "track": np.array([5, 9, 4]), "lon": [1.0, 2.0, 3.0],
              "lat": [4.0, 5.0, 6.0], "speed_mps": [0.1, 0.2, 0.3]}
    out = prepare_data({**synthetic_data(), "points": points}, ReportConfig())["points"]
    assert (out["frame"], out["track"], out["lon"]) == ([1, 1, 2], [4, 9, 5], [3.0, 2.0, 1.0])


def _broken(change: str) -> dict:
    data = synthetic_data()
    if change == "missing":
        del data["counts"]
    elif change == "fps":
        data["meta"]["fps"] = 0
    elif change == "lengths":
        data["points"]["lon"] = data["points"]["lon"][:-1]
    elif change == "frame range":
        data["points"]["frame"][-1] = 51
    elif change == "duplicate":
        data["points"]["track"][1] = data["points"]["track"][0]
    return data


@pytest.mark.parametrize(("change", "expectation"), [
    pytest.param("none", does_not_raise(), id="valid"),
    pytest.param("missing", pytest.raises(InputError, match="missing counts"), id="missing-part"),
    pytest.param("fps", pytest.raises(InputError, match="meta.fps"), id="zero-fps"),
    pytest.param("lengths", pytest.raises(InputError, match="differ in length"), id="ragged-points"),
    pytest.param("frame range", pytest.raises(InputError, match="outside 1..50"), id="frame-past-the-end"),
    pytest.param("duplicate", pytest.raises(InputError, match="two points in the same frame"), id="duplicate"),
])
def test_bad_data_is_refused(change: str, expectation) -> None:
    with expectation:
        prepare_data(_broken(change), ReportConfig())


def test_config_ranges() -> None:
    with pytest.raises(ConfigError, match="trail_s"):
        ReportConfig(trail_s=-1)


def _frames(count: int, width: int, height: int) -> list[np.ndarray]:
    """Frames whose grey level climbs, so that each is different."""
    return [np.full((height, width, 3), 8 * i % 256, np.uint8) for i in range(count)]


def _codec(path: Path) -> tuple[str, int, int, int]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        count = sum(1 for _ in container.decode(stream))
        return stream.codec_context.name, stream.codec_context.width, stream.codec_context.height, count


def test_h264_is_copied(tmp_path: Path) -> None:
    src = tmp_path / "clip.mp4"
    with VideoWriter(src, 64, 48, 10.0) as writer:
        for frame in _frames(10, 64, 48):
            writer.write(frame)
    out = ensure_h264(src, tmp_path / "video.mp4")
    assert out.read_bytes() == src.read_bytes()
    assert ensure_h264(out, out) == out  # in place: nothing to do


def test_mpeg4_is_transcoded_to_h264(tmp_path: Path) -> None:
    src = tmp_path / "clip.avi"
    with av.open(str(src), "w") as container:
        stream = container.add_stream("mpeg4", rate=10)
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        for rgb in _frames(12, 64, 48):
            for packet in stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    assert _codec(src)[0] == "mpeg4"
    out = ensure_h264(src, tmp_path / "video.mp4")
    assert _codec(out) == ("h264", 64, 48, 12)
    assert not list(tmp_path.glob(".*part*"))


def test_frames_folder_is_encoded_with_even_size(tmp_path: Path) -> None:
    folder = tmp_path / "sequence"
    folder.mkdir()
    for i, frame in enumerate(_frames(11, 33, 25), start=1):
        cv2.imwrite(str(folder / f"img{i}.png"), frame)  # img10 sorts after img9 by number
    out = ensure_h264(folder, tmp_path / "video.mp4", fps=10.0)
    assert _codec(out) == ("h264", 32, 24, 11)


@pytest.mark.parametrize(("make", "problem"), [
    pytest.param(lambda p: p.write_text("not a video"), "FFmpeg", id="text-file"),
    pytest.param(lambda p: p.mkdir(), "no frames", id="empty-folder"),
])
def test_unreadable_video_is_refused(tmp_path: Path, make, problem: str) -> None:
    src = tmp_path / "clip.mp4"
    make(src)
    with pytest.raises(InputError, match=problem):
        ensure_h264(src, tmp_path / "video.mp4")


def test_report_with_video_writes_it_beside_the_page(tmp_path: Path) -> None:
    src = tmp_path / "clip.mp4"
    with VideoWriter(src, 64, 48, 10.0) as writer:
        for frame in _frames(5, 64, 48):
            writer.write(frame)
    page = write_report(tmp_path / "report", synthetic_data(), src)
    assert (page.parent / "video.mp4").is_file()
    assert embedded(page)["meta"]["video"] == "video.mp4"


def test_a_background_image_is_embedded_and_checked(tmp_path: Path) -> None:
    import cv2

    from crowdtrack.viz import raster_layer

    png = tmp_path / "ortho.png"
    cv2.imwrite(str(png), np.full((8, 8, 3), 200, np.uint8))
    layer = raster_layer(png, (52.40, 16.92, 52.41, 16.93))
    assert layer["image"].startswith("data:image/png;base64,") and layer["bounds"] == [[52.40, 16.92], [52.41, 16.93]]
    (tmp_path / "fake.png").write_text("not an image")
    for path, bounds, problem in [(tmp_path / "none.png", (0, 0, 1, 1), "no such"),
                                  (tmp_path / "fake.png", (0, 0, 1, 1), "not a PNG"),
                                  (png, (1, 0, 0, 1), "south < north"),
                                  (tmp_path / "x.tif", (0, 0, 1, 1), "no such")]:
        with pytest.raises(InputError, match=problem):
            raster_layer(path, bounds)
