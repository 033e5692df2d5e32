"""``crowdtrack annotate``'s job: its checks, the layout a save writes (read back by the training
reader), taking up an earlier annotation, the page written for ``--no-serve``, and the server's
refusals. The page itself, clicked in Chromium, is in tests/viz/test_annotate_browser.py."""

from __future__ import annotations

import http.client
import json
import socket
import threading
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.mot import read_mot
from crowdtrack.io.sequences import read_seqinfo
from crowdtrack.io.training_data import read_labelled_frames, read_rgb
from crowdtrack.io.video import read_frames
from crowdtrack.io.weights import load_localiser
from crowdtrack.jobs.annotate import AnnotationSession, FrameSet, annotate, choose_frames, save_points
from crowdtrack.viz.annotate_page import TOKEN_HEADER

FRAMES = 20  # the clip's length
SHOWN = 10  # frames annotated


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``crowdtrack sim --preset tiny --frames 20``: its video."""
    from crowdtrack.jobs.simulate import simulate

    return simulate("tiny", tmp_path_factory.mktemp("clip"), frames=FRAMES) / "tiny.mp4"


@pytest.fixture(scope="module")
def prepared(clip: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[AnnotationSession]:
    """One annotation of the clip, with the server bound but not serving (the localiser runs once)."""
    with annotate(clip, tmp_path_factory.mktemp("annotations"), frames=SHOWN) as session:
        yield session


def elsewhere(frames: FrameSet, root: Path) -> FrameSet:
    """The same frames, saving under ``root`` (a test's own folder)."""
    return replace(frames, folder=root / frames.name)


# ---- choosing the frames ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("count", "n", "want"), [
    pytest.param(20, 4, [3, 8, 13, 18], id="middles-of-four-fifths"),  # parts of 5 frames: 1-5, 6-10, ...
    pytest.param(20, 10, [2, 4, 6, 8, 10, 12, 14, 16, 18, 20], id="every-second"),
    pytest.param(5, 5, [1, 2, 3, 4, 5], id="all"),
    pytest.param(7, 1, [4], id="one-the-middle"),
    pytest.param(10, 3, [2, 6, 9], id="uneven"),  # floor((2i + 1) * 10 / 6) + 1 = 1+1, 5+1, 8+1
])
def test_choose_frames_exact(count: int, n: int, want: list[int]) -> None:
    assert choose_frames(count, n).tolist() == want


@given(st.integers(1, 10**7), st.integers(1, 500))
def test_choose_frames_spreads_distinct_frames_over_the_video(count: int, n: int) -> None:
    n = min(n, count)
    chosen = choose_frames(count, n)
    assert len(chosen) == n and chosen[0] >= 1 and chosen[-1] <= count
    assert np.all(np.diff(chosen) >= 1)  # increasing: never one frame twice
    assert np.all(np.abs(np.diff(chosen) - count / n) <= 1)  # evenly spaced, to the frame


# ---- checks: refused before any work, nothing left behind ------------------------------------------------------------


@pytest.fixture
def listening() -> Iterator[int]:
    """A port some other program listens on."""
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        yield other.getsockname()[1]


BAD = [
    pytest.param(ConfigError, "--frames", {"frames": 0}, id="frames-zero"),
    pytest.param(ConfigError, "--frames", {"frames": -3}, id="frames-negative"),
    pytest.param(ConfigError, "--frames", {"frames": FRAMES + 1}, id="frames-beyond-the-video"),
    pytest.param(ConfigError, "--port", {"port": 70000}, id="port-out-of-range"),
    pytest.param(ConfigError, "--port", {"port": -1}, id="port-negative"),
    pytest.param(InputError, "nope.mp4", {"video": "{t}/nope.mp4"}, id="video-missing"),
    pytest.param(InputError, "notes.mp4", {"video": "{t}/notes.mp4"}, id="video-is-text"),
    pytest.param(InputError, "empty", {"video": "{t}/empty"}, id="video-empty-folder"),
    pytest.param(InputError, "not a stream", {"video": "rtsp://127.0.0.1:9/live"}, id="video-a-stream"),
    pytest.param(InputError, "a-file", {"out": "{t}/a-file"}, id="out-is-a-file"),
    pytest.param(InputError, "a-file", {"out": "{t}/a-file/out"}, id="out-under-a-file"),
    pytest.param(InputError, "crowdtrack-annotate", {"out": "/proc/crowdtrack-annotate"}, id="out-uncreatable"),
    pytest.param(InputError, "nope.pt", {"weights": "{t}/nope.pt"}, id="weights-missing"),
    pytest.param(InputError, "bad.pt", {"weights": "{t}/bad.pt"}, id="weights-not-weights"),
]


@pytest.mark.parametrize(("kind", "names", "changes"), BAD)
def test_bad_input_is_refused_before_any_work(kind: type[Exception], names: str, changes: dict[str, object],
                                              clip: Path, tmp_path: Path) -> None:
    (tmp_path / "notes.mp4").write_text("hello\n")
    (tmp_path / "empty").mkdir()
    (tmp_path / "a-file").write_text("x")
    (tmp_path / "bad.pt").write_text("not weights\n")
    args: dict[str, object] = {"video": clip, "out": tmp_path / "out", "frames": SHOWN, "port": 0}
    args.update({k: v.format(t=tmp_path) if isinstance(v, str) else v for k, v in changes.items()})
    done: list[int] = []
    with pytest.raises(kind, match=names.replace(".", r"\.")):
        annotate(args.pop("video"), args.pop("out"), progress=lambda k, n: done.append(k), **args)  # type: ignore[arg-type]
    assert done == []  # not one frame read or localised
    assert not (tmp_path / "out").exists()


def test_a_port_in_use_is_refused_before_any_work(clip: Path, tmp_path: Path, listening: int) -> None:
    done: list[int] = []
    with pytest.raises(ConfigError, match=f"--port: cannot listen on 127.0.0.1:{listening}"):
        annotate(clip, tmp_path / "out", port=listening, progress=lambda k, n: done.append(k))
    assert done == [] and not (tmp_path / "out").exists()


def test_a_folder_of_other_files_is_not_overwritten(clip: Path, tmp_path: Path) -> None:
    (tmp_path / "out" / "tiny").mkdir(parents=True)
    (tmp_path / "out" / "tiny" / "notes.txt").write_text("mine\n")
    with pytest.raises(InputError, match="did not write"):
        annotate(clip, tmp_path / "out", serve=False)
    assert sorted(p.name for p in (tmp_path / "out" / "tiny").iterdir()) == ["notes.txt"]


def test_an_earlier_annotation_of_other_frames_is_not_overwritten(prepared: AnnotationSession,
                                                                   tmp_path: Path) -> None:
    frames = elsewhere(prepared.frames, tmp_path / "out")
    save_points(frames, frames.points)
    before = (frames.folder / "gt" / "gt.txt").read_bytes()
    with pytest.raises(InputError, match="earlier annotation of other frames"):
        annotate(prepared.frames.source, tmp_path / "out", frames=SHOWN - 1, serve=False)
    assert (frames.folder / "gt" / "gt.txt").read_bytes() == before


def test_the_source_folder_is_not_saved_over(clip: Path, tmp_path: Path) -> None:
    """Annotating a MOT sequence folder (its img1/ frames) into its own parent would overwrite them."""
    seq = tmp_path / "tiny"
    (seq / "img1").mkdir(parents=True)
    for k, rgb in enumerate(read_frames(clip), start=1):
        cv2.imwrite(str(seq / "img1" / f"{k:06d}.jpg"), rgb[..., ::-1])
    with pytest.raises(InputError, match="is where"):
        annotate(seq, tmp_path, frames=3, serve=False)


# ---- what a save writes ----------------------------------------------------------------------------------------------


def test_the_frames_are_the_chosen_ones_prefilled_by_the_localiser(prepared: AnnotationSession, clip: Path) -> None:
    frames = prepared.frames
    assert frames.source_frames == tuple(choose_frames(FRAMES, SHOWN).tolist()) == (2, 4, 6, 8, 10, 12, 14, 16, 18, 20)
    assert (frames.width, frames.height, frames.fps, frames.frame_count) == (320, 180, 25.0, FRAMES)
    localiser = load_localiser(None)
    video = list(read_frames(clip))
    for k, points in zip(frames.source_frames, frames.points, strict=True):
        want = localiser(np.ascontiguousarray(video[k - 1][..., ::-1]))[0][:, :2]
        np.testing.assert_array_equal(points, want)
    assert sum(len(p) for p in frames.points) > 10 * SHOWN  # the shipped weights find people on a sim clip


def test_saved_points_read_back_through_the_training_reader(prepared: AnnotationSession, clip: Path,
                                                            tmp_path: Path) -> None:
    frames = elsewhere(prepared.frames, tmp_path / "data")
    rng = np.random.default_rng(4)
    points = [np.column_stack([rng.uniform(0, 320, n), rng.uniform(0, 180, n)]) for n in range(SHOWN)]  # 0..9 heads
    assert save_points(frames, points) == tmp_path / "data" / "tiny"
    labelled = read_labelled_frames(tmp_path / "data")
    assert labelled.names == [f"tiny/{k:06d}.jpg" for k in range(1, SHOWN + 1)]
    for got, want in zip(labelled.points, points, strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    gt = read_mot(frames.folder / "gt" / "gt.txt")
    assert np.all(gt.box[:, 2:] == 20) and np.all(gt.conf == 1)
    for k in range(1, SHOWN + 1):
        assert gt.id[gt.frame == k].tolist() == list(range(1, k))  # ids 1..k in frame k + 1 (0..9 heads)
    info = read_seqinfo(frames.folder / "seqinfo.ini")
    assert (info.name, info.length, info.width, info.height, info.frame_rate) == ("tiny", SHOWN, 320, 180, 25.0)
    provenance = json.loads((frames.folder / "frames.json").read_text())
    assert [f["source_frame"] for f in provenance["frames"]] == list(frames.source_frames)
    assert [f["image"] for f in provenance["frames"]] == [f"{k:06d}.jpg" for k in range(1, SHOWN + 1)]
    assert provenance["source"] == str(clip.resolve())
    video = list(read_frames(clip))
    for i, k in enumerate(frames.source_frames):
        image = read_rgb(frames.folder / "img1" / f"{i + 1:06d}.jpg")
        assert image.shape == (180, 320, 3)
        assert np.abs(image.astype(int) - video[k - 1]).mean() < 3  # the source frame, JPEG quality 95


def test_saving_again_replaces_the_files_whole(prepared: AnnotationSession, tmp_path: Path) -> None:
    frames = elsewhere(prepared.frames, tmp_path / "data")
    save_points(frames, frames.points)
    fewer = [p[:1] for p in frames.points]
    save_points(frames, fewer)
    labelled = read_labelled_frames(tmp_path / "data")
    assert [len(p) for p in labelled.points] == [1] * SHOWN
    held = sorted(str(p.relative_to(frames.folder)) for p in frames.folder.rglob("*"))
    assert held == sorted(["frames.json", "seqinfo.ini", "gt", "gt/gt.txt", "img1",
                           *(f"img1/{k:06d}.jpg" for k in range(1, SHOWN + 1))])  # no temporary file left


def test_save_refuses_points_of_the_wrong_shape(prepared: AnnotationSession, tmp_path: Path) -> None:
    frames = elsewhere(prepared.frames, tmp_path / "data")
    with pytest.raises(InputError, match="one \\(k, 2\\) array per frame"):
        save_points(frames, frames.points[:-1])
    with pytest.raises(InputError, match="one \\(k, 2\\) array per frame"):
        save_points(frames, [np.zeros((2, 3))] * SHOWN)
    assert not (tmp_path / "data").exists()


def test_a_second_run_starts_from_the_saved_points(prepared: AnnotationSession, tmp_path: Path) -> None:
    out = tmp_path / "data"
    frames = elsewhere(prepared.frames, out)
    mine = [p[::2] + 0.25 for p in frames.points]
    save_points(frames, mine)
    with annotate(frames.source, out, frames=SHOWN) as again:
        assert again.frames.prefill == "the points saved in gt.txt before"
        for got, want in zip(again.frames.points, mine, strict=True):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_no_serve_writes_the_frames_and_the_page_but_no_labels(clip: Path, tmp_path: Path) -> None:
    with annotate(clip, tmp_path / "data", frames=3, serve=False) as session:
        assert session.url is None and session.page == tmp_path / "data" / "tiny" / "annotate.html"
        page = session.page.read_text()
        assert "img1/000001.jpg" in page and '"mode":"file"' in page
        with pytest.raises(RuntimeError, match="nothing to serve"):
            session.serve_forever()
    folder = tmp_path / "data" / "tiny"
    assert sorted(p.name for p in (folder / "img1").iterdir()) == ["000001.jpg", "000002.jpg", "000003.jpg"]
    assert not (folder / "gt").exists()  # the user's downloaded gt.txt goes there: nothing unchecked meanwhile
    with pytest.raises(InputError, match="gt.txt"):
        read_labelled_frames(tmp_path / "data")


def test_a_video_shorter_than_its_index_says_is_chosen_from_again(tmp_path: Path) -> None:
    """A cut MP4 whose index (written first, as phones do) lists 20 frames but holds 5: the frames
    are chosen again from the 5 there are, in a second reading."""
    from tests.cli.bad_inputs import faststart_truncated_video

    video = Path(faststart_truncated_video(tmp_path))
    with annotate(video, tmp_path / "data", frames=4, serve=False) as session:
        assert session.frames.frame_count == 5
        assert session.frames.source_frames == (1, 2, 4, 5) == tuple(choose_frames(5, 4).tolist())
    with pytest.raises(ConfigError, match="at most the 5 frames"):
        annotate(video, tmp_path / "more", frames=6, serve=False)


def test_a_folder_of_frames_is_read_like_a_video(tmp_path: Path) -> None:
    (tmp_path / "shots").mkdir()
    for k in range(1, 8):
        cv2.imwrite(str(tmp_path / "shots" / f"img_{k}.png"), np.full((64, 96, 3), 30 * k, np.uint8))
    with annotate(tmp_path / "shots", tmp_path / "data", frames=2, serve=False) as session:
        assert session.frames.source_frames == (2, 6) and session.frames.name == "shots"
    assert read_rgb(tmp_path / "data" / "shots" / "img1" / "000002.jpg")[0, 0, 0] == pytest.approx(180, abs=2)


# ---- the server ----------------------------------------------------------------------------------------------------


class Served:
    """The prepared session's server running in a thread, for one test."""

    def __init__(self, session: AnnotationSession) -> None:
        self.session = session
        self.thread = threading.Thread(target=session.serve_forever, daemon=True)
        self.thread.start()

    def request(self, method: str, path: str, body: bytes | None = None, headers: dict[str, str] | None = None
                ) -> tuple[int, bytes]:
        connection = http.client.HTTPConnection("127.0.0.1", self.session.server.port, timeout=10)  # type: ignore[union-attr]
        try:
            connection.request(method, path, body=body, headers=headers or {})
            response = connection.getresponse()
            return response.status, response.read()
        finally:
            connection.close()

    def stop(self) -> None:
        self.session.shutdown()
        self.thread.join(timeout=10)
        assert not self.thread.is_alive()


@pytest.fixture(scope="module")
def served(clip: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    """A session of two frames served from a thread for the module's tests (saving to its own folder)."""
    with annotate(clip, tmp_path_factory.mktemp("served") / "data", frames=2) as session:
        running = Served(session)
        yield running
        running.stop()


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()} \
        if folder.exists() else {}


def test_the_server_shows_the_page_and_the_frames(served: Served) -> None:
    status, page = served.request("GET", "/")
    assert status == 200 and served.session.server.token.encode() in page  # type: ignore[union-attr]
    status, image = served.request("GET", "/frames/000002.jpg")
    assert status == 200 and image == served.session.frames.jpegs[1]
    assert served.request("GET", "/frames/000003.jpg")[0] == 404
    assert served.request("GET", "/frames/../seqinfo.ini")[0] == 404


def test_the_server_saves_a_good_request(served: Served) -> None:
    token = served.session.server.token  # type: ignore[union-attr]
    body = json.dumps({"frames": [[[10.5, 20.25], [300, 170]], []]}).encode()
    status, answer = served.request("POST", "/save", body, {TOKEN_HEADER: token, "Content-Type": "application/json"})
    assert status == 200, answer
    folder = served.session.frames.folder
    assert json.loads(answer) == {"folder": str(folder), "frames": 2, "points": 2}
    labelled = read_labelled_frames(folder.parent)
    np.testing.assert_allclose(labelled.points[0], [[10.5, 20.25], [300, 170]], atol=1e-9)
    assert labelled.points[1].shape == (0, 2)


@pytest.mark.parametrize(("token", "host", "body", "status", "said"), [
    pytest.param(None, None, b'{"frames": [[], []]}', 403, "token", id="no-token"),
    pytest.param("guess", None, b'{"frames": [[], []]}', 403, "token", id="wrong-token"),
    pytest.param("right", "evil.example:80", b'{"frames": [[], []]}', 421, "host", id="rebound-host"),
    pytest.param("right", None, b'{"frames": [[]]}', 400, "2 lists", id="one-frame-short"),
    pytest.param("right", None, b'{"frames": [[[1, 2, 3]], []]}', 400, "frame 1, point 1", id="three-numbers"),
    pytest.param("right", None, b'{"frames": [[], [[400, 2]]]}', 400, "not on the 320 x 180 image",
                 id="off-the-image"),
    pytest.param("right", None, b'{"frames": [[], [[NaN, 2]]]}', 400, "frame 2, point 1", id="nan"),
    pytest.param("right", None, b"not json", 400, "not JSON", id="not-json"),
])
def test_the_server_refuses_a_bad_save_and_writes_nothing(served: Served, token: str | None,
                                                          host: str | None, body: bytes, status: int,
                                                          said: str) -> None:
    headers = {"Content-Type": "application/json"}
    if token is not None:
        headers[TOKEN_HEADER] = served.session.server.token if token == "right" else token  # type: ignore[union-attr]
    if host is not None:
        headers["Host"] = host
    before = snapshot(served.session.frames.folder)
    got, answer = served.request("POST", "/save", body, headers)
    assert got == status and said in json.loads(answer)["error"], answer
    assert snapshot(served.session.frames.folder) == before


def test_the_port_is_free_again_once_closed(clip: Path, tmp_path: Path) -> None:
    with annotate(clip, tmp_path / "data", frames=1) as session:
        running = Served(session)
        port = session.server.port  # type: ignore[union-attr]
        assert running.request("GET", "/")[0] == 200
        running.stop()
    with socket.socket() as again:
        # as a server binds (http.server does): a connection of the closed server left in TIME_WAIT
        # does not hold the port then, a socket still listening on it would
        again.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        again.bind(("127.0.0.1", port))  # released: binding it again works
