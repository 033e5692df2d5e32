"""Every bad input to the command line is refused in one line, with exit code 2.

The promise tested (``crowdtrack.cli.app``): a missing file, a corrupt video, wrong columns, NaN,
extreme numbers, wrong telemetry, an unwritable output or an out-of-range option gets exactly one
line on stderr, ``crowdtrack: error: <where>: <problem>``, naming the file or option, and exit
code 2, before any work starts; never a Python traceback, never exit 0 with wrong or empty output,
never a run that exhausts memory or runs on for minutes. A refused run leaves no output behind
(no ``--out`` folder it created, no partial file).

Each case is one valid command line (on the tiny inputs of ``bad_inputs.build_world``) with one
bad thing in it. Cases that fail today are marked ``xfail(strict=True)`` with what happens now: the
to-do list. When a fix lands its case turns red (XPASS strict) and the mark comes off.

Most cases run in this process through typer's CliRunner (stderr kept apart from stdout; what C
libraries such as FFmpeg write straight to file descriptor 2 is captured too, and counts as stderr).
The cases with huge numbers run in a subprocess under a 2 GiB address-space limit and a time limit,
so that a run that would exhaust memory fails fast instead of taking the machine down. Both limits
are guards against runaway runs, not speed measurements: a refusal takes well under a second.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import stat
import subprocess
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from crowdtrack.cli.app import app
from crowdtrack.io.weights import SHIPPED_CLASSIFIER, SHIPPED_LOCALISER
from tests.cli import bad_inputs as b
from tests.cli.bad_inputs import World

# ---- running one case -----------------------------------------------------------------------------------------

#: Address space of a subprocess case (the brief's 2 GB): a run that needs more fails at once.
ISOLATED_AS_BYTES = 2 * 1024**3
#: A subprocess case that has not finished by then is a runaway (a refusal takes about a second,
#: most of it Python starting up).
ISOLATED_LIMIT_S = 60
#: The same guard for in-process cases (they are all tiny; only a hang gets here).
IN_PROCESS_LIMIT_S = 120
#: Address space an in-process case may add to the test process (the machine has 24 GiB).
IN_PROCESS_HEADROOM_BYTES = 4 * 1024**3
#: Warnings a user does not see by default.
QUIET_WARNINGS = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)
ENTRY = "from crowdtrack.cli.app import main; main()"


@dataclass(frozen=True)
class Case:
    """One bad command line.

    Attributes:
        argv: builds the arguments from the shared inputs and the case's own folder (where it
            writes its bad file).
        names: what the error line must contain to name the culprit (the file's name or the
            option), or alternatives of which one must be there.
        absent: paths under the case folder that a refused run must not leave behind (the output
            folder by default: a refused run creates nothing).
        isolated: run in a subprocess under the address-space limit (huge numbers).
        warns: the input is usable in part (a video that decodes short of the frames its container
            lists, or with damaged frames): the run does what it can and exits 0, with exactly one
            line on stderr, ``crowdtrack: warning: <file>: <what was found>``.
    """

    argv: Callable[[World, Path], list[str]]
    names: str | tuple[str, ...]
    absent: tuple[str, ...] = ("out",)
    isolated: bool = False
    warns: bool = False


@dataclass(frozen=True)
class Outcome:
    code: int | None  # None: ran past the time limit
    stdout: str
    stderr: str


class RanTooLongError(Exception):
    """An in-process case still running at the time limit."""


@contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    def stop(signum: int, frame: object) -> None:
        raise RanTooLongError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextmanager
def _memory_limit(headroom: int) -> Iterator[None]:
    """Cap this process's address space at its current size plus ``headroom`` (a runaway
    allocation then raises MemoryError instead of exhausting the machine)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    pages = int(Path("/proc/self/statm").read_text().split()[0])
    limit = pages * resource.getpagesize() + headroom
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def run_in_process(argv: list[str], capfd: pytest.CaptureFixture[str]) -> Outcome:
    capfd.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with _memory_limit(IN_PROCESS_HEADROOM_BYTES), _time_limit(IN_PROCESS_LIMIT_S):
            result = CliRunner().invoke(app, argv)
    native = capfd.readouterr()  # what C code wrote to the file descriptors themselves
    stderr = result.stderr + native.err
    stderr += "".join(f"{w.category.__name__}: {w.message}\n" for w in caught
                      if not issubclass(w.category, QUIET_WARNINGS))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        stderr += "Traceback (most recent call last):\n" + "".join(traceback.format_exception(result.exception))
    return Outcome(result.exit_code, result.stdout + native.out, stderr)


def _limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ISOLATED_AS_BYTES, ISOLATED_AS_BYTES))


def run_isolated(argv: list[str]) -> Outcome:
    try:
        proc = subprocess.run([sys.executable, "-c", ENTRY, *argv], capture_output=True, text=True,
                              timeout=ISOLATED_LIMIT_S, preexec_fn=_limit_address_space, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as err:
        def text(data: bytes | str | None) -> str:
            return data.decode(errors="replace") if isinstance(data, bytes) else data or ""

        return Outcome(None, text(err.stdout), text(err.stderr))
    return Outcome(proc.returncode, proc.stdout, proc.stderr)


def _observed(o: Outcome) -> str:
    """One line on what happened, for the failure message."""
    lines = [ln for ln in o.stderr.splitlines() if ln.strip()]
    if o.code is None:
        return f"ran past {ISOLATED_LIMIT_S} s"
    last = lines[-1] if lines else ""
    return f"exit {o.code}, {len(lines)} stderr lines, last: {last[:300]!r}"


@pytest.fixture(scope="session")
def world(tmp_path_factory: pytest.TempPathFactory) -> World:
    return b.build_world(tmp_path_factory.mktemp("bad-inputs-world"))


# ---- the cases --------------------------------------------------------------------------------------------------

#: What the cases that fail today do instead (``xfail(strict=True)`` with this reason), by kind of
#: failure: the to-do list. A fix turns its case into a strict XPASS, and its line comes out of here.
#: Empty: every case passes.
TODAY: dict[str, str] = {}

CASES: list[object] = []


def case(id: str, names: str | tuple[str, ...], argv: Callable[[World, Path], list[str]], *,
         absent: tuple[str, ...] = ("out",), isolated: bool = False, warns: bool = False) -> None:
    """Add a case to the table (``xfail`` with its reason when it is in :data:`TODAY`)."""
    marks = [pytest.mark.xfail(strict=True, reason=TODAY[id])] if id in TODAY else []
    CASES.append(pytest.param(Case(argv, names, () if warns else absent, isolated, warns), id=id, marks=marks))


def out_of(t: Path) -> str:
    """The case's output path (a refused run must not create it)."""
    return str(t / "out")


def mkdir(path: Path) -> str:
    """Make a folder; returns it as text."""
    path.mkdir(parents=True, exist_ok=True)
    return str(path)


HUGE = "2000000000"
UNCREATABLE, UNWRITABLE, FULL = b.UNCREATABLE, b.UNWRITABLE_FILE, b.FULL_DEVICE
NOT_UTF8 = b"\xff\xfe\x00\x9c garbage \xc3\x28\n"

# -- eval -----------------------------------------------------------------------------------------------------------


def ev(w: World, t: Path, *, gt: str | None = None, pred: str | None = None, extra: tuple[str, ...] = ()) -> list[str]:
    return ["eval", "--gt", gt or str(w.gt), "--pred", pred or str(w.pred), *extra]


def ev_pred(row: str) -> Callable[[World, Path], list[str]]:
    return lambda w, t: ev(w, t, pred=b.pred_copy(w, t, b.with_row(w, row)))


def ev_gt(*, seqinfo: str | bytes | None = None, gt_txt: str | bytes | None = None,
          drop: tuple[str, ...] = ()) -> Callable[[World, Path], list[str]]:
    return lambda w, t: ev(w, t, gt=b.gt_copy(w, t, seqinfo=seqinfo, gt_txt=gt_txt, drop=drop))


def ev_seqmap(content: str | bytes) -> Callable[[World, Path], list[str]]:
    return lambda w, t: ev(w, t, extra=("--seqmap", b.write(t / "seqmap.txt", content)))


case("eval-gt-missing", "nope", lambda w, t: ev(w, t, gt=str(t / "nope")))
case("eval-gt-is-a-file", "a-file", lambda w, t: ev(w, t, gt=b.a_file(t)))
case("eval-gt-empty-folder", "empty", lambda w, t: ev(w, t, gt=mkdir(t / "empty")))
case("eval-gt-is-a-sequence-folder", "tiny", lambda w, t: ev(w, t, gt=str(w.gt / "tiny")))
case("eval-gt-sequence-without-seqinfo", "seqinfo.ini", ev_gt(drop=("seqinfo.ini",)))
case("eval-pred-missing", "nope", lambda w, t: ev(w, t, pred=str(t / "nope")))
case("eval-pred-is-a-file", "a-file", lambda w, t: ev(w, t, pred=b.a_file(t)))
case("eval-pred-extra-sequence", "extra.txt",
     lambda w, t: ev(w, t, pred=b.pred_copy(w, t, w.gt_txt.read_text(), name="extra.txt")))
case("eval-pred-sequence-missing", "tiny2.txt", lambda w, t: ev(w, t, pred=b.pred_copy(w, t, drop=("tiny2.txt",))))
case("eval-pred-file-is-a-folder", "tiny2.txt",
     lambda w, t: ev(w, t, pred=(p := b.pred_copy(w, t, drop=("tiny2.txt",)), mkdir(Path(p) / "tiny2.txt"))[0]))
case("eval-pred-too-few-columns", "tiny2.txt", ev_pred("2,99,5,5"))
case("eval-pred-semicolons", "tiny2.txt", lambda w, t: ev(w, t, pred=b.pred_copy(w, t, "1;1;5;5;20;20;1\n")))
case("eval-pred-not-a-number", "tiny2.txt", ev_pred("2,99,abc,5,20,20,1,-1,-1,-1"))
case("eval-pred-empty-field", "tiny2.txt", ev_pred("2,99,,5,20,20,1,-1,-1,-1"))
case("eval-pred-nan", "tiny2.txt", ev_pred("2,99,nan,5,20,20,1,-1,-1,-1"))
case("eval-pred-inf", "tiny2.txt", ev_pred("2,99,5,inf,20,20,1,-1,-1,-1"))
case("eval-pred-x-1e300", "tiny2.txt", ev_pred("2,99,1e300,5,20,20,1,-1,-1,-1"))
case("eval-pred-y-minus-1e300", "tiny2.txt", ev_pred("2,99,5,-1e300,20,20,1,-1,-1,-1"))
case("eval-pred-width-1e300", "tiny2.txt", ev_pred("2,99,5,5,1e300,20,1,-1,-1,-1"))
case("eval-pred-header-line", "tiny2.txt", lambda w, t: ev(w, t, pred=b.pred_copy(
    w, t, "frame,id,x,y,w,h,conf,class,visibility,unused\n" + w.gt_txt.read_text())))
case("eval-pred-frame-0", "tiny2.txt", ev_pred("0,99,5,5,20,20,1,-1,-1,-1"))
case("eval-pred-frame-beyond-length", "tiny2.txt", ev_pred("6,99,5,5,20,20,1,-1,-1,-1"))
case("eval-pred-frame-fraction", "tiny2.txt", ev_pred("2.5,99,5,5,20,20,1,-1,-1,-1"))
case("eval-pred-id-negative", "tiny2.txt", ev_pred("2,-1,5,5,20,20,1,-1,-1,-1"))
case("eval-pred-id-too-large", "tiny2.txt", ev_pred(f"2,{2**24},5,5,20,20,1,-1,-1,-1"))
case("eval-pred-duplicate-id", "tiny2.txt", lambda w, t: ev(w, t, pred=b.pred_copy(
    w, t, b.with_row(w, b.gt_rows(w)[0], at=0))))
case("eval-pred-not-utf8", "tiny2.txt", lambda w, t: ev(w, t, pred=b.pred_copy(w, t, NOT_UTF8)))
case("eval-gt-nan", "gt.txt",
     lambda w, t: ev(w, t, gt=b.gt_copy(w, t, gt_txt=b.with_row(w, "2,99,nan,5,20,20,1,-1,-1,-1"))))
case("eval-gt-x-1e300", "gt.txt",
     lambda w, t: ev(w, t, gt=b.gt_copy(w, t, gt_txt=b.with_row(w, "2,99,1e300,5,20,20,1,-1,-1,-1"))))
case("eval-gt-not-utf8", "gt.txt", ev_gt(gt_txt=NOT_UTF8))
case("eval-seqinfo-not-ini", "seqinfo.ini", ev_gt(seqinfo="this is not an ini file\nseqLength = 5\n"))
case("eval-seqinfo-duplicate-key", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo(extra="seqLength=7\n")))
case("eval-seqinfo-no-sequence-section", "seqinfo.ini", ev_gt(seqinfo="[Other]\nseqLength=5\n"))
case("eval-seqinfo-no-length", "seqinfo.ini", ev_gt(seqinfo="[Sequence]\nname=tiny\nimWidth=320\n"))
case("eval-seqinfo-length-text", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo("five")))
case("eval-seqinfo-length-zero", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo(0)))
case("eval-seqinfo-length-negative", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo(-5)))
case("eval-seqinfo-length-fraction", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo("5.5")))
case("eval-seqinfo-length-huge", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo(HUGE)), isolated=True)
case("eval-seqinfo-width-negative", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo(width=-320)))
case("eval-seqinfo-not-utf8", "seqinfo.ini", ev_gt(seqinfo=b"[Sequence]\nname=\xff\xfe\nseqLength=5\n"))
case("eval-seqinfo-is-a-folder", "seqinfo.ini", lambda w, t: ev(
    w, t, gt=(g := b.gt_copy(w, t, drop=("seqinfo.ini",)), mkdir(Path(g) / "tiny2" / "seqinfo.ini"))[0]))
case("eval-seqmap-missing", "nope.txt", lambda w, t: ev(w, t, extra=("--seqmap", str(t / "nope.txt"))))
case("eval-seqmap-no-header", "seqmap.txt", ev_seqmap("tiny\ntiny2\n"))
case("eval-seqmap-empty", "seqmap.txt", ev_seqmap(""))
case("eval-seqmap-header-only", "seqmap.txt", ev_seqmap("name\n"))
case("eval-seqmap-unknown-sequence", "seqmap.txt", ev_seqmap("name\ntiny\nnope\n"))
case("eval-seqmap-sequence-twice", "seqmap.txt", ev_seqmap("name\ntiny\ntiny\n"))
case("eval-seqmap-not-utf8", "seqmap.txt", ev_seqmap(b"name\n\xff\xfetiny\n"))
case("eval-seqmap-is-a-folder", "seqmap-dir", lambda w, t: ev(w, t, extra=("--seqmap", mkdir(t / "seqmap-dir"))))
case("eval-json-is-a-folder", "json-dir", lambda w, t: ev(w, t, extra=("--json", mkdir(t / "json-dir"))))
case("eval-json-folder-missing", "r.json", lambda w, t: ev(w, t, extra=("--json", str(t / "no" / "r.json"))))
case("eval-json-under-a-file", "r.json", lambda w, t: ev(w, t, extra=("--json", str(Path(b.a_file(t)) / "r.json"))))
case("eval-json-uncreatable", "crowdtrack-bad-inputs", lambda w, t: ev(w, t, extra=("--json", UNCREATABLE + ".json")))
case("eval-json-unwritable", UNWRITABLE, lambda w, t: ev(w, t, extra=("--json", UNWRITABLE)))
case("eval-json-disk-full", FULL, lambda w, t: ev(w, t, extra=("--json", FULL)))
case("eval-jobs-zero", "jobs", lambda w, t: ev(w, t, extra=("--jobs", "0")))
case("eval-jobs-negative", "jobs", lambda w, t: ev(w, t, extra=("--jobs", "-3")))

# -- eval-loc -------------------------------------------------------------------------------------------------------


def el(w: World, t: Path, *, gt: str | None = None, dets: str | None = None, extra: tuple[str, ...] = ()) -> list[str]:
    return ["eval-loc", "--gt", gt or str(w.gt), "--dets", dets or str(w.pred), *extra]


def el_dets(row: str) -> Callable[[World, Path], list[str]]:
    return lambda w, t: el(w, t, dets=b.pred_copy(w, t, b.with_row(w, row), folder="dets"))


case("eval-loc-gt-missing", "nope", lambda w, t: el(w, t, gt=str(t / "nope")))
case("eval-loc-dets-missing", "nope", lambda w, t: el(w, t, dets=str(t / "nope")))
case("eval-loc-dets-sequence-missing", "tiny2.txt",
     lambda w, t: el(w, t, dets=b.pred_copy(w, t, drop=("tiny2.txt",), folder="dets")))
case("eval-loc-dets-too-few-columns", "tiny2.txt", el_dets("2,1,5"))
case("eval-loc-dets-nan", "tiny2.txt", el_dets("2,1,5,nan,20,20,1,-1,-1,-1"))
case("eval-loc-dets-x-1e300", "tiny2.txt", el_dets("2,1,1e300,5,20,20,1,-1,-1,-1"))
case("eval-loc-dets-conf-inf", "tiny2.txt", el_dets("2,1,5,5,20,20,inf,-1,-1,-1"))
case("eval-loc-dets-frame-beyond-length", "tiny2.txt", el_dets("9,1,5,5,20,20,1,-1,-1,-1"))
case("eval-loc-seqmap-not-utf8", "seqmap.txt",
     lambda w, t: el(w, t, extra=("--seqmap", b.write(t / "seqmap.txt", b"name\n\xff\xfe\n"))))
case("eval-loc-json-under-a-file", "r.json",
     lambda w, t: el(w, t, extra=("--json", str(Path(b.a_file(t)) / "r.json"))))
case("eval-loc-json-uncreatable", "crowdtrack-bad-inputs",
     lambda w, t: el(w, t, extra=("--json", UNCREATABLE + ".json")))

# -- perturb --------------------------------------------------------------------------------------------------------


def pt(w: World, t: Path, *extra: str, gt: str | None = None, out: str | None = None) -> list[str]:
    return ["perturb", "--gt", gt or str(w.gt), "--out", out or out_of(t), *extra]


case("perturb-gt-missing", "nope", lambda w, t: pt(w, t, gt=str(t / "nope")))
case("perturb-gt-second-sequence-nan", "gt.txt",
     lambda w, t: pt(w, t, gt=b.gt_copy(w, t, gt_txt=b.with_row(w, "2,99,nan,5,20,20,1,-1,-1,-1"))))
case("perturb-gt-x-1e300", "gt.txt",
     lambda w, t: pt(w, t, gt=b.gt_copy(w, t, gt_txt=b.with_row(w, "2,99,1e300,5,20,20,1,-1,-1,-1"))))
case("perturb-out-is-a-file", "a-file", lambda w, t: pt(w, t, out=b.a_file(t)), absent=())
case("perturb-out-under-a-file", "a-file", lambda w, t: pt(w, t, out=str(Path(b.a_file(t)) / "out")))
case("perturb-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: pt(w, t, out=UNCREATABLE))
case("perturb-seed-negative", "seed", lambda w, t: pt(w, t, "--seed", "-1"))
case("perturb-jitter-negative", ("--jitter-px", "jitter_px"), lambda w, t: pt(w, t, "--jitter-px", "-1"))
case("perturb-jitter-nan", ("--jitter-px", "jitter_px"), lambda w, t: pt(w, t, "--jitter-px", "nan"))
case("perturb-jitter-inf", ("--jitter-px", "jitter_px"), lambda w, t: pt(w, t, "--jitter-px", "inf"))
case("perturb-miss-rate-above-1", ("--miss-rate", "miss_rate"), lambda w, t: pt(w, t, "--miss-rate", "2"))
case("perturb-miss-rate-nan", ("--miss-rate", "miss_rate"), lambda w, t: pt(w, t, "--miss-rate", "nan"))
case("perturb-fragment-rate-negative", ("--fragment-rate", "fragment_rate"),
     lambda w, t: pt(w, t, "--fragment-rate", "-0.1"))
case("perturb-swap-rate-above-1", ("--swap-rate", "swap_rate"), lambda w, t: pt(w, t, "--swap-rate", "1.5"))
case("perturb-false-track-ratio-negative", ("--false-track-ratio", "false_track_ratio"),
     lambda w, t: pt(w, t, "--false-track-ratio", "-1"))
case("perturb-false-track-ratio-1e12", ("--false-track-ratio", "false_track_ratio"),
     lambda w, t: pt(w, t, "--false-track-ratio", "1e12"), isolated=True)
case("perturb-seqinfo-length-huge", "seqinfo.ini",
     lambda w, t: pt(w, t, gt=b.gt_copy(w, t, seqinfo=b.seqinfo(HUGE))), isolated=True)

# -- sample ---------------------------------------------------------------------------------------------------------

case("sample-out-is-a-file", "a-file", lambda w, t: ["sample", b.a_file(t)], absent=())
case("sample-out-under-a-file", "a-file", lambda w, t: ["sample", str(Path(b.a_file(t)) / "out")])
case("sample-out-not-empty", "full", lambda w, t: ["sample", (b.a_file(t / "full"), str(t / "full"))[1]], absent=())
case("sample-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: ["sample", UNCREATABLE])

# -- sim ------------------------------------------------------------------------------------------------------------


def sm(t: Path, *extra: str, out: str | None = None) -> list[str]:
    return ["sim", "--out", out or out_of(t), "--frames", "5", *extra]


def sm_yaml(changes: dict | None = None, *, text: str | bytes | None = None) -> Callable[[World, Path], list[str]]:
    return lambda w, t: ["sim", "--out", out_of(t), "--preset", b.sim_yaml(t, changes, text=text)]


case("sim-preset-unknown", "preset", lambda w, t: sm(t, "--preset", "nope"))
case("sim-preset-file-missing", "nope.yaml", lambda w, t: sm(t, "--preset", str(t / "nope.yaml")))
case("sim-preset-is-a-folder", "dir.yaml", lambda w, t: sm(t, "--preset", mkdir(t / "dir.yaml")))
case("sim-preset-malformed-yaml", "preset.yaml", sm_yaml(text="name: tiny\nframes: [5, 6\ncamera: {width: 320\n"))
case("sim-preset-not-utf8", "preset.yaml", sm_yaml(text=b"name: tiny\nframes: 5\n# \xff\xfe\n"))
case("sim-preset-not-a-mapping", "preset.yaml", sm_yaml(text="- tiny\n- 5\n"))
case("sim-preset-empty", "preset.yaml", sm_yaml(text=""))
case("sim-preset-unknown-key", "preset.yaml", sm_yaml({"framez": 5}))
case("sim-preset-frames-text", "preset.yaml", sm_yaml({"frames": "many"}))
case("sim-preset-frames-zero", "preset.yaml", sm_yaml({"frames": 0}))
case("sim-preset-frames-huge", "preset.yaml", sm_yaml({"frames": int(HUGE)}), isolated=True)
case("sim-preset-fps-nan", "preset.yaml", sm_yaml({"fps": float("nan")}))
case("sim-preset-hfov-zero", "preset.yaml", sm_yaml({"camera": {"hfov_deg": 0.0}}))
case("sim-preset-hfov-200", "preset.yaml", sm_yaml({"camera": {"hfov_deg": 200.0}}))
case("sim-preset-odd-width", "preset.yaml", sm_yaml({"camera": {"width": 321}}))
case("sim-preset-huge-image", "preset.yaml", sm_yaml({"camera": {"width": 200000, "height": 200000}}), isolated=True)
case("sim-preset-crowd-huge", "preset.yaml", sm_yaml({"crowd": {"people": 10**9}}), isolated=True)
case("sim-preset-altitude-1e300", "preset.yaml", sm_yaml({"flight": {"altitude_m": 1e300}}), isolated=True)
case("sim-preset-altitude-negative", "preset.yaml", sm_yaml({"flight": {"altitude_m": -30.0}}))
case("sim-preset-trajectories-missing", "nope.txt", sm_yaml({"trajectories": {"path": "nope.txt"}}))
case("sim-frames-zero", "frames", lambda w, t: ["sim", "--out", out_of(t), "--frames", "0"])
case("sim-frames-negative", "frames", lambda w, t: ["sim", "--out", out_of(t), "--frames", "-5"])
case("sim-frames-huge", "frames", lambda w, t: ["sim", "--out", out_of(t), "--frames", HUGE], isolated=True)
case("sim-seed-negative", "seed", lambda w, t: sm(t, "--seed", "-1"))
case("sim-name-with-slash", "name", lambda w, t: sm(t, "--name", "a/b"))
case("sim-name-empty", "name", lambda w, t: sm(t, "--name", ""))
case("sim-name-dot-dot", "name", lambda w, t: sm(t, "--name", ".."))
case("sim-out-is-a-file", "a-file", lambda w, t: sm(t, out=b.a_file(t)), absent=())
case("sim-out-under-a-file", "a-file", lambda w, t: sm(t, out=str(Path(b.a_file(t)) / "out")))
case("sim-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: sm(t, out=UNCREATABLE))

# -- localise -------------------------------------------------------------------------------------------------------


def lc(w: World, t: Path, *extra: str, video: str | None = None, out: str | None = None) -> list[str]:
    return ["localise", video or str(w.video), "--out", out or out_of(t), *extra]


def lc_weights(make: Callable[[Path], str]) -> Callable[[World, Path], list[str]]:
    return lambda w, t: lc(w, t, "--weights", make(t))


case("localise-video-missing", "nope.mp4", lambda w, t: lc(w, t, video=str(t / "nope.mp4")))
case("localise-video-is-a-folder", "dir.mp4", lambda w, t: lc(w, t, video=mkdir(t / "dir.mp4")))
case("localise-video-is-text", "notes.mp4", lambda w, t: lc(w, t, video=b.write(t / "notes.mp4", "hello\n")))
case("localise-video-empty-file", "empty.mp4", lambda w, t: lc(w, t, video=b.write(t / "empty.mp4", b"")))
case("localise-video-truncated", "cut.mp4", lambda w, t: lc(w, t, video=b.truncated_video(w, t)))
case("localise-video-truncated-faststart", "cut-faststart.mp4",
     lambda w, t: lc(w, t, video=b.faststart_truncated_video(t)), warns=True)
case("localise-video-corrupt", "corrupt.mp4", lambda w, t: lc(w, t, video=b.corrupt_video(t)), warns=True)
case("localise-weights-missing", "nope.pt", lc_weights(lambda t: str(t / "nope.pt")))
case("localise-weights-text", "weights.pt", lc_weights(lambda t: b.write(t / "weights.pt", "not weights\n")))
case("localise-weights-text-starting-with-h", "weights.pt",
     lc_weights(lambda t: b.write(t / "weights.pt", "hello, these are no weights\n")))
case("localise-weights-empty-file", "weights.pt", lc_weights(lambda t: b.write(t / "weights.pt", b"")))
case("localise-weights-random-bytes", "weights.pt",
     lc_weights(lambda t: b.write(t / "weights.pt", bytes(range(256)) * 8)))
case("localise-weights-other-dict", "weights.pt", lc_weights(lambda t: b.torch_file(t, {"a": 1}, "weights.pt")))
case("localise-weights-a-tensor", "weights.pt", lc_weights(lambda t: b.torch_file(t, __import__("torch").zeros(3),
                                                                                   "weights.pt")))
case("localise-weights-dot-lite-bad-config", "weights.pt", lc_weights(lambda t: b.torch_file(
    t, {"architecture": "dot-lite", "model_config": {"bogus": 1}, "model": {}}, "weights.pt")))
case("localise-threshold-negative", "threshold", lambda w, t: lc(w, t, "--threshold", "-1"))
case("localise-threshold-nan", "threshold", lambda w, t: lc(w, t, "--threshold", "nan"))
case("localise-threshold-above-1", "threshold", lambda w, t: lc(w, t, "--threshold", "5"))
case("localise-batch-zero", "batch", lambda w, t: lc(w, t, "--batch", "0"))
case("localise-batch-negative", "batch", lambda w, t: lc(w, t, "--batch", "-2"))
case("localise-out-is-a-file", "a-file", lambda w, t: lc(w, t, out=b.a_file(t)), absent=())
case("localise-out-under-a-file", "a-file", lambda w, t: lc(w, t, out=str(Path(b.a_file(t)) / "out")))
case("localise-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: lc(w, t, out=UNCREATABLE))

# -- annotate -------------------------------------------------------------------------------------------------------


def an(w: World, t: Path, *extra: str, video: str | None = None, out: str | None = None) -> list[str]:
    """A valid annotate line but for ``extra``: without a server, so a wrong acceptance ends at once."""
    return ["annotate", video or str(w.video), "--out", out or out_of(t), "--frames", "3", "--no-serve", *extra]


case("annotate-video-missing", "nope.mp4", lambda w, t: an(w, t, video=str(t / "nope.mp4")))
case("annotate-video-is-text", "notes.mp4", lambda w, t: an(w, t, video=b.write(t / "notes.mp4", "hello\n")))
case("annotate-video-empty-folder", "empty", lambda w, t: an(w, t, video=mkdir(t / "empty")))
case("annotate-video-frame-not-an-image", "000002.jpg", lambda w, t: an(w, t, video=str(
    (f := b.frames_folder(w, t), b.write(f / "000002.jpg", "not an image\n"))[0])))
case("annotate-frames-zero", "frames", lambda w, t: an(w, t, "--frames", "0"))
case("annotate-frames-negative", "frames", lambda w, t: an(w, t, "--frames", "-2"))
case("annotate-frames-beyond-the-video", "frames", lambda w, t: an(w, t, "--frames", "6"))
case("annotate-frames-huge", "frames", lambda w, t: an(w, t, "--frames", HUGE))
case("annotate-port-negative", "port", lambda w, t: an(w, t, "--port", "-1"))
case("annotate-port-beyond-65535", "port", lambda w, t: an(w, t, "--port", "65536"))
case("annotate-weights-missing", "nope.pt", lambda w, t: an(w, t, "--weights", str(t / "nope.pt")))
case("annotate-weights-text", "weights.pt", lambda w, t: an(w, t, "--weights", b.write(t / "weights.pt", "no\n")))
case("annotate-out-is-a-file", "a-file", lambda w, t: an(w, t, out=b.a_file(t)), absent=())
case("annotate-out-under-a-file", "a-file", lambda w, t: an(w, t, out=str(Path(b.a_file(t)) / "out")))
case("annotate-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: an(w, t, out=UNCREATABLE))
case("annotate-out-holds-other-files", "tiny", lambda w, t: an(w, t, out=str(
    Path(b.write(t / "out" / "tiny" / "notes.txt", "mine\n")).parents[1])), absent=())

# -- detsim ---------------------------------------------------------------------------------------------------------


def ds(w: World, t: Path, *extra: str, gt: str | None = None, out: str | None = None) -> list[str]:
    return ["detsim", "--gt", gt or str(w.gt), "--out", out or out_of(t), *extra]


case("detsim-gt-missing", "nope", lambda w, t: ds(w, t, gt=str(t / "nope")))
case("detsim-gt-second-sequence-nan", "gt.txt",
     lambda w, t: ds(w, t, gt=b.gt_copy(w, t, gt_txt=b.with_row(w, "2,99,5,nan,20,20,1,-1,-1,-1"))))
case("detsim-gt-x-1e300", "gt.txt",
     lambda w, t: ds(w, t, gt=b.gt_copy(w, t, gt_txt=b.with_row(w, "2,99,1e300,5,20,20,1,-1,-1,-1"))))
case("detsim-preset-unknown", "preset", lambda w, t: ds(w, t, "--preset", "nope"))
case("detsim-seed-negative", "seed", lambda w, t: ds(w, t, "--seed", "-1"))
case("detsim-out-is-a-file", "a-file", lambda w, t: ds(w, t, out=b.a_file(t)), absent=())
case("detsim-out-under-a-file", "a-file", lambda w, t: ds(w, t, out=str(Path(b.a_file(t)) / "out")))
case("detsim-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: ds(w, t, out=UNCREATABLE))
case("detsim-seqinfo-length-huge", "seqinfo.ini",
     lambda w, t: ds(w, t, gt=b.gt_copy(w, t, seqinfo=b.seqinfo(HUGE))), isolated=True)

# -- track-dets -----------------------------------------------------------------------------------------------------


def td(w: World, t: Path, *extra: str, dets: str | None = None, out: str | None = None,
       size: bool = True) -> list[str]:
    return ["track-dets", "--dets", dets or str(w.pred), "--out", out or out_of(t),
            *(("--frame-size", "320x180") if size else ()), *extra]


def td_dets(content: str | bytes) -> Callable[[World, Path], list[str]]:
    return lambda w, t: td(w, t, dets=b.pred_copy(w, t, content, folder="dets"))


def alt_folder(t: Path, tiny: str, tiny2: str | None = None) -> str:
    b.write(t / "alt" / "tiny.txt", tiny)
    if tiny2 is not None:
        b.write(t / "alt" / "tiny2.txt", tiny2)
    return str(t / "alt")


case("track-dets-dets-missing", "nope", lambda w, t: td(w, t, dets=str(t / "nope")))
case("track-dets-dets-empty-folder", "empty", lambda w, t: td(w, t, dets=mkdir(t / "empty")))
case("track-dets-dets-second-file-nan", "tiny2.txt",
     lambda w, t: td(w, t, dets=b.pred_copy(w, t, b.with_row(w, "2,1,nan,5,20,20,1,-1,-1,-1"), folder="dets")))
case("track-dets-dets-x-1e300", "tiny2.txt",
     lambda w, t: td(w, t, dets=b.pred_copy(w, t, b.with_row(w, "2,1,1e300,5,20,20,1,-1,-1,-1"), folder="dets")))
case("track-dets-dets-too-few-columns", "tiny2.txt", td_dets("1,1,5,5\n"))
case("track-dets-dets-not-utf8", "tiny2.txt", td_dets(NOT_UTF8))
case("track-dets-dets-frame-huge", "tiny2.txt", td_dets(f"{HUGE},1,5,5,20,20,1,-1,-1,-1\n"), isolated=True)
case("track-dets-out-is-a-file", "a-file", lambda w, t: td(w, t, out=b.a_file(t)), absent=())
case("track-dets-out-under-a-file", "a-file", lambda w, t: td(w, t, out=str(Path(b.a_file(t)) / "out")))
case("track-dets-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: td(w, t, out=UNCREATABLE))
case("track-dets-preset-unknown", "preset", lambda w, t: td(w, t, "--preset", "nope"))
case("track-dets-method-unknown", "method", lambda w, t: td(w, t, "--method", "magic"))
case("track-dets-altitude-negative", "altitude", lambda w, t: td(w, t, "--altitude", "-5"))
case("track-dets-altitude-zero", "altitude", lambda w, t: td(w, t, "--altitude", "0"))
case("track-dets-altitude-nan", "altitude", lambda w, t: td(w, t, "--altitude", "nan"))
case("track-dets-altitude-inf", "altitude", lambda w, t: td(w, t, "--altitude", "inf"))
case("track-dets-altitude-1e300", "altitude", lambda w, t: td(w, t, "--altitude", "1e300"))
case("track-dets-altitude-dronecrowd-unknown-sequence", "tiny", lambda w, t: td(w, t, "--altitude", "dronecrowd"))
case("track-dets-altitude-folder-missing", "nope", lambda w, t: td(w, t, "--altitude", str(t / "nope")))
case("track-dets-altitude-file-missing", "tiny2.txt", lambda w, t: td(w, t, "--altitude", alt_folder(t, "30\n" * 5)))
case("track-dets-altitude-file-wrong-count", "tiny2.txt",
     lambda w, t: td(w, t, "--altitude", alt_folder(t, "30\n" * 5, "30\n" * 3)))
case("track-dets-altitude-file-nan", "tiny2.txt",
     lambda w, t: td(w, t, "--altitude", alt_folder(t, "30\n" * 5, "30\n30\nnan\n30\n30\n")))
case("track-dets-altitude-file-text", "tiny2.txt",
     lambda w, t: td(w, t, "--altitude", alt_folder(t, "30\n" * 5, "30\nhigh\n30\n30\n30\n")))
case("track-dets-frame-size-zero", "frame-size", lambda w, t: td(w, t, "--frame-size", "0x0", size=False))
case("track-dets-frame-size-one-number", "frame-size", lambda w, t: td(w, t, "--frame-size", "1920", size=False))
case("track-dets-frame-size-negative", "frame-size", lambda w, t: td(w, t, "--frame-size", "-320x180", size=False))
case("track-dets-no-frame-size", "frame-size", lambda w, t: td(w, t, size=False))
case("track-dets-set-unknown-field", "gate", lambda w, t: td(w, t, "--set", "gate=3"))
case("track-dets-set-bad-value", "max_age", lambda w, t: td(w, t, "--set", "lifecycle.max_age=soon"))
case("track-dets-set-nan", "low_score", lambda w, t: td(w, t, "--set", "scores.low_score=.nan"))
case("track-dets-set-with-gog", "set", lambda w, t: td(w, t, "--method", "gog", "--set", "lifecycle.max_age=3"))
case("track-dets-gt-missing", "nope", lambda w, t: td(w, t, "--gt", str(t / "nope")))
case("track-dets-gt-seqinfo-malformed", "seqinfo.ini",
     lambda w, t: td(w, t, "--gt", b.gt_copy(w, t, seqinfo="[Sequence\nseqLength=5\n")))
case("track-dets-gt-seqinfo-length-huge", "seqinfo.ini",
     lambda w, t: td(w, t, "--gt", b.gt_copy(w, t, seqinfo=b.seqinfo(HUGE))), isolated=True)

# -- ablation -------------------------------------------------------------------------------------------------------


def ab(t: Path, data: str, *extra: str, out: str | None = None) -> list[str]:
    return ["ablation", "--data", data, "--out", out or out_of(t), *extra]


def ab_data(w: World, t: Path, change: Callable[[Path], object] | None = None) -> str:
    clip = b.clip_copy(w, t)
    if change is not None:
        change(clip)
    return str(t / "data")


case("ablation-data-missing", "nope", lambda w, t: ab(t, str(t / "nope")))
case("ablation-data-no-sequence", "empty", lambda w, t: ab(t, mkdir(t / "empty")))
case("ablation-sim-yaml-malformed", "sim.yaml",
     lambda w, t: ab(t, ab_data(w, t, lambda c: b.write(c / "sim.yaml", "preset: [tiny\n"))))
case("ablation-video-missing", "tiny.mp4", lambda w, t: ab(t, ab_data(w, t, lambda c: (c / "tiny.mp4").unlink())))
case("ablation-video-truncated", "tiny.mp4",
     lambda w, t: ab(t, ab_data(w, t, lambda c: b.write(c / "tiny.mp4", (c / "tiny.mp4").read_bytes()[:4000]))))
case("ablation-gt-nan", "gt.txt", lambda w, t: ab(t, ab_data(
    w, t, lambda c: b.write(c / "gt" / "gt.txt", b.with_row(w, "2,99,nan,5,20,20,1,-1,-1,-1")))))
case("ablation-telemetry-altitude-negative", "telemetry.csv", lambda w, t: ab(t, ab_data(
    w, t, lambda c: b.write(c / "telemetry.csv", w.telemetry.read_text().replace(",30.0,", ",-30.0,")))))
case("ablation-out-is-a-file", "a-file", lambda w, t: ab(t, ab_data(w, t), out=b.a_file(t)), absent=())
case("ablation-out-under-a-file", "a-file", lambda w, t: ab(t, ab_data(w, t), out=str(Path(b.a_file(t)) / "out")))
case("ablation-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: ab(t, ab_data(w, t), out=UNCREATABLE))
case("ablation-json-under-a-file", "r.json",
     lambda w, t: ab(t, ab_data(w, t), "--json", str(Path(b.a_file(t)) / "r.json")))
case("ablation-json-uncreatable", "crowdtrack-bad-inputs",
     lambda w, t: ab(t, ab_data(w, t), "--json", UNCREATABLE + ".json"))

# -- batch ----------------------------------------------------------------------------------------------------------


def bt(t: Path, manifest: str, *extra: str, out: str | None = None) -> list[str]:
    return ["batch", manifest, "--out", out or out_of(t), "--workers", "1", *extra]


def bt_csv(w: World, t: Path, text: str) -> str:
    """A CSV manifest in the case folder; ``{video}`` and ``{telemetry}`` stand for the shared clip's."""
    return b.write(t / "list.csv", text.format(video=w.video, telemetry=w.telemetry))


case("batch-manifest-missing", "nope", lambda w, t: bt(t, str(t / "nope")))
case("batch-manifest-no-source", "empty", lambda w, t: bt(t, mkdir(t / "empty")))
case("batch-manifest-not-csv-or-yaml", "a-file", lambda w, t: bt(t, b.a_file(t)))
case("batch-csv-unknown-column", "colour", lambda w, t: bt(t, bt_csv(w, t, "source,colour\n{video},red\n")))
case("batch-csv-source-missing", "nope.mp4", lambda w, t: bt(t, bt_csv(w, t, "source\n{video}\nnope.mp4\n")))
case("batch-csv-repeated-name", "list.csv",
     lambda w, t: bt(t, bt_csv(w, t, "source,name\n{video},x\n{video},x\n")))
case("batch-csv-bad-setting", "gate.radius_px",
     lambda w, t: bt(t, bt_csv(w, t, "source,set\n{video},gate.radius_px=-1\n")))
case("batch-csv-bad-lag", "lag", lambda w, t: bt(t, bt_csv(w, t, "source,lag\n{video},soon\n")))
case("batch-csv-not-utf8", "list.csv", lambda w, t: bt(t, b.write(t / "list.csv", NOT_UTF8)))
case("batch-yaml-malformed", "list.yaml", lambda w, t: bt(t, b.write(t / "list.yaml", "sources: [a\n")))
case("batch-workers-zero", "--workers", lambda w, t: bt(t, str(w.clip.parent), "--workers", "0"))
case("batch-address-malformed", "--address", lambda w, t: bt(t, str(w.clip.parent), "--address", "nowhere"))
case("batch-address-unreachable", "--address", lambda w, t: bt(t, str(w.clip.parent), "--address", "127.0.0.1:1"))
case("batch-resume-no-batch", "out", lambda w, t: bt(t, str(w.clip.parent), "--resume"))
case("batch-out-is-a-file", "a-file", lambda w, t: bt(t, str(w.clip.parent), out=b.a_file(t)), absent=())
case("batch-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: bt(t, str(w.clip.parent), out=UNCREATABLE))

# -- geo ------------------------------------------------------------------------------------------------------------


def geo(w: World, t: Path, *extra: str, tracks: str | None = None, telemetry: str | None = None,
        camera: str | None = "clip", out: str | None = None) -> list[str]:
    cam = str(w.camera) if camera == "clip" else camera
    return ["geo", tracks or str(w.gt_txt), "--telemetry", telemetry or str(w.telemetry), "--out", out or out_of(t),
            *(("--camera", cam) if cam else ()), *extra]


def geo_tracks(content: str | bytes) -> Callable[[World, Path], list[str]]:
    return lambda w, t: geo(w, t, tracks=b.write(t / "tracks.txt", content))


def geo_tel(**change: object) -> Callable[[World, Path], list[str]]:
    return lambda w, t: geo(w, t, telemetry=b.telemetry_with(w, t, **change))  # type: ignore[arg-type]


def geo_tel_text(content: str | bytes, name: str = "flight.txt") -> Callable[[World, Path], list[str]]:
    return lambda w, t: geo(w, t, "--fps", "25", telemetry=b.write(t / name, content))


def geo_cam(doc: str | bytes) -> Callable[[World, Path], list[str]]:
    return lambda w, t: geo(w, t, camera=b.write(t / "cam.json", doc))


def geo_lines(content: str | bytes, name: str = "lines.yaml") -> Callable[[World, Path], list[str]]:
    return lambda w, t: geo(w, t, "--lines", b.write(t / name, content))


def srt_fixture(name: str) -> str:
    return (b.TELEMETRY_FIXTURES / name).read_text(encoding="utf-8")


CAMERA = '{"width": 320, "height": 180, "hfov_deg": %s}'

case("geo-tracks-missing", "nope.txt", lambda w, t: geo(w, t, tracks=str(t / "nope.txt")))
case("geo-tracks-nan", "tracks.txt", lambda w, t: geo_tracks(b.with_row(w, "2,99,nan,5,20,20,1,-1,-1,-1"))(w, t))
case("geo-tracks-x-1e300", "tracks.txt", lambda w, t: geo_tracks(b.with_row(w, "2,99,1e300,5,20,20,1,-1,-1,-1"))(w, t))
case("geo-tracks-not-utf8", "tracks.txt", geo_tracks(NOT_UTF8))
case("geo-tracks-too-few-columns", "tracks.txt", geo_tracks("1,1,5,5\n"))
case("geo-tracks-beyond-telemetry", "telemetry.csv",
     lambda w, t: geo_tracks(b.with_row(w, "500,99,5,5,20,20,1,-1,-1,-1", at=len(b.gt_rows(w))))(w, t))
case("geo-tracks-frame-huge", "tracks.txt", geo_tracks(f"{HUGE},1,5,5,20,20,1,-1,-1,-1\n"), isolated=True)
case("geo-telemetry-missing", "nope.csv", lambda w, t: geo(w, t, "--fps", "25", telemetry=str(t / "nope.csv")))
case("geo-telemetry-empty", "flight.txt", geo_tel_text(""))
case("geo-telemetry-unknown-format", "flight.txt", geo_tel_text("a,b\n1,2\n"))
case("geo-telemetry-not-utf8", "flight.txt", geo_tel_text(bytes(range(128, 256)) * 4))
case("geo-telemetry-format-name-unknown", ("telemetry-format", "telemetry format"),
     lambda w, t: geo(w, t, "--telemetry-format", "bogus"))
case("geo-telemetry-format-forced-wrong", "telemetry.csv", lambda w, t: geo(w, t, "--telemetry-format", "srt"))
case("geo-telemetry-header-only", "telemetry.csv", geo_tel(lines=["frame,time_s,lat,lon,alt_m"]))
case("geo-telemetry-column-missing", "telemetry.csv",
     lambda w, t: geo(w, t, telemetry=b.telemetry_with(
         w, t, lines=[",".join(r.split(",")[:4]) for r in b.telemetry_text(w)])))
case("geo-telemetry-lat-nan", "telemetry.csv", geo_tel(row=2, column="lat", value="nan"))
case("geo-telemetry-lat-text", "telemetry.csv", geo_tel(row=2, column="lat", value="north"))
case("geo-telemetry-lat-200", "telemetry.csv", geo_tel(row=2, column="lat", value="200"))
case("geo-telemetry-lon-1e300", "telemetry.csv", geo_tel(row=2, column="lon", value="1e300"))
case("geo-telemetry-altitude-negative", "telemetry.csv", geo_tel(row=2, column="alt_m", value="-30"))
case("geo-telemetry-altitude-1e300", "telemetry.csv", geo_tel(row=2, column="alt_m", value="1e300"))
case("geo-telemetry-altitude-inf", "telemetry.csv", geo_tel(row=2, column="alt_m", value="inf"))
case("geo-telemetry-heading-nan", "telemetry.csv", geo_tel(row=2, column="heading_deg", value="nan"))
case("geo-telemetry-time-backwards", "telemetry.csv", geo_tel(row=3, column="time_s", value="0.0"))
case("geo-telemetry-frames-skip", "telemetry.csv", geo_tel(row=3, column="frame", value="7"))
case("geo-telemetry-too-few-rows", "telemetry.csv", lambda w, t: geo(w, t, telemetry=b.telemetry_with(
    w, t, lines=b.telemetry_text(w)[:3])))
case("geo-srt-no-gps", "flight.srt", geo_tel_text("1\n00:00:00,000 --> 00:00:00,033\nF/2.8, ISO 100\n\n"
                                                  "2\n00:00:00,033 --> 00:00:00,066\nF/2.8, ISO 100\n\n", "flight.srt"))
case("geo-srt-latitude-nan", "flight.srt", lambda w, t: geo_tel_text(
    srt_fixture("dji_mini3_bracket.srt").replace("[latitude: 52.406413]", "[latitude: nan]"), "flight.srt")(w, t))
case("geo-srt-truncated-block", "flight.srt", lambda w, t: geo(
    w, t, "--fps", "25", "--heading", "0", telemetry=b.write(
        t / "flight.srt", srt_fixture("dji_mini2.srt").split("\n\n")[0] + "\n\n2\n00:00:00,0")))
case("geo-upcount-nan-row", "flight.txt",
     geo_tel_text("0.000,52.4064,16.9252,60.10\n0.033,nan,16.9252,60.10\n0.067,52.4065,16.9252,60.20\n"))
case("geo-upcount-altitude-feet", "flight.txt",
     geo_tel_text("0.000,52.4064,16.9252,6000\n0.033,52.4064,16.9252,6000\n0.067,52.4065,16.9252,6000\n"))
case("geo-flightreader-latitude-text", "flight.csv", lambda w, t: geo(w, t, "--fps", "25", telemetry=b.write(
    t / "flight.csv", (b.TELEMETRY_FIXTURES / "flightreader.csv").read_bytes().replace(b"52.40640040", b"north"))))
case("geo-airdata-header-only", "flight.csv",
     lambda w, t: geo_tel_text(srt_fixture("airdata.csv").splitlines()[0] + "\n", "flight.csv")(w, t))
case("geo-camera-missing", "nope.json", lambda w, t: geo(w, t, camera=str(t / "nope.json")))
case("geo-camera-not-json", "cam.json", geo_cam("width: 320\n"))
case("geo-camera-not-an-object", "cam.json", geo_cam("[320, 180, 69]"))
case("geo-camera-not-utf8", "cam.json", geo_cam(NOT_UTF8))
case("geo-camera-unknown-key", "cam.json", geo_cam('{"width": 320, "height": 180, "hfov": 69}'))
case("geo-camera-no-size", "cam.json", geo_cam('{"hfov_deg": 69}'))
case("geo-camera-hfov-zero", "cam.json", geo_cam(CAMERA % 0))
case("geo-camera-hfov-200", "cam.json", geo_cam(CAMERA % 200))
case("geo-camera-hfov-nan", "cam.json", geo_cam(CAMERA % "NaN"))
case("geo-camera-width-zero", "cam.json", geo_cam('{"width": 0, "height": 180, "hfov_deg": 69}'))
case("geo-camera-width-text", "cam.json", geo_cam('{"width": "wide", "height": 180, "hfov_deg": 69}'))
case("geo-camera-fx-negative", "cam.json", geo_cam('{"width": 320, "height": 180, "fx": -200}'))
case("geo-camera-head-height-negative", "cam.json", geo_cam('{"width": 320, "height": 180, "hfov_deg": 69, '
                                                          '"head_height_m": -1}'))
case("geo-camera-origin-out-of-range", "cam.json", geo_cam('{"width": 320, "height": 180, "hfov_deg": 69, '
                                                         '"origin": {"lat": 100, "lon": 16.9}}'))
case("geo-camera-size-other-than-video", "cam.json", geo_cam('{"width": 3840, "height": 2160, "hfov_deg": 69}'))
case("geo-fps-zero", "fps", lambda w, t: geo(w, t, "--fps", "0"))
case("geo-fps-negative", "fps", lambda w, t: geo(w, t, "--fps", "-25"))
case("geo-fps-nan", "fps", lambda w, t: geo(w, t, "--fps", "nan"))
case("geo-fps-inf", "fps", lambda w, t: geo(w, t, "--fps", "inf"))
case("geo-fps-unknown", "fps", lambda w, t: geo(w, t, telemetry=(b.write(t / "tel.csv", w.telemetry.read_text()))))
case("geo-frames-zero", "frames", lambda w, t: geo(w, t, "--frames", "0"))
case("geo-frames-negative", "frames", lambda w, t: geo(w, t, "--frames", "-1"))
case("geo-frames-huge", "frames", lambda w, t: geo(w, t, "--frames", HUGE), isolated=True)
case("geo-frames-huge-srt", "frames", lambda w, t: geo(w, t, "--fps", "25", "--heading", "0", "--frames", HUGE,
                                                      telemetry=str(b.TELEMETRY_FIXTURES / "dji_mini3_bracket.srt")),
     isolated=True)
case("geo-heading-nan", "heading", lambda w, t: geo(w, t, "--heading", "nan"))
case("geo-heading-inf", "heading", lambda w, t: geo(w, t, "--heading", "inf"))
case("geo-pitch-upwards", "pitch", lambda w, t: geo(w, t, "--pitch", "45"))
case("geo-pitch-nan", "pitch", lambda w, t: geo(w, t, "--pitch", "nan"))
case("geo-roll-nan", "roll", lambda w, t: geo(w, t, "--roll", "nan"))
case("geo-hfov-zero", "hfov", lambda w, t: geo(w, t, "--hfov", "0", camera=None))
case("geo-hfov-200", "hfov", lambda w, t: geo(w, t, "--hfov", "200", camera=None))
case("geo-hfov-nan", "hfov", lambda w, t: geo(w, t, "--hfov", "nan", camera=None))
case("geo-cell-zero", "cell", lambda w, t: geo(w, t, "--cell", "0"))
case("geo-cell-negative", "cell", lambda w, t: geo(w, t, "--cell", "-2"))
case("geo-bin-zero", "bin", lambda w, t: geo(w, t, "--bin", "0"))
case("geo-bin-nan", "bin", lambda w, t: geo(w, t, "--bin", "nan"))
case("geo-start-utc-bad", "start-utc", lambda w, t: geo(w, t, "--start-utc", "yesterday"))
case("geo-raster-bounds-bad", "raster-bounds", lambda w, t: geo(w, t, "--raster", b.write(t / "bg.png", b"x"),
                                                                "--raster-bounds", "1,2,3"))
case("geo-raster-bounds-inverted", ("raster-bounds", "bounds"), lambda w, t: geo(
    w, t, "--raster", b.png(t), "--raster-bounds", "52.5,16.9,52.4,16.8"))
case("geo-raster-missing", "nope.png", lambda w, t: geo(w, t, "--raster", str(t / "nope.png"),
                                                        "--raster-bounds", "52.40,16.92,52.41,16.93"))
case("geo-raster-not-an-image", "bg.png", lambda w, t: geo(w, t, "--raster", b.a_file(t, "bg.png"),
                                                           "--raster-bounds", "52.40,16.92,52.41,16.93"))
case("geo-raster-without-bounds", "raster", lambda w, t: geo(w, t, "--raster", b.a_file(t, "bg.png")))
case("geo-head-height-negative", "head-height", lambda w, t: geo(w, t, "--head-height", "-1"))
case("geo-head-height-50", "head-height", lambda w, t: geo(w, t, "--head-height", "50"))
case("geo-telemetry-offset-nan", "telemetry-offset", lambda w, t: geo(w, t, "--telemetry-offset", "nan"))
case("geo-telemetry-offset-beyond-flight", "telemetry.csv", lambda w, t: geo(w, t, "--telemetry-offset", "1e9"))
case("geo-lines-missing", "nope.yaml", lambda w, t: geo(w, t, "--lines", str(t / "nope.yaml")))
case("geo-lines-malformed-yaml", "lines.yaml", geo_lines("lines:\n  - name: a\n    points: [[52.4, 16.9]\n"))
case("geo-lines-not-utf8", "lines.yaml", geo_lines(NOT_UTF8))
case("geo-lines-latitude-out-of-range", "lines.yaml",
     geo_lines("lines:\n  - name: a\n    points: [[152.4, 16.9], [52.4, 16.91]]\n"))
case("geo-lines-three-points", "lines.yaml",
     geo_lines("lines:\n  - name: a\n    points: [[52.4, 16.9], [52.4, 16.91], [52.41, 16.91]]\n"))
case("geo-lines-nan", "lines.yaml", geo_lines("lines:\n  - name: a\n    points: [[.nan, 16.9], [52.4, 16.91]]\n"))
case("geo-lines-empty", "lines.yaml", geo_lines(""))
case("geo-lines-geojson-broken", "lines.geojson", geo_lines('{"type": "FeatureCollection", "features": [',
                                                            "lines.geojson"))
case("geo-video-missing", "nope.mp4", lambda w, t: geo(w, t, "--video", str(t / "nope.mp4")))
case("geo-seqinfo-frame-rate-nan", "seqinfo.ini", lambda w, t: geo(w, t, telemetry=(
    b.write(t / "seqinfo.ini", b.seqinfo(rate="nan")), b.write(t / "tel.csv", w.telemetry.read_text()))[1]))
case("geo-out-is-a-file", "a-file", lambda w, t: geo(w, t, out=b.a_file(t)), absent=())
case("geo-out-under-a-file", "a-file", lambda w, t: geo(w, t, out=str(Path(b.a_file(t)) / "out")))
case("geo-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: geo(w, t, out=UNCREATABLE))

# -- track ----------------------------------------------------------------------------------------------------------


def tk(w: World, t: Path, *extra: str, source: str | None = None, out: str | None = None) -> list[str]:
    return ["track", source or str(w.video), "--out", out or out_of(t), *extra]


def tk_source(make: Callable[[World, Path], str]) -> Callable[[World, Path], list[str]]:
    return lambda w, t: tk(w, t, source=make(w, t))


def tk_tel(**change: object) -> Callable[[World, Path], list[str]]:
    return lambda w, t: tk(w, t, "--telemetry", b.telemetry_with(w, t, **change))  # type: ignore[arg-type]


def lone_video(w: World, t: Path) -> str:
    """The clip's video alone in a folder (no camera.json beside it)."""
    return b.write(t / "v" / "tiny.mp4", w.video.read_bytes())


def two_sizes(w: World, t: Path) -> str:
    import cv2

    folder = b.frames_folder(w, t)
    image = cv2.imread(str(folder / "000002.jpg"))
    cv2.imwrite(str(folder / "000002.jpg"), cv2.resize(image, (160, 96)))
    return str(folder)


case("track-source-missing", "nope.mp4", lambda w, t: tk(w, t, source=str(t / "nope.mp4")))
case("track-source-is-text", "notes.mp4", tk_source(lambda w, t: b.write(t / "notes.mp4", "hello\n")))
case("track-source-empty-file", "empty.mp4", tk_source(lambda w, t: b.write(t / "empty.mp4", b"")))
case("track-source-truncated", "cut.mp4", tk_source(b.truncated_video))
case("track-source-truncated-faststart", "cut-faststart.mp4",
     tk_source(lambda w, t: b.faststart_truncated_video(t)), warns=True)
case("track-source-corrupt", "corrupt.mp4", tk_source(lambda w, t: b.corrupt_video(t)), warns=True)
case("track-source-empty-folder", "empty", tk_source(lambda w, t: mkdir(t / "empty")))
case("track-source-frames-without-numbers", "frames", tk_source(lambda w, t: (
    (f := b.frames_folder(w, t)), (f / "000001.jpg").rename(f / "first.jpg"), str(f))[2]))
case("track-source-frame-not-an-image", "000002.jpg", tk_source(lambda w, t: (
    (f := b.frames_folder(w, t)), b.write(f / "000002.jpg", b"not a jpeg"), str(f))[2]))
case("track-source-frames-of-two-sizes", "000002.jpg", tk_source(two_sizes))
case("track-source-stream-refused", "rtsp://127.0.0.1:9", lambda w, t: tk(w, t, source="rtsp://127.0.0.1:9/none"))
case("track-out-is-a-file", "a-file", lambda w, t: tk(w, t, out=b.a_file(t)), absent=())
case("track-out-under-a-file", "a-file", lambda w, t: tk(w, t, out=str(Path(b.a_file(t)) / "out")))
case("track-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: tk(w, t, out=UNCREATABLE))
case("track-telemetry-missing", "nope.csv", lambda w, t: tk(w, t, "--telemetry", str(t / "nope.csv")))
case("track-telemetry-unknown-format", "flight.txt",
     lambda w, t: tk(w, t, "--telemetry", b.write(t / "flight.txt", "a,b\n1,2\n")))
case("track-telemetry-is-the-video", "tiny.mp4", lambda w, t: tk(w, t, "--telemetry", str(w.video)))
case("track-telemetry-altitude-negative", "telemetry.csv", tk_tel(row=2, column="alt_m", value="-30"))
case("track-telemetry-altitude-nan", "telemetry.csv", tk_tel(row=2, column="alt_m", value="nan"))
case("track-telemetry-lat-nan", "telemetry.csv", tk_tel(row=2, column="lat", value="nan"))
case("track-telemetry-too-few-rows", "telemetry.csv", lambda w, t: tk(w, t, "--telemetry", b.telemetry_with(
    w, t, lines=b.telemetry_text(w)[:3])))
case("track-preset-unknown", "preset", lambda w, t: tk(w, t, "--preset", "nope"))
case("track-altitude-zero", "altitude", lambda w, t: tk(w, t, "--altitude", "0"))
case("track-altitude-negative", "altitude", lambda w, t: tk(w, t, "--altitude", "-30"))
case("track-altitude-nan", "altitude", lambda w, t: tk(w, t, "--altitude", "nan"))
case("track-scale-word", "scale", lambda w, t: tk(w, t, "--scale", "half"))
case("track-scale-zero", "scale", lambda w, t: tk(w, t, "--scale", "0"))
case("track-scale-above-one", "scale", lambda w, t: tk(w, t, "--scale", "2"))
case("track-scale-nan", "scale", lambda w, t: tk(w, t, "--scale", "nan"))
case("track-scale-negative", "scale", lambda w, t: tk(w, t, "--scale", "-0.5"))
case("track-scale-tiny", "scale", lambda w, t: tk(w, t, "--scale", "1e-9"))
case("track-scale-inf", "scale", lambda w, t: tk(w, t, "--scale", "inf"))
case("track-precision-unknown", "precision", lambda w, t: tk(w, t, "--precision", "fp8"))
case("track-altitude-inf", "altitude", lambda w, t: tk(w, t, "--altitude", "inf"))
case("track-altitude-1e300", "altitude", lambda w, t: tk(w, t, "--altitude", "1e300"))
case("track-weights-folder-missing", "nope", lambda w, t: tk(w, t, "--weights", str(t / "nope")))
case("track-weights-folder-empty", "empty", lambda w, t: tk(w, t, "--weights", mkdir(t / "empty")))
case("track-weights-dot-lite-text", "dot-lite.pt",
     lambda w, t: tk(w, t, "--weights", str(Path(b.write(t / "wts" / "dot-lite.pt", "not weights\n")).parent)))
case("track-weights-dot-lite-text-starting-with-h", "dot-lite.pt",
     lambda w, t: tk(w, t, "--weights", str(Path(b.write(t / "wts" / "dot-lite.pt", "hello\n")).parent)))
case("track-weights-cls-text", "cls.pt",
     lambda w, t: tk(w, t, "--weights", str(Path(b.write(t / "wts" / "cls.pt", "not weights\n")).parent)))
case("track-tracker-unknown", "tracker", lambda w, t: tk(w, t, "--tracker", "nope"))
case("track-set-unknown-field", "gate", lambda w, t: tk(w, t, "--set", "gate=3"))
case("track-camera-missing", "nope.json",
     lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--camera", str(t / "nope.json")))
case("track-camera-not-json", "cam.json",
     lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--camera", b.write(t / "cam.json", "width: 320\n")))
case("track-camera-hfov-zero", "cam.json",
     lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--camera", b.write(t / "cam.json", CAMERA % 0)))
case("track-camera-hfov-200", "cam.json",
     lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--camera", b.write(t / "cam.json", CAMERA % 200)))
case("track-hfov-negative-with-camera", "hfov",
     lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--hfov", "-5"))
case("track-hfov-zero", "hfov", lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--hfov", "0",
                                                  source=lone_video(w, t)))
case("track-hfov-200", "hfov", lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--hfov", "200",
                                                source=lone_video(w, t)))
case("track-heading-nan", "heading", lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--heading", "nan"))
case("track-telemetry-offset-nan", "telemetry-offset",
     lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--telemetry-offset", "nan"))
case("track-lines-missing", "nope.yaml",
     lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--lines", str(t / "nope.yaml")))
case("track-lines-malformed", "lines.yaml", lambda w, t: tk(
    w, t, "--telemetry", str(w.telemetry), "--lines", b.write(t / "lines.yaml", "lines: [{name: a, points: [\n")))

# -- demo -----------------------------------------------------------------------------------------------------------


def dm(t: Path, *extra: str, out: str | None = None) -> list[str]:
    return ["demo", "--out", out or out_of(t), *extra]


case("demo-frames-zero", "frames", lambda w, t: dm(t, "--frames", "0"))
case("demo-frames-negative", "frames", lambda w, t: dm(t, "--frames", "-1"))
case("demo-frames-huge", "frames", lambda w, t: dm(t, "--frames", HUGE), isolated=True)
case("demo-seed-negative", "seed", lambda w, t: dm(t, "--frames", "3", "--seed", "-1"))
case("demo-out-is-a-file", "a-file", lambda w, t: dm(t, "--frames", "3", out=b.a_file(t)), absent=())
case("demo-out-under-a-file", "a-file", lambda w, t: dm(t, "--frames", "3", out=str(Path(b.a_file(t)) / "out")))
case("demo-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: dm(t, "--frames", "3", out=UNCREATABLE))

# -- train localiser ------------------------------------------------------------------------------------------------

SMALL_TRAINING = ("--epochs", "1", "--steps", "1", "--batch", "1", "--crop", "64")


def tl(w: World, t: Path, *extra: str, data: str | None = None, out: str | None = None) -> list[str]:
    return ["train", "localiser", "--data", data or str(w.train), "--out", out or out_of(t), *SMALL_TRAINING, *extra]


def tl_data(change: Callable[[Path], object], only: tuple[str, ...] = ("a", "b")) -> Callable[[World, Path], list[str]]:
    def build(w: World, t: Path) -> list[str]:
        data = b.train_copy(w, t, only=only)
        change(data)
        return tl(w, t, data=str(data))
    return build


def tl_resume(make: Callable[[Path], str]) -> Callable[[World, Path], list[str]]:
    return lambda w, t: tl(w, t, "--resume", make(t))


case("train-localiser-data-missing", "nope", lambda w, t: tl(w, t, data=str(t / "nope")))
case("train-localiser-data-empty-folder", "empty", lambda w, t: tl(w, t, data=mkdir(t / "empty")))
case("train-localiser-image-name-not-a-number", "first.jpg",
     tl_data(lambda d: (d / "a" / "img1" / "000001.jpg").rename(d / "a" / "img1" / "first.jpg")))
case("train-localiser-image-not-an-image", "000002.jpg",
     tl_data(lambda d: b.write(d / "a" / "img1" / "000002.jpg", b"not a jpeg")))
case("train-localiser-gt-nan", "gt.txt",
     tl_data(lambda d: b.write(d / "a" / "gt" / "gt.txt", "1,1,nan,5,20,20,1,-1,-1,-1\n")))
case("train-localiser-gt-missing", "gt.txt", tl_data(lambda d: (d / "a" / "gt" / "gt.txt").unlink()))
case("train-localiser-val-missing", "nope", lambda w, t: tl(w, t, "--val", str(t / "nope")))
case("train-localiser-init-missing", "nope.pt", lambda w, t: tl(w, t, "--init", str(t / "nope.pt")))
case("train-localiser-init-not-weights", "notes.pt",
     lambda w, t: tl(w, t, "--init", b.write(t / "notes.pt", "not weights\n")))
case("train-localiser-init-a-classifier", "cls-sim.pt", lambda w, t: tl(w, t, "--init", str(SHIPPED_CLASSIFIER)))
case("train-localiser-out-is-a-file", "a-file", lambda w, t: tl(w, t, out=b.a_file(t)), absent=())
case("train-localiser-out-under-a-file", "a-file", lambda w, t: tl(w, t, out=str(Path(b.a_file(t)) / "out")))
case("train-localiser-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: tl(w, t, out=UNCREATABLE))
case("train-localiser-config-unknown", "config", lambda w, t: tl(w, t, "--config", "dot"))
case("train-localiser-epochs-zero", "epochs", lambda w, t: tl(w, t, "--epochs", "0"))
case("train-localiser-steps-zero", "steps", lambda w, t: tl(w, t, "--steps", "0"))
case("train-localiser-batch-zero", "batch", lambda w, t: tl(w, t, "--batch", "0"))
case("train-localiser-crop-not-multiple-of-32", "crop", lambda w, t: tl(w, t, "--crop", "33"))
case("train-localiser-crop-32-batch-1", ("crop", "batch"), lambda w, t: tl(w, t, "--crop", "32"))
case("train-localiser-lr-zero", "lr", lambda w, t: tl(w, t, "--lr", "0"))
case("train-localiser-lr-nan", "lr", lambda w, t: tl(w, t, "--lr", "nan"))
case("train-localiser-lr-inf", "lr", lambda w, t: tl(w, t, "--lr", "inf"))
case("train-localiser-seed-negative", "seed", lambda w, t: tl(w, t, "--seed", "-1"))
case("train-localiser-resume-missing", "nope.pt", tl_resume(lambda t: str(t / "nope.pt")))
case("train-localiser-resume-text", "last.pt", tl_resume(lambda t: b.write(t / "last.pt", "not a checkpoint\n")))
case("train-localiser-resume-other-dict", "last.pt", tl_resume(lambda t: b.torch_file(t, {"a": 1}, "last.pt")))
case("train-localiser-resume-best-not-last", "best.pt", tl_resume(lambda t: b.torch_file(
    t, {"model": {}, "architecture": "dot-lite", "epoch": 0}, "best.pt")))

# -- train classifier -----------------------------------------------------------------------------------------------


def tc(w: World, t: Path, *extra: str, data: str | None = None, out: str | None = None) -> list[str]:
    return ["train", "classifier", "--data", data or str(w.train), "--out", out or str(t / "out" / "cls.pt"),
            "--epochs", "1", *extra]


def tc_data(change: Callable[[Path], object], only: tuple[str, ...] = ("a", "b")) -> Callable[[World, Path], list[str]]:
    def build(w: World, t: Path) -> list[str]:
        data = b.train_copy(w, t, only=only)
        change(data)
        return tc(w, t, data=str(data))
    return build


case("train-classifier-data-missing", "nope", lambda w, t: tc(w, t, data=str(t / "nope")))
case("train-classifier-data-empty-folder", "empty", lambda w, t: tc(w, t, data=mkdir(t / "empty")))
case("train-classifier-image-not-an-image", "000002.jpg",
     tc_data(lambda d: b.write(d / "a" / "img1" / "000002.jpg", b"not a jpeg")))
case("train-classifier-gt-nan", "gt.txt",
     tc_data(lambda d: b.write(d / "a" / "gt" / "gt.txt", "1,1,nan,5,20,20,1,-1,-1,-1\n")))
case("train-classifier-clutter-nan", "clutter.txt",
     tc_data(lambda d: b.write(d / "a" / "gt" / "clutter.txt", "1,1,nan,5,20,20,1,-1,-1,-1\n")))
case("train-classifier-telemetry-altitude-negative", "telemetry.csv",
     tc_data(lambda d: b.write(d / "a" / "telemetry.csv",
                               (d / "a" / "telemetry.csv").read_text().replace(",30.0,", ",-30.0,"))))
case("train-classifier-val-missing", "nope", lambda w, t: tc(w, t, "--val", str(t / "nope")))
case("train-classifier-init-missing", "nope.pt", lambda w, t: tc(w, t, "--init", str(t / "nope.pt")))
case("train-classifier-init-not-weights", "notes.pt",
     lambda w, t: tc(w, t, "--init", b.write(t / "notes.pt", "not weights\n")))
case("train-classifier-init-a-localiser", "dot-lite.pt", lambda w, t: tc(w, t, "--init", str(SHIPPED_LOCALISER)))
case("train-classifier-out-is-a-folder", "wdir", lambda w, t: tc(w, t, out=mkdir(t / "wdir")), absent=())
case("train-classifier-out-under-a-file", "a-file", lambda w, t: tc(w, t, out=str(Path(b.a_file(t)) / "cls.pt")))
case("train-classifier-out-uncreatable", "crowdtrack-bad-inputs", lambda w, t: tc(w, t, out=UNCREATABLE + "/cls.pt"))
case("train-classifier-out-unwritable", UNWRITABLE, lambda w, t: tc(w, t, out=UNWRITABLE))
case("train-classifier-epochs-zero", "epochs", lambda w, t: tc(w, t, "--epochs", "0"))
case("train-classifier-every-zero", "every", lambda w, t: tc(w, t, "--every", "0"))
case("train-classifier-batch-zero", "batch", lambda w, t: tc(w, t, "--batch", "0"))
case("train-classifier-lr-zero", "lr", lambda w, t: tc(w, t, "--lr", "0"))
case("train-classifier-lr-nan", "lr", lambda w, t: tc(w, t, "--lr", "nan"))
case("train-classifier-seed-negative", "seed", lambda w, t: tc(w, t, "--seed", "-1"))
case("train-classifier-json-is-a-folder", "json-dir", lambda w, t: tc(w, t, "--json", mkdir(t / "json-dir")))
case("train-classifier-json-under-a-file", "r.json",
     lambda w, t: tc(w, t, "--json", str(Path(b.a_file(t)) / "r.json")))
case("train-classifier-json-uncreatable", "crowdtrack-bad-inputs",
     lambda w, t: tc(w, t, "--json", UNCREATABLE + ".json"))

# -- more of the same kinds: every file type and option again, with the values that slip past a first check ---------

ALIAS_BOMB = ("a: &a [1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a]\n"
              "c: [*b, *b, *b, *b, *b, *b, *b, *b]\n")
DEEP = "[" * 5000 + "]" * 5000


def finished_run(make: Callable[[World, Path], list[str]], out: str = "out") -> Callable[[World, Path], list[str]]:
    """The command line ``make`` gives, run once to completion into ``t/out`` first (so that it finds a
    finished run there)."""
    def build(w: World, t: Path) -> list[str]:
        argv = make(w, t)
        result = CliRunner().invoke(app, argv)
        assert result.exit_code == 0, result.output
        return argv
    return build


case("eval-seqinfo-frame-rate-nan", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo(rate="nan")))
case("eval-seqinfo-width-huge", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo(width=10**12)))
case("eval-seqinfo-length-9-digits-over", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo(10**8)), isolated=True)
case("eval-seqinfo-percent-in-a-value", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo("50%").replace("name=tiny",
                                                                                             "name=%(x)s")))
case("eval-seqinfo-section-twice", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo() + "[Sequence]\nseqLength=5\n"))
case("eval-seqinfo-empty", "seqinfo.ini", ev_gt(seqinfo=""))
case("eval-seqinfo-huge-file", "seqinfo.ini", ev_gt(seqinfo=b.seqinfo() + "; " + "x" * (17 * 1024**2) + "\n"))
case("eval-seqmap-path-outside", "seqmap.txt", ev_seqmap("name\n../gt/tiny\n"))
case("eval-seqmap-binary", "seqmap.txt", ev_seqmap(bytes(range(256))))
case("eval-json-under-a-file-deep", "r.json", lambda w, t: ev(w, t, extra=("--json", str(Path(b.a_file(t)) / "x" /
                                                                                         "r.json"))))
case("perturb-false-track-ratio-101", ("--false-track-ratio", "false_track_ratio"),
     lambda w, t: pt(w, t, "--false-track-ratio", "101"))
case("perturb-jitter-1e400", ("--jitter-px", "jitter_px"), lambda w, t: pt(w, t, "--jitter-px", "1e400"))
case("perturb-seqmap-like-gt-not-utf8", "seqinfo.ini",
     lambda w, t: pt(w, t, gt=b.gt_copy(w, t, seqinfo=b"[Sequence]\nseqLength=5\nname=\xff\n")))
case("sim-preset-alias-bomb", "preset.yaml", sm_yaml(text=ALIAS_BOMB))
case("sim-preset-deeply-nested", "preset.yaml", sm_yaml(text=DEEP))
case("sim-preset-bad-date", "preset.yaml", sm_yaml(text="name: 2026-13-45\n"))
case("sim-preset-fps-huge", "preset.yaml", sm_yaml({"fps": 1e9}))
case("sim-preset-heading-inf", "preset.yaml", sm_yaml(text="name: tiny\nframes: 5\nflight: {heading_deg: .inf}\n"))
case("sim-preset-area-1e300", "preset.yaml", sm_yaml({"crowd": {"area_m": [1e300, 10.0]}}), isolated=True)
case("sim-preset-people-negative", "preset.yaml", sm_yaml({"crowd": {"people": -3}}))
case("sim-preset-vibration-huge", "preset.yaml", sm_yaml({"flight": {"vibration_m": 1e6}}))
case("sim-preset-name-nul", "preset.yaml", sm_yaml({"name": "a\x00b"}))
case("sim-preset-key-not-text", "preset.yaml", sm_yaml(text="name: tiny\n1: 2\n"))
def not_mot_trajectories(w: World, t: Path) -> list[str]:
    path = b.write(t / "trajectories.txt", "not mot\n")
    return ["sim", "--out", out_of(t), "--preset", b.sim_yaml(t, {"trajectories": {"path": path}})]


case("sim-preset-trajectories-not-mot", "trajectories.txt", not_mot_trajectories)
case("localise-threshold-one", "threshold", lambda w, t: lc(w, t, "--threshold", "1"))
case("localise-threshold-1e400", "threshold", lambda w, t: lc(w, t, "--threshold", "1e400"))
case("localise-batch-huge", "batch", lambda w, t: lc(w, t, "--batch", "100000"))
case("localise-weights-folder", "wdir", lambda w, t: lc(w, t, "--weights", mkdir(t / "wdir")))
case("detsim-seqinfo-not-ini", "seqinfo.ini", lambda w, t: ds(w, t, gt=b.gt_copy(w, t, seqinfo="seqLength: 5\n")))
case("track-dets-altitude-2-columns", "tiny2.txt",
     lambda w, t: td(w, t, "--altitude", alt_folder(t, "30\n" * 5, "30 31\n" * 5)))
case("track-dets-altitude-file-not-utf8", "tiny2.txt",
     lambda w, t: td(w, t, "--altitude", alt_folder(t, "30\n" * 5, "30\n30\n\xff\n30\n30\n")))
case("track-dets-altitude-5000", "altitude", lambda w, t: td(w, t, "--altitude", "5000"))
case("track-dets-altitude-1e400", "altitude", lambda w, t: td(w, t, "--altitude", "1e400"))
case("track-dets-set-date", ("set", "max_age"), lambda w, t: td(w, t, "--set", "lifecycle.max_age=2026-13-45"))
case("track-dets-set-inf", "low_score", lambda w, t: td(w, t, "--set", "scores.low_score=.inf"))
case("track-dets-resume-nothing-there", "out", lambda w, t: td(w, t, "--resume", out=mkdir(t / "out")), absent=())
case("track-dets-resume-and-overwrite", "resume", lambda w, t: td(w, t, "--resume", "--overwrite"))
case("track-dets-finished-run-there", "out", finished_run(lambda w, t: td(w, t)), absent=())
case("track-dets-gt-size-unknown", "frame-size", lambda w, t: td(w, t, "--gt", b.gt_copy(
    w, t, seqinfo="[Sequence]\nname=tiny2\nseqLength=5\n"), size=False))
case("ablation-sim-yaml-not-utf8", "sim.yaml",
     lambda w, t: ab(t, ab_data(w, t, lambda c: b.write(c / "sim.yaml", b"preset: \xff\xfe\n"))))
case("ablation-sim-yaml-alias", "sim.yaml",
     lambda w, t: ab(t, ab_data(w, t, lambda c: b.write(c / "sim.yaml", "preset: &p tiny\nname: *p\n"))))
case("geo-camera-width-1e400", "cam.json", geo_cam('{"width": 1e400, "height": 180, "hfov_deg": 69}'))
case("geo-camera-width-fraction", "cam.json", geo_cam('{"width": 320.5, "height": 180, "hfov_deg": 69}'))
case("geo-camera-fx-1e400", "cam.json", geo_cam('{"width": 320, "height": 180, "fx": 1e400}'))
case("geo-camera-cx-nan", "cam.json", geo_cam('{"width": 320, "height": 180, "fx": 200, "cx": NaN}'))
case("geo-camera-deeply-nested", "cam.json", geo_cam(DEEP))
case("geo-camera-huge-number", "cam.json", geo_cam('{"width": ' + "9" * 5000 + ', "height": 180, "hfov_deg": 69}'))
case("geo-camera-and-hfov", "hfov", lambda w, t: geo(w, t, "--hfov", "60"))
case("geo-roll-100", "roll", lambda w, t: geo(w, t, "--roll", "100"))
case("geo-pitch-zero", "pitch", lambda w, t: geo(w, t, "--pitch", "0"))
case("geo-heading-1e400", "heading", lambda w, t: geo(w, t, "--heading", "1e400"))
case("geo-cell-inf", "cell", lambda w, t: geo(w, t, "--cell", "inf"))
case("geo-cell-tiny", "cell", lambda w, t: geo(w, t, "--cell", "1e-300"))  # overflowed the grid: a traceback
case("geo-bin-1e300", "bin", lambda w, t: geo(w, t, "--bin", "1e300"))
case("geo-fps-huge", "fps", lambda w, t: geo(w, t, "--fps", "1e9"))
case("geo-telemetry-offset-inf", "telemetry-offset", lambda w, t: geo(w, t, "--telemetry-offset", "inf"))
case("geo-raster-bounds-nan", ("raster-bounds", "bounds"), lambda w, t: geo(
    w, t, "--raster", b.png(t), "--raster-bounds", "52.4,nan,52.5,16.9"))
case("geo-video-not-a-video", "clip.mp4", lambda w, t: geo(w, t, "--video", b.write(t / "clip.mp4", "not a video\n")))
case("geo-lines-alias-bomb", "lines.yaml", geo_lines(ALIAS_BOMB))
case("geo-lines-bad-date", "lines.yaml", geo_lines("lines: 2026-13-45\n"))
case("geo-lines-geojson-deep", "lines.geojson", geo_lines(DEEP, "lines.geojson"))
case("geo-lines-geojson-nan", "lines.geojson", geo_lines(
    '{"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[NaN, 52.4], [16.9, 52.4]]}}',
    "lines.geojson"))
case("geo-lines-geojson-properties-a-list", "lines.geojson", geo_lines(
    '{"type": "Feature", "properties": [1], "geometry": {"type": "LineString", "coordinates": [[16.9, 52.4], '
    '[16.91, 52.4]]}}', "lines.geojson"))
case("geo-start-utc-out-of-range", "start-utc", lambda w, t: geo(w, t, "--start-utc", "9999-12-31T23:59:59-14:00"))
case("geo-finished-run-there", "out", finished_run(lambda w, t: geo(w, t, "--no-report")), absent=())
case("geo-out-holds-other-files", "out", lambda w, t: geo(w, t, out=(b.a_file(t / "out", "notes.txt"),
                                                                     str(t / "out"))[1]), absent=())
case("geo-summary-json-beside-tracks-broken", "fps", lambda w, t: geo(w, t, telemetry=b.write(
    t / "tel.csv", w.telemetry.read_text()), tracks=(b.write(t / "run" / "summary.json", '{"source_fps": "fast"}'),
                                                     b.write(t / "run" / "tracks.txt", w.gt_txt.read_text()))[1]))
case("track-altitude-5000", "altitude", lambda w, t: tk(w, t, "--altitude", "5000"))
case("track-hfov-1e400", "hfov", lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--hfov", "1e400",
                                                  source=lone_video(w, t)))
case("track-heading-1e400", "heading", lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--heading", "1e400"))
case("track-camera-width-zero", "cam.json", lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--camera", b.write(
    t / "cam.json", '{"width": 0, "height": 180, "hfov_deg": 69}')))
case("track-camera-for-another-size", "cam.json", lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--camera",
                                                                 b.write(t / "cam.json", CAMERA.replace("320", "3840")
                                                                         .replace("180", "2160") % 69)))
case("track-lines-alias-bomb", "lines.yaml", lambda w, t: tk(w, t, "--telemetry", str(w.telemetry), "--lines",
                                                              b.write(t / "lines.yaml", ALIAS_BOMB)))
case("track-telemetry-too-short-for-video", "telemetry.csv", lambda w, t: tk(
    w, t, "--telemetry", b.telemetry_with(w, t, lines=b.telemetry_text(w)[:2])))
case("track-set-date", ("set", "max_age"), lambda w, t: tk(w, t, "--set", "lifecycle.max_age=2026-13-45"))
case("track-resume-nothing-there", "out", lambda w, t: tk(w, t, "--resume", out=mkdir(t / "out")), absent=())
case("track-resume-and-overwrite", "resume", lambda w, t: tk(w, t, "--resume", "--overwrite"))
case("track-resume-with-video", "resume", lambda w, t: tk(w, t, "--resume", "--video"))
case("track-resume-stream", "resume", lambda w, t: tk(w, t, "--resume", source="rtsp://127.0.0.1:9/none"))
case("track-finished-run-there", "out", finished_run(lambda w, t: tk(w, t)), absent=())
case("track-resume-checkpoint-garbage", "checkpoint.npz", lambda w, t: tk(w, t, "--resume", out=(
    b.write(t / "out" / "summary.json", '{"finished": false}'), b.write(t / "out" / "checkpoint.npz", b"PK\x03\x04 no"),
    str(t / "out"))[2]), absent=())
case("track-source-frame-png-header-only", "000002.png", tk_source(lambda w, t: (
    (f := b.frames_folder(w, t)), b.write(f / "000002.png", b"\x89PNG\r\n\x1a\n"), str(f))[2]))
case("train-localiser-crop-huge", "crop", lambda w, t: tl(w, t, "--crop", "8192"))
case("train-localiser-batch-pixels", "batch", lambda w, t: tl(w, t, "--batch", "100000", "--crop", "1024"))
case("train-localiser-lr-1e400", "lr", lambda w, t: tl(w, t, "--lr", "1e400"))
case("train-localiser-image-png-header-only", "000002.jpg", tl_data(
    lambda d: b.write(d / "a" / "img1" / "000002.jpg", b"\x89PNG\r\n\x1a\n")))
case("train-localiser-resume-not-a-zip", "last.pt", tl_resume(lambda t: b.write(t / "last.pt", b"PK\x03\x04broken")))
case("train-localiser-finished-training-there", "out", finished_run(lambda w, t: tl(w, t)), absent=())
case("demo-out-holds-another-demo-folder", "demo", lambda w, t: dm(t, "--frames", "3", out=(
    b.a_file(t / "out" / "demo", "mine.txt"), str(t / "out"))[1]), absent=())
case("train-classifier-batch-huge", "batch", lambda w, t: tc(w, t, "--batch", "10000000"))
case("train-classifier-lr-inf", "lr", lambda w, t: tc(w, t, "--lr", "inf"))
case("train-classifier-telemetry-not-utf8", "telemetry.csv",
     tc_data(lambda d: b.write(d / "a" / "telemetry.csv", b"frame,alt_m\n1,\xff\xfe\n")))

# -- options typer itself refuses (a value of the wrong type, an unknown or missing option) ---------------------------

case("usage-sim-frames-not-a-number", "--frames", lambda w, t: ["sim", "--out", out_of(t), "--frames", "abc"])
case("usage-localise-threshold-not-a-number", "--threshold",
     lambda w, t: ["localise", str(w.video), "--out", out_of(t), "--threshold", "high"])
case("usage-eval-gt-not-given", "--gt", lambda w, t: ["eval", "--pred", str(w.pred)])
case("usage-track-unknown-option", "--bogus", lambda w, t: ["track", str(w.video), "--out", out_of(t), "--bogus"])


# ---- the test ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", CASES)
def test_bad_input_is_refused_in_one_line(bad: Case, world: World, tmp_path: Path,
                                          capfd: pytest.CaptureFixture[str]) -> None:
    argv = bad.argv(world, tmp_path)
    if FULL in argv and not stat.S_ISCHR(os.stat(FULL).st_mode):
        pytest.skip(f"{FULL} is no longer the full device (a program renamed a file over it; as root: rm {FULL} && "
                    f"mknod -m 666 {FULL} c 1 7)")
    existed = {p: (tmp_path / p).exists() for p in bad.absent}
    outcome = run_isolated(argv) if bad.isolated else run_in_process(argv, capfd)
    seen = _observed(outcome)
    assert outcome.code is not None, seen
    assert "Traceback" not in outcome.stderr + outcome.stdout, seen
    assert outcome.code == (0 if bad.warns else 2), seen
    lines = [ln for ln in outcome.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, f"{seen}; stderr: {outcome.stderr[:1000]!r}"
    assert lines[0].startswith("crowdtrack: warning: " if bad.warns else "crowdtrack: error: "), seen
    if bad.warns:  # how many frames the container lists and how many were decoded
        assert "lists 20 frames" in lines[0] and "could be decoded" in lines[0], seen
    names = (bad.names,) if isinstance(bad.names, str) else bad.names
    said = lines[0].replace("_", "-")  # a field's name (miss_rate) names its option (--miss-rate) too
    assert any(n.replace("_", "-") in said for n in names), f"{seen}; expected it to name {' or '.join(names)}"
    left = [q for p in bad.absent if not existed[p] and (tmp_path / p).exists()
            for q in (tmp_path / p, *(tmp_path / p).rglob("*"))]
    assert not left, f"refused, but left {sorted(str(q.relative_to(tmp_path)) for q in left)} behind"


def test_the_table_covers_every_command() -> None:
    """At least one case per command, and ids unique (a copy-paste slip would hide a case)."""
    ids = [p.id for p in CASES]  # type: ignore[attr-defined]
    assert len(ids) == len(set(ids))
    commands = ("eval", "eval-loc", "perturb", "sample", "sim", "localise", "detsim", "track-dets", "ablation",
                "geo", "track", "demo", "train-localiser", "train-classifier", "annotate", "batch")
    for command in commands:
        assert any(i.startswith(command + "-") for i in ids), command
    assert not set(TODAY) - set(ids), "TODAY names cases that are not in the table"


def test_a_valid_command_passes_the_same_checks(world: World, tmp_path: Path,
                                                capfd: pytest.CaptureFixture[str]) -> None:
    """The harness itself: a good command line exits 0 with nothing on stderr (so the cases above
    fail for their bad input, not for the inputs they are built on)."""
    outcome = run_in_process(ev(world, tmp_path, extra=("--json", str(tmp_path / "r.json"))), capfd)
    assert outcome.code == 0 and not outcome.stderr.strip(), _observed(outcome)
    assert json.loads((tmp_path / "r.json").read_text())["combined"]["HOTA"] == pytest.approx(1.0)
    isolated = run_isolated(["eval-loc", "--gt", str(world.gt), "--dets", str(world.pred)])
    assert isolated.code == 0 and "L-mAP 100.00" in isolated.stdout, _observed(isolated)


def test_one_annotated_sequence_trains_with_its_last_frames_held_out(world: World, tmp_path: Path,
                                                                      capfd: pytest.CaptureFixture[str]) -> None:
    """One sequence is what a user who clicked a few frames of their own footage has: both trainings
    take it, validating on its last frames, and write into a folder that does not exist yet."""
    data = b.train_copy(world, tmp_path, only=("a",))
    localiser = run_in_process(tl(world, tmp_path, data=str(data), out=str(tmp_path / "new" / "loc")), capfd)
    assert localiser.code == 0 and not localiser.stderr.strip(), _observed(localiser)
    assert "validating on the last 1 of the 3 frames of a" in localiser.stdout
    assert json.loads((tmp_path / "new" / "loc" / "train.json").read_text())["init"] == "random"
    classifier = run_in_process(tc(world, tmp_path, data=str(data), out=str(tmp_path / "new2" / "cls.pt")), capfd)
    assert classifier.code == 0 and not classifier.stderr.strip(), _observed(classifier)
    assert (tmp_path / "new2" / "cls.pt").is_file()
