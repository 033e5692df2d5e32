from __future__ import annotations

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "gt"


@pytest.fixture
def shared_gt() -> Path:
    if not SHARED.is_dir():
        pytest.skip("../shared/data not present")
    return SHARED
