"""The annotation page's parts without a browser: the save request's parser and the page's HTML."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdtrack.errors import InputError
from crowdtrack.viz.annotate_page import DATA_ID, parse_points, render_page

W, H = 320, 180

coordinate_x = st.floats(0, W, allow_nan=False)
coordinate_y = st.floats(0, H, allow_nan=False)
frames_of_points = st.lists(st.lists(st.tuples(coordinate_x, coordinate_y).map(list), max_size=6), min_size=1,
                            max_size=4)


@given(frames_of_points)
def test_points_on_the_image_round_trip(frames: list[list[list[float]]]) -> None:
    parsed = parse_points(json.dumps({"frames": frames}).encode(), len(frames), W, H)
    assert len(parsed) == len(frames)
    for got, want in zip(parsed, frames, strict=True):
        assert got.shape == (len(want), 2) and got.dtype == np.float64
        assert got.tolist() == [[float(x), float(y)] for x, y in want]  # exact: JSON keeps every float


json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
                           lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                                        max_size=3), max_leaves=20)


@given(st.one_of(json_values.map(lambda v: json.dumps(v).encode()),
                 json_values.map(lambda v: json.dumps({"frames": v}).encode()),
                 st.binary(max_size=64)))
def test_anything_else_is_refused_with_an_input_error(body: bytes) -> None:
    try:
        parse_points(body, 2, W, H)
    except InputError as err:
        assert str(err).startswith("the page's save request: ")


@pytest.mark.parametrize(("frames", "said"), [
    pytest.param([[[-0.5, 3]], []], "frame 1, point 1: (-0.5, 3) is not on the 320 x 180 image", id="left-of-it"),
    pytest.param([[], [[1, 1], [1, 180.01]]], "frame 2, point 2: (1, 180.01) is not on", id="below-it"),
    pytest.param([[[True, 1]], []], "frame 1, point 1: expected [x, y] numbers", id="a-boolean"),
    pytest.param([[[10**400, 1]], []], "frame 1, point 1: expected [x, y] numbers", id="a-huge-integer"),
    pytest.param([[["1", 1]], []], "frame 1, point 1: expected [x, y] numbers", id="a-string"),
    pytest.param([{"x": 1}, []], "frame 1: expected a list", id="a-dict"),
    pytest.param([[], [], []], "2 lists of points", id="three-frames"),
])
def test_the_first_bad_point_is_named(frames: object, said: str) -> None:
    with pytest.raises(InputError, match=re.escape(said)):
        parse_points(json.dumps({"frames": frames}).encode(), 2, W, H)


def test_the_edges_of_the_image_are_on_it() -> None:
    body = json.dumps({"frames": [[[0, 0], [W, H]]]}).encode()
    assert parse_points(body, 1, W, H)[0].tolist() == [[0.0, 0.0], [W, H]]


def test_the_page_holds_its_data_and_nothing_from_outside() -> None:
    data = {"name": "</script>{{script}}", "width": W, "height": H, "mode": "file", "folder": "out/x",
            "prefill": "the localiser",
            "frames": [{"image": "img1/000001.jpg", "source_frame": 7, "points": [[1.5, 2]]}]}
    page = render_page(data)
    embedded = re.search(rf'<script type="application/json" id="{DATA_ID}">(.*?)</script>', page, re.S)
    assert embedded is not None and json.loads(embedded.group(1)) == data  # the name cannot end the script early
    assert "{{" not in page.replace("{{script}}", "")  # every marker filled, the name's own text left alone
    assert not re.search(r"(src|href)=\"(https?:)?//", page)  # no CDN: the page works offline
    assert page.count("<script") == 2
