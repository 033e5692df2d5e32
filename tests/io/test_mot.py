from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdtrack.errors import InputError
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
