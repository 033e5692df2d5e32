"""Property-based fuzzing of every file parser: the only exception that may come out is crowdtrack's own.

Each parser gets random bytes, random edits of a valid file of its kind (bytes deleted, inserted,
replaced; lines dropped, repeated, swapped; a number replaced by an extreme one), and valid files
with extreme numbers in them. Whatever it gets, it returns or raises
:class:`~crowdtrack.errors.InputError` / :class:`~crowdtrack.errors.ConfigError` (which the command
line prints as one line); any other exception (``ValueError``, ``IndexError``, ``MemoryError``,
``RecursionError``, a numpy warning turned into an error) is a bug this test finds.

The number of examples per parser comes from ``CROWDTRACK_FUZZ_EXAMPLES`` (default
:data:`DEFAULT_EXAMPLES`, for CI); the dedicated run uses 2000::

    CROWDTRACK_FUZZ_EXAMPLES=2000 python -m pytest tests/io/test_fuzz_parsers.py -q

Hypothesis runs derandomized (``tests/conftest.py``), so every run draws the same examples.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crowdtrack.errors import CrowdtrackError

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
TELEMETRY = FIXTURES / "telemetry"
DEFAULT_EXAMPLES = 40
EXAMPLES = int(os.environ.get("CROWDTRACK_FUZZ_EXAMPLES", DEFAULT_EXAMPLES))
FUZZ = settings(max_examples=EXAMPLES, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])

#: Numbers that break naive code: huge, tiny, signed zero, not-a-number, integers beyond int64.
EXTREMES = ("1e300", "-1e300", "1e-320", "nan", "NaN", "inf", "-inf", "0", "-0", "-1", "2000000000",
            "99999999999999999999999", "1e400", "0x1F", "1_000", "", " ", "-", ".", "1e", "٣")
_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


# ---- valid files of every kind ------------------------------------------------------------------------------------

SEQINFO = b"[Sequence]\nname=tiny\nimDir=img1\nframeRate=25\nseqLength=5\nimWidth=320\nimHeight=180\nimExt=.jpg\n"
SEQMAP = b"name\ntiny\ntiny2\n"
CAMERA = (b'{"model": "pinhole", "width": 320, "height": 180, "fx": 233.0, "fy": 233.0, "cx": 160.0, "cy": 90.0, '
          b'"origin": {"lat": 52.4064, "lon": 16.9252, "ground_height_m": 0.0}, "head_height_m": 1.7}\n')
LINES_YAML = (b"lines:\n  - name: gate A\n    points: [[52.40650, 16.92510], [52.40650, 16.92540]]\n"
              b"zones:\n  - name: stage\n    points: [[52.4066, 16.9250], [52.4066, 16.9254], [52.4068, 16.9254]]\n")
LINES_GEOJSON = (b'{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "a"}, '
                 b'"geometry": {"type": "LineString", "coordinates": [[16.9251, 52.4065], [16.9254, 52.4065]]}}, '
                 b'{"type": "Feature", "properties": {"name": "z"}, "geometry": {"type": "Polygon", "coordinates": '
                 b'[[[16.925, 52.4066], [16.9254, 52.4066], [16.9254, 52.4068], [16.925, 52.4066]]]}}]}\n')
SIM_YAML = (b"name: tiny\nframes: 3\nfps: 25\ncamera: {width: 64, height: 48, hfov_deg: 69.0}\n"
            b"flight: {altitude_m: 30.0, heading_deg: 10.0, segments: [{duration_s: 1.0, velocity_mps: [1.0, 0.0]}]}\n"
            b"crowd: {people: 10, clusters: 1, speed_mps: [0.8, 1.5]}\n")
ALTITUDES = b"30\n30.5\n31\n# a comment\n31.5\n32\n"
CHECKPOINT_NAME = "checkpoint.npz"


def _telemetry_samples() -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(TELEMETRY.iterdir()) if p.is_file()}


# ---- strategies ---------------------------------------------------------------------------------------------------


@st.composite
def edited(draw: st.DrawFn, valid: bytes) -> bytes:
    """``valid`` with a few random edits."""
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["delete", "insert", "replace", "drop_line", "repeat_line", "swap_lines",
                                     "number", "truncate"]))
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        if kind == "delete":
            del data[at:at + draw(st.integers(1, 16))]
        elif kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif kind == "replace" and data:
            data[at] = draw(st.integers(0, 255))
        elif kind == "truncate":
            del data[at:]
        elif kind == "number":
            data = bytearray(draw(_extreme_number(bytes(data))))
        elif kind != "replace":
            data = bytearray(draw(_line_edit(bytes(data), kind)))
    return bytes(data)


@st.composite
def _line_edit(draw: st.DrawFn, data: bytes, kind: str) -> bytes:
    lines = data.split(b"\n")
    i, j = (draw(st.integers(0, len(lines) - 1)) for _ in range(2))
    if kind == "drop_line":
        del lines[i]
    elif kind == "repeat_line":
        lines.insert(i, lines[i] * draw(st.integers(1, 3)))
    else:
        lines[i], lines[j] = lines[j], lines[i]
    return b"\n".join(lines)


@st.composite
def _extreme_number(draw: st.DrawFn, data: bytes) -> bytes:
    numbers = list(_NUMBER.finditer(data))
    if not numbers:
        return data
    m = numbers[draw(st.integers(0, len(numbers) - 1))]
    return data[:m.start()] + draw(st.sampled_from(EXTREMES)).encode() + data[m.end():]


def inputs(valid: bytes | list[bytes]) -> st.SearchStrategy[bytes]:
    """Random bytes, random text, or random edits of one of the valid files."""
    samples = [valid] if isinstance(valid, bytes) else valid
    return st.one_of(
        st.binary(max_size=2048),
        st.text(max_size=512).map(lambda t: t.encode("utf-8", errors="surrogatepass")),
        st.sampled_from(samples).flatmap(edited),
        st.sampled_from(samples).flatmap(edited).flatmap(edited),
    )


def only_our_errors(parse: Callable[[], object]) -> None:
    """Run ``parse``; a crowdtrack input or configuration error is fine, anything else is not: warnings
    included (they reach the user's terminal), and numpy's floating-point ones that it warns about by
    default (overflow, invalid value, division by zero: a value slipped through unchecked; underflow
    numpy itself ignores)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for quiet in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", quiet)
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            try:
                parse()
            except CrowdtrackError:
                pass


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def _write(folder: Path, name: str, data: bytes) -> Path:
    path = folder / name
    path.write_bytes(data)
    return path


# ---- the parsers --------------------------------------------------------------------------------------------------


@FUZZ
@given(data=inputs(SEQINFO))
def test_seqinfo(folder: Path, data: bytes) -> None:
    from crowdtrack.io.sequences import read_seqinfo

    only_our_errors(lambda: read_seqinfo(_write(folder, "seqinfo.ini", data)))


@FUZZ
@given(data=inputs(SEQMAP))
def test_seqmap(folder: Path, data: bytes) -> None:
    from crowdtrack.io.sequences import read_seqmap

    only_our_errors(lambda: read_seqmap(_write(folder, "seqmap.txt", data)))


TELEMETRY_SAMPLES = _telemetry_samples()
FORMATS = ("auto", "crowdtrack", "upcount", "srt", "airdata", "flightreader")


@FUZZ
@given(data=inputs(list(TELEMETRY_SAMPLES.values())), fmt=st.sampled_from(FORMATS))
def test_telemetry_every_dialect(folder: Path, data: bytes, fmt: str) -> None:
    from crowdtrack.io.telemetry import align, read_telemetry

    def parse() -> None:
        tel = read_telemetry(_write(folder, "flight.txt", data), fmt)
        align(tel, len(tel), 25.0, heading_deg=0.0)  # aligned to as many frames as samples

    only_our_errors(parse)


@FUZZ
@given(data=inputs([v for k, v in TELEMETRY_SAMPLES.items() if k.endswith(".srt")]))
def test_dji_srt(folder: Path, data: bytes) -> None:
    from crowdtrack.io.telemetry import align, read_telemetry

    def parse() -> None:
        tel = read_telemetry(_write(folder, "DJI_0001.SRT", data), "srt")
        align(tel, max(1, int((tel.time_s[-1] - tel.time_s[0]) * 30)), 30.0, heading_deg=90.0)

    only_our_errors(parse)


@FUZZ
@given(data=inputs(TELEMETRY_SAMPLES["crowdtrack.csv"]))
def test_tracker_altitudes_from_crowdtrack_csv(folder: Path, data: bytes) -> None:
    from crowdtrack.io.telemetry import read_altitudes

    only_our_errors(lambda: read_altitudes(_write(folder, "telemetry.csv", data), 3))


@FUZZ
@given(data=inputs(CAMERA))
def test_camera_file(folder: Path, data: bytes) -> None:
    from crowdtrack.io.camera_file import read_camera

    only_our_errors(lambda: read_camera(_write(folder, "camera.json", data)))


@FUZZ
@given(data=inputs(LINES_YAML))
def test_lines_and_zones_yaml(folder: Path, data: bytes) -> None:
    from crowdtrack.io.zones import read_lines_and_zones

    only_our_errors(lambda: read_lines_and_zones(_write(folder, "lines.yaml", data)))


@FUZZ
@given(data=inputs(LINES_GEOJSON))
def test_lines_and_zones_geojson(folder: Path, data: bytes) -> None:
    from crowdtrack.io.zones import read_lines_and_zones

    only_our_errors(lambda: read_lines_and_zones(_write(folder, "lines.geojson", data)))


@FUZZ
@given(data=inputs([SIM_YAML, *(p.read_bytes() for p in sorted(
    (Path(__file__).resolve().parents[2] / "crowdtrack" / "sim" / "presets").glob("*.yaml")))]))
def test_simulator_yaml(folder: Path, data: bytes) -> None:
    from crowdtrack.sim.clip import memory_estimate
    from crowdtrack.sim.config import load_preset

    def parse() -> None:
        config, _ = load_preset(str(_write(folder, "preset.yaml", data)))
        memory_estimate(config)
        config.camera.intrinsics  # noqa: B018 - the camera model the renderer builds from it

    only_our_errors(parse)


@FUZZ
@given(data=inputs(ALTITUDES), frames=st.integers(0, 6))
def test_track_dets_altitude_files(folder: Path, data: bytes, frames: int) -> None:
    from crowdtrack.jobs.track_detections import sequence_altitude

    _write(folder, "seq.txt", data)
    only_our_errors(lambda: sequence_altitude("seq", str(folder), frames))


@FUZZ
@given(data=inputs(b'{"source_fps": 25.0, "frames": 5, "frame_size": [320, 180]}\n'))
def test_a_summary_json_beside_tracks(folder: Path, data: bytes) -> None:
    from crowdtrack.jobs.georeference import video_facts

    (folder / "sum").mkdir(exist_ok=True)
    _write(folder / "sum", "summary.json", data)
    only_our_errors(lambda: video_facts(folder / "sum" / "tracks.txt", folder / "none.csv"))


def _valid_checkpoint(folder: Path) -> bytes:
    from crowdtrack.io.checkpoint import write_checkpoint

    path = folder / "valid.npz"
    write_checkpoint(path, {"frame": 3, "tracker": {}}, {"tracker:_f": np.zeros((2, 17)), "counts": np.arange(3)})
    return path.read_bytes()


@FUZZ
@given(data=st.data())
def test_checkpoint_files(folder: Path, data: st.DataObject) -> None:
    from crowdtrack.io.checkpoint import read_checkpoint

    raw = data.draw(inputs(_valid_checkpoint(folder)))
    only_our_errors(lambda: read_checkpoint(_write(folder, CHECKPOINT_NAME, raw)))


@FUZZ
@given(data=inputs([b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x01@\x00\x00\x00\xb4\x08\x02\x00\x00\x00",
                    b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00\xff\xc0\x00\x11\x08"
                    b"\x00\xb4\x01@\x03\x01\x22\x00\x02\x11\x01\x03\x11\x01",
                    b"BM" + bytes(12) + b"\x28\x00\x00\x00\x40\x01\x00\x00\xb4\x00\x00\x00"]))
def test_image_headers(folder: Path, data: bytes) -> None:
    from crowdtrack.io.images import image_size
    from crowdtrack.io.source import read_image

    path = _write(folder, "000001.jpg", data)
    only_our_errors(lambda: image_size(path) or read_image(path))
