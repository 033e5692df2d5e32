from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

from tests.helpers.browser import browser  # noqa: F401  (the Chromium fixture of every page test)

# Property tests draw the same examples on every run (the suite is deterministic); no example
# database is kept between runs.
settings.register_profile("deterministic", derandomize=True, database=None)
settings.load_profile("deterministic")

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "gt"


@pytest.fixture
def shared_gt() -> Path:
    if not SHARED.is_dir():
        pytest.skip("../shared/data not present")
    return SHARED
