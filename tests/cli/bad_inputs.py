"""Small valid inputs for the bad-input test of the command line (``test_bad_inputs.py``), and the
helpers that write one bad thing next to them.

The valid inputs are built once per test session (:func:`build_world`): a 5-frame ``crowdtrack sim
--preset tiny`` clip (320 x 180 MP4, ground truth, telemetry, camera file), a ground-truth folder of
two 5-frame sequences made from it, perfect predictions and detections for it, and two 3-frame
``--images`` sequences for the training commands. Everything is tiny so that a case the CLI does
not refuse (today's failures) still finishes in a second or two.

A case's bad file goes into the case's own ``tmp_path`` (``t`` below), never into the shared world.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from typer.testing import CliRunner

from crowdtrack.cli.app import app

TELEMETRY_FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "telemetry"

#: A path no one can create, as root too: procfs refuses new files.
UNCREATABLE = "/proc/crowdtrack-bad-inputs"
#: A file that exists but refuses writing, as root too.
UNWRITABLE_FILE = "/proc/version"
#: A device on which every write fails (no space left).
FULL_DEVICE = "/dev/full"


@dataclass(frozen=True)
class World:
    """The shared valid inputs (read-only for the cases).

    Attributes:
        root: the session folder.
        clip: ``crowdtrack sim --preset tiny --frames 5`` output folder ``tiny/``.
        gt: ground-truth folder: ``tiny/`` and ``tiny2/`` (each seqinfo.ini and gt/gt.txt, 5 frames).
        pred: ``tiny.txt`` and ``tiny2.txt``, copies of the ground truth (predictions or detections).
        train: two ``crowdtrack sim --images`` sequences ``a/`` and ``b/`` (3 frames each).
    """

    root: Path
    clip: Path
    gt: Path
    pred: Path
    train: Path

    @property
    def video(self) -> Path:
        return self.clip / "tiny.mp4"

    @property
    def telemetry(self) -> Path:
        return self.clip / "telemetry.csv"

    @property
    def camera(self) -> Path:
        return self.clip / "camera.json"

    @property
    def gt_txt(self) -> Path:
        return self.clip / "gt" / "gt.txt"

    @property
    def seqinfo(self) -> Path:
        return self.clip / "seqinfo.ini"


def _cli(*argv: str) -> None:
    result = CliRunner().invoke(app, list(argv))
    if result.exit_code != 0:
        raise RuntimeError(f"building the bad-input fixtures: crowdtrack {' '.join(argv)} failed: "
                           f"{result.exception!r} {result.output}")


def build_world(root: Path) -> World:
    """Render and copy the valid inputs under ``root`` (about a second)."""
    _cli("sim", "--preset", "tiny", "--frames", "5", "--seed", "0", "--out", str(root / "sim"))
    clip = root / "sim" / "tiny"
    gt, pred = root / "gt", root / "pred"
    pred.mkdir()
    for name in ("tiny", "tiny2"):
        (gt / name / "gt").mkdir(parents=True)
        shutil.copy(clip / "seqinfo.ini", gt / name / "seqinfo.ini")
        shutil.copy(clip / "gt" / "gt.txt", gt / name / "gt" / "gt.txt")
        shutil.copy(clip / "gt" / "gt.txt", pred / f"{name}.txt")
    train = root / "train"
    for seed, name in ((0, "a"), (1, "b")):
        _cli("sim", "--preset", "tiny", "--frames", "3", "--seed", str(seed), "--name", name, "--images",
             "--out", str(train))
    return World(root, clip, gt, pred, train)


# ---- helpers that write one bad thing into a case folder ------------------------------------------------------


def refused(outcome: object, *names: str) -> str:
    """The one stderr line of a refusal (exit code 2, no traceback) that names every one of ``names``.

    ``outcome`` is a finished command (its ``code``, ``stdout`` and ``stderr``), as the refusal
    tests' runners return it.
    """
    code, stdout, stderr = outcome.code, outcome.stdout, outcome.stderr  # type: ignore[attr-defined]
    seen = f"exit {code}; stdout {stdout[-500:]!r}; stderr {stderr[-1000:]!r}"
    assert "Traceback" not in stderr + stdout, seen
    assert code == 2, seen
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("crowdtrack: error: "), seen
    for name in names:
        assert name in lines[0], f"{seen}; expected it to name {name}"
    return lines[0]


def write(path: Path, content: str | bytes) -> str:
    """Write ``content`` (text as UTF-8) to ``path``, making folders; returns the path as text."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return str(path)


def a_file(t: Path, name: str = "a-file") -> str:
    """An existing plain file (to give where a folder or a new file is expected)."""
    return write(t / name, "not a folder\n")


def gt_copy(w: World, t: Path, *, seqinfo: str | bytes | None = None, gt_txt: str | bytes | None = None,
            seq: str = "tiny2", drop: tuple[str, ...] = ()) -> str:
    """A copy of the ground-truth folder with sequence ``seq``'s seqinfo.ini and/or gt.txt replaced
    (``tiny2`` by default: the second sequence, so that a run that reads in order has done work
    before it meets the bad file), or files in ``drop`` (relative to the sequence) removed."""
    dst = t / "gt"
    shutil.copytree(w.gt, dst)
    if seqinfo is not None:
        write(dst / seq / "seqinfo.ini", seqinfo)
    if gt_txt is not None:
        write(dst / seq / "gt" / "gt.txt", gt_txt)
    for name in drop:
        (dst / seq / name).unlink()
    return str(dst)


def pred_copy(w: World, t: Path, content: str | bytes | None = None, *, name: str = "tiny2.txt",
              drop: tuple[str, ...] = (), folder: str = "pred") -> str:
    """A copy of the predictions (or detections) with ``name`` replaced by ``content``."""
    dst = t / folder
    shutil.copytree(w.pred, dst)
    for gone in drop:
        (dst / gone).unlink()
    if content is not None:
        write(dst / name, content)
    return str(dst)


def seqinfo(length: object = 5, *, extra: str = "", width: object = 320, height: object = 180,
            rate: object = 25) -> str:
    """A seqinfo.ini text with the given values."""
    return (f"[Sequence]\nname=tiny\nimDir=img1\nframeRate={rate}\nseqLength={length}\nimWidth={width}\n"
            f"imHeight={height}\nimExt=.jpg\n{extra}")


def gt_rows(w: World) -> list[str]:
    """The clip's ground-truth lines."""
    return w.gt_txt.read_text().splitlines()


def with_row(w: World, row: str, at: int = 3) -> str:
    """The clip's ground truth with ``row`` inserted as line ``at + 1`` (a prediction file's text)."""
    rows = gt_rows(w)
    rows.insert(at, row)
    return "\n".join(rows) + "\n"


def telemetry_text(w: World) -> list[str]:
    """The clip's telemetry CSV lines (header first)."""
    return w.telemetry.read_text().splitlines()


def telemetry_with(w: World, t: Path, *, row: int | None = None, column: str | None = None, value: str = "",
                   lines: list[str] | None = None, name: str = "telemetry.csv") -> str:
    """A copy of the clip's telemetry in ``t`` with one value changed (data row ``row``, 1-based, in
    ``column``) or all ``lines`` replaced; the clip's seqinfo.ini goes beside it (the frame rate)."""
    text = telemetry_text(w)
    if lines is not None:
        text = lines
    elif row is not None and column is not None:
        header = text[0].split(",")
        fields = text[row].split(",")
        fields[header.index(column)] = value
        text[row] = ",".join(fields)
    shutil.copy(w.seqinfo, t / "seqinfo.ini")
    return write(t / name, "\n".join(text) + "\n")


def truncated_video(w: World, t: Path, fraction: float = 0.5, name: str = "cut.mp4") -> str:
    """The clip's MP4 cut after ``fraction`` of its bytes (its index, at the end, is lost)."""
    data = w.video.read_bytes()
    return write(t / name, data[: int(len(data) * fraction)])


def faststart_video(t: Path, name: str = "faststart.mp4", frames: int = 20) -> Path:
    """A 20-frame 320 x 192 H.264 MP4 with its index first (``movflags=faststart``, as phones and
    DJI drones write): cut short, its index still promises every frame."""
    import av
    import numpy as np

    path = t / name
    with av.open(str(path), "w", options={"movflags": "faststart"}) as dst:
        stream = dst.add_stream("libx264", rate=25)
        stream.width, stream.height, stream.pix_fmt = 320, 192, "yuv420p"
        stream.options = {"preset": "veryfast", "threads": "1"}
        for i in range(frames):
            img = np.zeros((192, 320, 3), np.uint8)
            img[:, :, 1] = (np.arange(320) * 2 + i * 9) % 256
            img[40:80, 10 + i * 10:50 + i * 10] = 255
            frame = av.VideoFrame.from_ndarray(img, format="rgb24")
            frame.pts = i
            for packet in stream.encode(frame):
                dst.mux(packet)
        for packet in stream.encode():
            dst.mux(packet)
    return path


def faststart_truncated_video(t: Path, name: str = "cut-faststart.mp4") -> str:
    """:func:`faststart_video` cut after 60 % of its bytes: 5 of its 20 frames decode."""
    full = faststart_video(t, "whole.mp4")
    data = full.read_bytes()
    full.unlink()
    return write(t / name, data[: int(len(data) * 0.6)])


def corrupt_video(t: Path, name: str = "corrupt.mp4") -> str:
    """:func:`faststart_video` with the middle of its frame data overwritten by garbage (the index
    intact)."""
    full = faststart_video(t, "whole.mp4")
    data = bytearray(full.read_bytes())
    full.unlink()
    mdat = data.find(b"mdat")
    lo, hi = mdat + (len(data) - mdat) // 3, mdat + 2 * (len(data) - mdat) // 3
    data[lo:hi] = bytes((i * 97 + 13) % 256 for i in range(hi - lo))
    return write(t / name, bytes(data))


def frames_folder(w: World, t: Path, name: str = "frames") -> Path:
    """A copy of training sequence a's 3 frames (000001.jpg ...)."""
    dst = t / name
    shutil.copytree(w.train / "a" / "img1", dst)
    return dst


def train_copy(w: World, t: Path, *, only: tuple[str, ...] = ("a", "b"), name: str = "data") -> Path:
    """A copy of the training sequences (some of them)."""
    dst = t / name
    for seq in only:
        shutil.copytree(w.train / seq, dst / seq)
    return dst


def png(t: Path, name: str = "bg.png") -> str:
    """A small valid PNG picture."""
    import cv2
    import numpy as np

    path = t / name
    cv2.imwrite(str(path), np.full((16, 16, 3), 120, np.uint8))
    return str(path)


def torch_file(t: Path, obj: object, name: str) -> str:
    """``torch.save(obj)`` to ``t/name``."""
    import torch

    path = t / name
    torch.save(obj, path)
    return str(path)


TINY_PRESET = Path(__file__).resolve().parents[2] / "crowdtrack" / "sim" / "presets" / "tiny.yaml"


def sim_yaml(t: Path, changes: dict | None = None, *, text: str | bytes | None = None,
             name: str = "preset.yaml") -> str:
    """A simulator preset: the shipped tiny one at 5 frames with ``changes`` merged in (nested
    mappings merged key by key), or exactly ``text``. (A user file starts from the defaults, 300
    frames of 1920 x 1080, so the bad values are laid on the tiny preset to keep a run that is not
    refused short.)"""
    import yaml

    if text is None:
        doc = yaml.safe_load(TINY_PRESET.read_text())
        doc["frames"] = 5
        for key, value in (changes or {}).items():
            if isinstance(value, dict) and isinstance(doc.get(key), dict):
                doc[key] = {**doc[key], **value}
            else:
                doc[key] = value
        text = yaml.safe_dump(doc)
    return write(t / name, text)


def clip_copy(w: World, t: Path, name: str = "data") -> Path:
    """A copy of the clip folder under ``t/name/tiny`` (what ``crowdtrack ablation --data`` finds)."""
    dst = t / name / "tiny"
    shutil.copytree(w.clip, dst)
    return dst
