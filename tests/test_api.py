"""The public Python API: every name ``crowdtrack`` and its subpackages offer resolves, and importing the
package stays cheap."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

import crowdtrack as ct

SUBPACKAGES = ("geo", "io", "jobs", "localise", "metrics", "offline", "sim", "track", "viz")


def test_the_top_level_names_are_declared_and_resolve() -> None:
    assert ct.__all__ == sorted(ct._PUBLIC)
    for name in ct.__all__:
        assert getattr(ct, name) is not None, name
    assert set(dir(ct)) == set(ct.__all__)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        ct.nope  # noqa: B018


@pytest.mark.parametrize("package", SUBPACKAGES)
def test_every_subpackage_declares_names_that_resolve(package: str) -> None:
    module = importlib.import_module(f"crowdtrack.{package}")
    assert module.__all__, package
    for name in module.__all__:
        assert getattr(module, name) is not None, f"crowdtrack.{package}.{name}"


def test_importing_crowdtrack_does_not_import_torch_or_the_jobs() -> None:
    code = "import sys, crowdtrack; print(sorted(m for m in ('torch', 'cv2', 'crowdtrack.jobs') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_python_quick_start_runs_on_detections(tmp_path) -> None:  # noqa: ANN001
    """The building blocks as the README uses them: a Tracker fed points frame by frame."""
    tracker = ct.Tracker(ct.preset("paper"))
    shown = []
    for frame in range(1, 41):
        shown.append(tracker.step(ct.FrameContext.of(frame, [[100.0 + frame, 200.0], [400.0, 300.0 - frame]])))
    assert [len(s) for s in shown[:29]] == [0] * 29  # the paper confirms a track after 30 matches
    assert len(shown[-1]) == 2 and sorted(shown[-1].id.tolist()) == [1, 2]
