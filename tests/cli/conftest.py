"""The command-line tests' shared inputs: each refusal module gets its own copy of the tiny world."""

from __future__ import annotations

import pytest

from tests.cli import bad_inputs as b


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> b.World:
    """The tiny valid inputs of :func:`bad_inputs.build_world`, built once per module (the bad-input
    table's module builds its own once per session)."""
    return b.build_world(tmp_path_factory.mktemp("world"))
