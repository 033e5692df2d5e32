from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from crowdtrack.errors import InputError
from crowdtrack.io import _mot_arrow, mot
from crowdtrack.io._mot_arrow import parse_clean
from crowdtrack.io.mot import read_mot, write_mot
from crowdtrack.io.sequences import iter_sequence_pairs, read_seqinfo, read_seqmap
from crowdtrack.types import MotTable


def _write(tmp_path: Path, text: str, name: str = "s.txt") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_round_trip_is_bit_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    t = MotTable.from_points(np.array([1, 1, 2]), np.array([3, 4, 3]), rng.uniform(0, 1000, (3, 2)), rng.random(3))
    write_mot(tmp_path / "p.txt", t)
    back = read_mot(tmp_path / "p.txt")
    np.testing.assert_array_equal(back.box, t.box)
    np.testing.assert_array_equal(back.xy, t.xy)
    np.testing.assert_array_equal(back.conf, t.conf)


def test_rows_grouped_by_frame_in_file_order(tmp_path: Path) -> None:
    p = _write(tmp_path, "2,1,0,0,20,20,1,-1,-1,-1\n1,9,0,0,20,20,1,-1,-1,-1\n1,2,5,5,20,20,1,-1,-1,-1\n")
    t = read_mot(p)
    assert t.frame.tolist() == [1, 1, 2]
    assert t.id.tolist() == [9, 2, 1]


@pytest.mark.parametrize("text",
                         ["1 7 0 0 20 20 1 -1 -1 -1\n", "1, 7, 0, 0, 20, 20, 1, -1, -1, -1,\n", "1,7,0,0,20,20,1\n"],
                         ids=["whitespace", "spaces-and-trailing-comma", "seven-columns"])
def test_accepted_dialects(tmp_path: Path, text: str) -> None:
    t = read_mot(_write(tmp_path, text))
    assert t.xy.tolist() == [[10.0, 10.0]]


@pytest.mark.parametrize(
    ("text", "message", "line"),
    [
        pytest.param("1,1,0,0,20,20,1\n1,2,0,0,20\n", "columns", 2, id="column-count"),
        pytest.param("1,1,0,0,20,20,1\n1,2,x,0,20,20,1\n", "not a number", 2, id="non-numeric"),
        pytest.param("0,1,0,0,20,20,1\n", "frame < 1", 1, id="frame-zero"),
        pytest.param("1,1,0,0,20,20,1\n1,2,nan,0,20,20,1\n", "NaN", 2, id="nan"),
        pytest.param("1,1,0,0,20,20,1\n\n1,1,3,0,20,20,1\n", "twice", 3, id="duplicate"),
        pytest.param("1.5,1,0,0,20,20,1\n", "not an integer", 1, id="fractional-frame"),
        pytest.param("1,-3,0,0,20,20,1\n", "id must be", 1, id="negative-id"),
        pytest.param("1,1,0,0,20,20,1\n1,2,0,0,20,20,1 # note\n", "not a number", 2, id="no-comments"),
    ],
)
def test_bad_lines_are_named(tmp_path: Path, text: str, message: str, line: int) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as err:
        read_mot(p)
    assert message in str(err.value)
    assert err.value.line == line and str(p) in str(err.value)


def test_missing_file_and_frame_beyond_length(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        read_mot(tmp_path / "nope.txt")
    with pytest.raises(InputError, match="beyond the sequence length 2"):
        read_mot(_write(tmp_path, "3,1,0,0,20,20,1\n"), num_frames=2)


def test_empty_file_is_empty_table(tmp_path: Path) -> None:
    assert len(read_mot(_write(tmp_path, ""))) == 0


def _gt_set(tmp_path: Path, names: list[str]) -> Path:
    root = tmp_path / "gt"
    for n in names:
        (root / n / "gt").mkdir(parents=True)
        (root / n / "seqinfo.ini").write_text("[Sequence]\nseqlength = 3\n")
        (root / n / "gt" / "gt.txt").write_text("1,1,0,0,20,20,1,-1,-1,-1\n")
    return root


def test_sequence_set_checks(tmp_path: Path) -> None:
    gt = _gt_set(tmp_path, ["a", "b"])
    pred = tmp_path / "pred"
    pred.mkdir()
    (pred / "a.txt").write_text("")
    with pytest.raises(InputError, match="no prediction file"):
        list(iter_sequence_pairs(gt, pred))
    assert len(list(iter_sequence_pairs(gt, pred, allow_missing=True))) == 2
    (pred / "c.txt").write_text("")
    with pytest.raises(InputError, match="no ground truth"):
        list(iter_sequence_pairs(gt, pred, allow_missing=True))


def test_seqinfo_and_seqmap(tmp_path: Path) -> None:
    p = _write(tmp_path, "[Sequence]\nSeqLength=12\nimWidth=1920\nimHeight=1080\nframeRate=25\n", "seqinfo.ini")
    info = read_seqinfo(p)
    assert (info.length, info.width, info.height, info.frame_rate) == (12, 1920, 1080, 25.0)
    with pytest.raises(InputError, match="seqLength|seqlength"):
        read_seqinfo(_write(tmp_path, "[Sequence]\nname=x\n", "bad.ini"))
    assert read_seqmap(_write(tmp_path, "name\n011\n015\n", "map.txt")) == ["011", "015"]
    with pytest.raises(InputError, match="header"):
        read_seqmap(_write(tmp_path, "011\n", "map2.txt"))


# --- the fast (pyarrow) path, the dialects it must read as the line-by-line reader does, and the range checks


def _slow(path: Path, unique_ids: bool = True) -> MotTable:
    """The reader without its pyarrow path: numpy's loadtxt, then the line-by-line parser."""
    parsed = mot._parse_text(mot._decode(path.read_bytes(), path), path)
    return mot._validate(parsed, path, num_frames=None, unique_ids=unique_ids)


def _assert_same(a: MotTable, b: MotTable) -> None:
    np.testing.assert_array_equal(a.frame, b.frame)
    np.testing.assert_array_equal(a.id, b.id)
    np.testing.assert_array_equal(a.box.view(np.int64), b.box.view(np.int64))  # bit-identical, -0.0 included
    np.testing.assert_array_equal(a.conf.view(np.int64), b.conf.view(np.int64))


ROW1, ROW2 = "1,7,10.5,20,20,20,0.5,-1,-1,-1", "2,8,-3,4e1,20,20,1,-1,-1,-1"
EXPECTED_BOX = [[10.5, 20.0, 20.0, 20.0], [-3.0, 40.0, 20.0, 20.0]]


@pytest.mark.parametrize(
    ("data", "fast"),
    [
        pytest.param(f"{ROW1}\n{ROW2}\n".encode(), True, id="plain"),
        pytest.param(f"{ROW1}\n{ROW2}".encode(), True, id="no-final-newline"),
        pytest.param(f"{ROW1}\r\n{ROW2}\r\n".encode(), True, id="crlf"),
        pytest.param(f"{ROW1}\r{ROW2}\r".encode(), True, id="cr"),
        pytest.param(f"{ROW1},\n{ROW2},\n".encode(), True, id="trailing-comma"),
        pytest.param(f"{ROW1}\n{ROW2}\n\n \n\r\n".encode(), True, id="trailing-blank-lines"),
        pytest.param(f"{ROW1}\n{ROW2}\n".replace(",", ", ").encode(), True, id="spaces-after-commas"),
        pytest.param(f"{ROW1}\n{ROW2}\n".replace(",", "\t,").encode(), True, id="tabs-before-commas"),
        pytest.param(b"+1,7,10.5,2e1,20.,20,.5\n2,8.0,-3,40,20,20,1\n", True, id="number-spellings"),
        pytest.param(f'{ROW1},"a,b"\n{ROW2},x,"\n'.encode(), True, id="text-in-unused-columns"),
        pytest.param(f"{ROW1}\n\n{ROW2}\n".encode(), False, id="blank-line-inside"),
        pytest.param(f"\n{ROW1}\n{ROW2}\n".encode(), False, id="blank-line-first"),
        pytest.param(f"{ROW1}\n{ROW2}\n".replace(",", " ").encode(), False, id="whitespace-separated"),
        pytest.param(f"{ROW1}\n{ROW2}\n".replace(",", "  ").encode(), False, id="several-spaces"),
        pytest.param(f"{ROW1}\n{ROW2}\n".replace(",", "\t").encode(), False, id="tab-separated"),
        pytest.param(b"1,7,10.5,20,20,20,0.5\n2,8,-3,40,20,20,1,-1,-1,-1\n", False, id="column-count-varies"),
        pytest.param(f"{ROW1}\n{ROW2}\n".replace("-1,-1,-1", "-1,-1,-1,\u00e9").encode(), False, id="utf8-text"),
        pytest.param(f"{ROW1[:-9]}\x0c{ROW2}\n".encode(), False, id="form-feed-line-break"),
        pytest.param(f"{ROW1}\n{ROW2}\n".replace(",0.5,", ",\x1f0.5\x1f,").encode(), False, id="control-whitespace"),
    ],
)
def test_dialects_read_alike_by_both_paths(tmp_path: Path, data: bytes, fast: bool) -> None:
    p = tmp_path / "d.txt"
    p.write_bytes(data)
    assert (parse_clean(data, mot.MIN_COLUMNS) is not None) == fast  # the clean files do take the fast path
    t = read_mot(p)
    assert t.frame.tolist() == [1, 2] and t.id.tolist() == [7, 8]
    assert t.box.tolist() == EXPECTED_BOX and t.conf.tolist() == [0.5, 1.0]
    _assert_same(t, _slow(p))


def test_written_files_take_the_fast_path(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    n = 40_000  # about 3 MB: pyarrow splits it into several blocks, read back into one array
    t = MotTable.from_points(np.repeat(np.arange(1, 401), 100), np.tile(np.arange(100), 400),
                             rng.uniform(-50, 2000, (n, 2)), rng.random(n))
    write_mot(tmp_path / "p.txt", t)
    assert parse_clean((tmp_path / "p.txt").read_bytes(), mot.MIN_COLUMNS) is not None
    back = read_mot(tmp_path / "p.txt")
    _assert_same(back, t)
    _assert_same(back, _slow(tmp_path / "p.txt"))


def test_threaded_parse_gives_the_same_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(4)
    t = MotTable.from_points(np.arange(1, 20_001), np.zeros(20_000, np.int64), rng.uniform(0, 1000, (20_000, 2)),
                             rng.random(20_000))
    write_mot(tmp_path / "p.txt", t)
    monkeypatch.setattr(_mot_arrow, "_THREADED_BYTES", 0)
    _assert_same(read_mot(tmp_path / "p.txt"), t)


def test_unsorted_file_is_grouped_by_frame_on_the_fast_path(tmp_path: Path) -> None:
    p = _write(tmp_path, "3,1,0,0,20,20,1\n1,9,0,0,20,20,1\n3,2,5,5,20,20,1\n1,2,5,5,20,20,1\n")
    assert parse_clean(p.read_bytes(), mot.MIN_COLUMNS) is not None
    t = read_mot(p)
    assert t.frame.tolist() == [1, 1, 3, 3] and t.id.tolist() == [9, 2, 1, 2]


def test_utf8_bom_is_refused_as_before(tmp_path: Path) -> None:
    # TrackEval cannot read it either (float('\ufeff1') fails), and the reader refuses what TrackEval cannot read.
    p = tmp_path / "bom.txt"
    p.write_bytes(b"\xef\xbb\xbf" + f"{ROW1}\n".encode())
    with pytest.raises(InputError, match=r"bom.txt:1: column 1 is not a number: '\\ufeff1'"):
        read_mot(p)


def test_errors_name_the_line_on_crlf_and_cr_files(tmp_path: Path) -> None:
    for end in ("\r\n", "\r"):
        p = _write(tmp_path, end.join(["1,1,0,0,20,20,1", "2,1,0,0,20,20,1", "0,1,0,0,20,20,1", ""]))
        p.write_bytes(p.read_text().replace("\n", end).encode())
        with pytest.raises(InputError, match="frame < 1") as err:
            read_mot(p)
        assert err.value.line == 3


@pytest.mark.parametrize(
    ("row", "message"),
    [
        pytest.param("1,1,1e300,0,20,20,1", "x = 1e+300 px is beyond 1,000,000 px", id="huge-x"),
        pytest.param("1,1,0,-2e6,20,20,1", "y = -2e+06 px is beyond", id="far-negative-y"),
        pytest.param("1,1,0,0,1000001,20,1", "w = 1e+06 px is beyond", id="huge-w"),
        pytest.param("1,1,0,0,20,-1e7,1", "h = -1e+07 px is beyond", id="huge-negative-h"),
        pytest.param("1e300,1,0,0,20,20,1", "frame beyond 100,000,000 (MAX_FRAME)", id="huge-frame"),
        pytest.param("100000001,1,0,0,20,20,1", "frame beyond 100,000,000", id="frame-just-over"),
        pytest.param("1,1,0,0,20,20,inf", "NaN or infinite value", id="infinite-conf"),
        pytest.param("1,1,0,0,20,20,-1e400", "NaN or infinite value", id="overflowing-conf"),
        pytest.param("1,1e300,0,0,20,20,1", "id must be an integer in [0, 16777216)", id="huge-id"),
    ],
)
def test_extreme_numbers_are_refused_at_reading(tmp_path: Path, row: str, message: str) -> None:
    p = _write(tmp_path, f"1,2,0,0,20,20,1\n{row}\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflowing cast on the way
        with pytest.raises(InputError) as err:
            read_mot(p)
    assert message in str(err.value) and err.value.line == 2


def test_limits_themselves_are_accepted(tmp_path: Path) -> None:
    p = _write(tmp_path, f"{mot.MAX_FRAME},1,-1000000,1e6,0,20,1e300\n")  # a zero width is allowed (a negative is not)
    t = read_mot(p)
    assert t.frame.tolist() == [mot.MAX_FRAME] and t.box.tolist() == [[-1e6, 1e6, 0.0, 20.0]]
    assert t.conf.tolist() == [1e300]  # a confidence need only be finite


def test_detection_ids_may_be_any_integer(tmp_path: Path) -> None:
    p = _write(tmp_path, "1,-1,0,0,20,20,0.9,-1,-1,-1\n1,-1,50,0,20,20,0.8,-1,-1,-1\n2,-7,0,0,20,20,1,-1,-1,-1\n")
    det = read_mot(p, what="detection", unique_ids=False)
    assert det.id.tolist() == [-1, -1, -7]
    with pytest.raises(InputError, match=r"id must be an integer in \[0, 16777216\)"):
        read_mot(p)  # ground truth and predictions keep their rule
    for bad, message in (("1.5", "detection id must be an integer"), ("9007199254740992", "below 2\\*\\*53"),
                         ("-1e300", "below 2\\*\\*53")):
        with pytest.raises(InputError, match=message) as err:
            read_mot(_write(tmp_path, f"1,-1,0,0,20,20,1\n1,{bad},0,0,20,20,1\n", "bad.txt"), unique_ids=False)
        assert err.value.line == 2


def test_motchallenge_detections_with_id_minus_one_are_tracked(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from crowdtrack.cli.app import app

    dets, out = tmp_path / "dets", tmp_path / "tracks"
    dets.mkdir()
    people = np.array([[100.0, 100.0], [500.0, 300.0], [900.0, 700.0]])
    lines = []
    for f in range(1, 41):  # three people walking 1.5 px right and 0.5 px up a frame, as det.txt writes them
        for k, (x, y) in enumerate(people + [1.5 * f, -0.5 * f]):
            lines.append(f"{f},-1,{x - 10:.2f},{y - 10:.2f},20,20,{0.9 - 0.01 * k:.4f},-1,-1,-1\n")
    (dets / "MOT-01.txt").write_text("".join(lines))
    res = CliRunner().invoke(app, ["track-dets", "--dets", str(dets), "--out", str(out), "--frame-size", "1920x1080"])
    assert res.exit_code == 0, res.output
    tracks = read_mot(out / "MOT-01.txt")
    assert len(np.unique(tracks.id)) == 3 and len(tracks) > 0
    expected = people[None] + np.column_stack([1.5 * tracks.frame, -0.5 * tracks.frame])[:, None]
    assert np.all(np.min(np.linalg.norm(expected - tracks.xy[:, None], axis=2), axis=1) < 1.0)


def test_reading_does_not_import_pandas(tmp_path: Path) -> None:
    # pyarrow's Array.to_numpy imports pandas where it is installed: half a second per process.
    p = _write(tmp_path, f"{ROW1}\n{ROW2}\n")
    code = ("import sys; from crowdtrack.io.mot import read_mot; "
            f"assert len(read_mot({str(p)!r})) == 2; assert 'pandas' not in sys.modules, 'pandas imported'")
    subprocess.run([sys.executable, "-c", code], check=True)
