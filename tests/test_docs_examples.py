"""The documentation's commands run, so the docs cannot rot.

Every fenced block of README.md and docs/**/*.md that is marked runnable is run, and must exit with
code 0. The marker is an HTML comment on the line just before the fence (invisible on GitHub and
in the built site)::

    <!-- runnable -->
    <!-- runnable: drone-video -->

on a ``bash``, ``sh`` or ``python`` block. A page's runnable blocks run in order, in one temporary
folder, as a reader following the page would run them (a later block may use an earlier one's
output). The words after ``runnable:`` name inputs a reader brings along, which the test puts in
the folder before the block (:data:`SETUPS`). Blocks that take minutes (the benchmarks, training)
are simply not marked.

The site itself is built by ``mkdocs build --strict`` in ``.ci/run`` (a broken link or a missing
API reference fails there); here, without MkDocs, the generated command-line reference is checked
to hold every command and option, and the docs to point at nothing outside the repository.
"""

from __future__ import annotations

import csv
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
MARKER = re.compile(r"^<!--\s*runnable(?::\s*(?P<setups>[\w\s,-]*))?\s*-->\s*$")
FENCE = re.compile(r"^```(?P<lang>[\w-]*)\s*$")
LANGUAGES = {"bash": "bash", "sh": "bash", "shell": "bash", "python": "python"}
#: Seconds a block may take (a busy two-core machine runs the slowest, a tracking run, in under a minute).
BLOCK_TIMEOUT_S = 600


@dataclass(frozen=True)
class Block:
    """A runnable fenced block: where it is, its language, what it needs and its text."""

    page: Path
    line: int
    language: str
    setups: tuple[str, ...]
    code: str

    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def runnable_blocks(path: Path) -> list[Block]:
    """The blocks of ``path`` marked runnable, in page order.

    Raises:
        ValueError: a marker not followed by a fence of a runnable language, or an unclosed fence.
    """
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks, i = [], 0
    while i < len(lines):
        marker = MARKER.match(lines[i].strip())
        if not marker:
            i += 1
            continue
        fence = FENCE.match(lines[i + 1]) if i + 1 < len(lines) else None
        if fence is None or fence.group("lang") not in LANGUAGES:
            raise ValueError(f"{path}:{i + 1}: a runnable marker must be followed by a bash or python fence")
        end = next((j for j in range(i + 2, len(lines)) if lines[j].startswith("```")), None)
        if end is None:
            raise ValueError(f"{path}:{i + 2}: the fence is never closed")
        setups = tuple(s for s in re.split(r"[\s,]+", marker.group("setups") or "") if s)
        blocks.append(Block(path, i + 2, LANGUAGES[fence.group("lang")], setups, "\n".join(lines[i + 2:end]) + "\n"))
        i = end + 1
    return blocks


def test_the_extractor_finds_marked_blocks_only(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("text\n```bash\nfalse\n```\n<!-- runnable -->\n```bash\necho one\n```\n"
                    "<!-- runnable: drone-video, other -->\n```python\nprint(2)\n```\n")
    blocks = runnable_blocks(page)
    assert [(b.line, b.language, b.setups, b.code) for b in blocks] == [
        (6, "bash", (), "echo one\n"), (10, "python", ("drone-video", "other"), "print(2)\n")]
    page.write_text("<!-- runnable -->\n```yaml\na: 1\n```\n")
    with pytest.raises(ValueError, match="bash or python"):
        runnable_blocks(page)


# --- what a reader brings along ----------------------------------------------------------------

def _srt_stamp(t: float) -> str:
    return f"{int(t // 3600):02d}:{int(t // 60) % 60:02d}:{int(t) % 60:02d},{round(t * 1000) % 1000:03d}"


def _write_dji_srt(rows: list[dict[str, str]], path: Path) -> None:
    """The clip's telemetry as a DJI subtitle file: bracket layout with gimbal angles, DJI's rounding."""
    blocks = []
    for k, r in enumerate(rows):
        t = float(r["time_s"])
        yaw = (float(r["heading_deg"]) + 180) % 360 - 180  # DJI writes yaw in (-180, 180]
        blocks.append(f"{k + 1}\n{_srt_stamp(t)} --> {_srt_stamp(t + 0.04)}\n"
                      f"<font size=\"28\">FrameCnt: {k + 1}, DiffTime: 40ms\n2026-05-01 10:00:{t:06.3f}\n"
                      f"[iso: 100] [focal_len: 24.00] [latitude: {float(r['lat']):.6f}] "
                      f"[longitude: {float(r['lon']):.6f}] [rel_alt: {float(r['alt_m']):.3f} abs_alt: 99.000] "
                      f"[gb_yaw: {yaw:.1f} gb_pitch: {float(r['gimbal_pitch_deg']):.1f} gb_roll: 0.0] </font>\n")
    path.write_text("\n".join(blocks), encoding="utf-8")


def _write_airdata(rows: list[dict[str, str]], path: Path) -> None:
    """The clip's telemetry as an AirData flight-log export: heights in feet, half a second on the
    ground before the recording starts (``isVideo`` 0 -> 1 marks the video's first frame)."""
    head = ["time(millisecond)", "datetime(utc)", "latitude", "longitude", "height_above_takeoff(feet)",
            "compass_heading(degrees)", "gimbal_heading(degrees)", "gimbal_pitch(degrees)", "gimbal_roll(degrees)",
            "isVideo"]
    before = [(k * 100, rows[0], 0) for k in range(5)]
    during = [(500 + round(float(r["time_s"]) * 1000), r, 1) for r in rows]
    out = [",".join(head)]
    for ms, r, video in before + during:
        heading = float(r["heading_deg"])
        out.append(f"{ms},2026-05-01 10:00:{ms // 1000:02d},{float(r['lat']):.7f},{float(r['lon']):.7f},"
                   f"{float(r['alt_m']) / 0.3048:.1f},{heading:.1f},{heading:.1f},{float(r['gimbal_pitch_deg']):.1f},"
                   f"0.0,{video}")
    path.write_text("\n".join(out) + "\n", encoding="utf-8")


@pytest.fixture(scope="session")
def drone_flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A drone video with its telemetry and camera, as a user has them: a 30-frame ``tiny``
    ``crowdtrack sim`` clip renamed as DJI names it, its telemetry as a DJI subtitle file and as an
    AirData flight log, and its ``camera.json``."""
    from crowdtrack.jobs.simulate import simulate

    folder = tmp_path_factory.mktemp("drone-video")
    clip = simulate("tiny", folder / "clip", seed=0, frames=30)
    with open(clip / "telemetry.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    flight = folder / "flight"
    flight.mkdir()
    shutil.copy(clip / "tiny.mp4", flight / "DJI_0001.MP4")
    shutil.copy(clip / "camera.json", flight / "camera.json")
    _write_dji_srt(rows, flight / "DJI_0001.SRT")
    _write_airdata(rows, flight / "airdata.csv")
    return flight


#: Inputs a block may name after ``runnable:``: the fixture that makes them, copied into the folder.
SETUPS = {"drone-video": "drone_flight"}


# --- running the pages ---------------------------------------------------------------------------

def _pages_with_blocks() -> list[Path]:
    return [p for p in PAGES if runnable_blocks(p)]


def test_the_quick_starts_are_marked_runnable() -> None:
    """The extractor finds the pages' commands (a marker typo would otherwise test nothing)."""
    readme = runnable_blocks(ROOT / "README.md")
    assert {b.language for b in readme} == {"bash", "python"}
    assert any("crowdtrack track " in b.code for b in readme) and any("crowdtrack eval " in b.code for b in readme)
    assert len(runnable_blocks(ROOT / "docs" / "getting-started.md")) >= 5


def _run(block: Block, folder: Path) -> subprocess.CompletedProcess[str]:
    # One thread per process: torch's worker threads spin when the machine is busy (the localiser ran
    # 8x slower on a loaded two-core machine with two threads than with one), and the blocks
    # only have to run, not to be fast.
    env = dict(os.environ, OMP_NUM_THREADS="1",
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    if block.language == "bash":
        command = ["bash", "-e", "-o", "pipefail", "-c", block.code]
    else:
        script = folder / f"_block_{block.line}.py"
        script.write_text(block.code, encoding="utf-8")
        command = [sys.executable, script.name]
    return subprocess.run(command, cwd=folder, env=env, capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S,
                          check=False)


@pytest.mark.parametrize("page", _pages_with_blocks(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_runnable_block_of_the_page_runs(page: Path, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    ready: set[str] = set()
    for block in runnable_blocks(page):
        for setup in block.setups:
            assert setup in SETUPS, f"{block.where()}: unknown setup {setup!r} (known: {sorted(SETUPS)})"
            if setup not in ready:
                shutil.copytree(request.getfixturevalue(SETUPS[setup]), tmp_path, dirs_exist_ok=True)
                ready.add(setup)
        done = _run(block, tmp_path)
        assert done.returncode == 0, (f"{block.where()} exited with {done.returncode}:\n{block.code}\n"
                                      f"--- stdout ---\n{done.stdout[-3000:]}\n--- stderr ---\n{done.stderr[-3000:]}")


# --- the site without MkDocs --------------------------------------------------------------------

def _cli_reference() -> object:
    spec = importlib.util.spec_from_file_location("cli_reference", ROOT / "docs" / "hooks" / "cli_reference.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_command_line_reference_holds_every_command_and_option() -> None:
    import typer.main

    from crowdtrack.cli.app import app

    page = _cli_reference().render()  # type: ignore[attr-defined]
    root = typer.main.get_command(app)
    ctx = root.context_class(root, info_name="crowdtrack")
    leaves = []
    for name in root.list_commands(ctx):
        command = root.get_command(ctx, name)
        if hasattr(command, "list_commands"):
            sub_ctx = command.context_class(command, info_name=name, parent=ctx)
            leaves += [(f"{name} {sub}", command.get_command(sub_ctx, sub)) for sub in command.list_commands(sub_ctx)]
        else:
            leaves.append((name, command))
    assert len(leaves) >= 14
    for name, command in leaves:
        section = page.split(f"## `crowdtrack {name}`\n", 1)[1].split("\n## ", 1)[0]
        for param in command.params:
            for opt in [*param.opts, *param.secondary_opts]:
                shown = opt.upper() if param.param_type_name == "argument" else opt
                assert shown in section, f"crowdtrack {name}: {shown} missing from the CLI reference"
    assert "<seq>" not in page  # escaped, or the browser would read it as a tag


def test_the_docs_point_at_nothing_outside_the_repository() -> None:
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for outside in ("../shared", "/work/", "shared/specs"):
            assert outside not in text, f"{page.relative_to(ROOT)} points at {outside}"
    for module in (ROOT / "crowdtrack").rglob("*.py"):
        text = module.read_text(encoding="utf-8")
        assert "shared/specs" not in text and "../shared" not in text, f"{module.relative_to(ROOT)} cites ../shared"


def test_the_readmes_links_lead_somewhere() -> None:
    """README.md is read on the repository's page, outside the site's link check: its relative links
    (the docs pages, the picture) must name files that exist."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    local = [t.split("#", 1)[0] for t in targets if "://" not in t and not t.startswith("#")]
    assert local, "no relative link found"
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, f"README.md links to missing files: {missing}"
