"""YAML configuration: nested dataclasses, unknown keys refused, round trip."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from crowdtrack.config import dump, load, read_yaml
from crowdtrack.errors import InputError, require


@dataclass(frozen=True, slots=True)
class Inner:
    rate: float = 1.0
    size: tuple[int, int] = (2, 3)

    def __post_init__(self) -> None:
        require(self, ("rate",), lambda v: v > 0, "> 0")


@dataclass(frozen=True, slots=True)
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    parts: tuple[Inner, ...] = ()
    maybe: Inner | None = None


def test_nested_load_and_round_trip() -> None:
    cfg = load(Outer, {"name": "y", "inner": {"rate": 2}, "parts": [{"size": [4, 5]}], "maybe": {}}, "f.yaml")
    assert cfg == Outer("y", Inner(2.0), (Inner(size=(4, 5)),), Inner())
    assert load(Outer, dump(cfg), "f.yaml") == cfg


@pytest.mark.parametrize(("doc", "message"), [
    ({"inner": {"rat": 2}}, "unknown setting 'inner.rat'"),
    ({"inner": {"rate": "fast"}}, "inner.rate must be a number"),
    ({"inner": {"size": [1]}}, "inner.size must have 2 values"),
    ({"inner": {"rate": -1}}, "rate: must be > 0"),
    ({"name": 3}, "name must be text"),
    ([1, 2], "must be a mapping"),
])
def test_bad_settings_name_the_file_and_the_key(doc: object, message: str) -> None:
    with pytest.raises(InputError, match="f.yaml") as err:
        load(Outer, doc, "f.yaml")
    assert message in str(err.value)


def test_read_yaml_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such YAML file"):
        read_yaml(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(InputError, match="not valid YAML"):
        read_yaml(bad)

