"""Sizes a file or an option claims are checked before anything is allocated by them.

A ``seqinfo.ini`` claiming 2,000,000,000 frames (15 GB of one int64 per frame), a detection at frame
2,000,000,000, ``--frames 2000000000``: each must be refused at once, not after the arrays they ask
for have taken the machine's memory. The jobs run in a subprocess under a 2 GiB address-space limit
(as the issue asks), each under a one-second alarm after the imports: a refusal takes milliseconds,
so the alarm only fires for a job that has started to work through the claimed frames. (The time is
a guard, not a measurement; the 20,000-frame run that stays flat is ``benchmarks/long_run.py``.)
"""

from __future__ import annotations

import resource
import subprocess
import sys
import textwrap
from pathlib import Path

#: The address space the child may use (the issue's 2 GB).
AS_BYTES = 2 * 1024**3

CHILD = textwrap.dedent('''
    import shutil, signal, sys
    from pathlib import Path

    from crowdtrack.errors import CrowdtrackError
    from crowdtrack.jobs.derive import detsim_folder, perturb_folder
    from crowdtrack.jobs.evaluate import evaluate, evaluate_localisation
    from crowdtrack.jobs.georeference import video_facts
    from crowdtrack.jobs.simulate import simulate
    from crowdtrack.jobs.track_detections import track_detections
    from crowdtrack.track.config import preset

    root = Path(sys.argv[1])
    gt, pred, dets = root / "gt", root / "pred", root / "dets"
    (gt / "seq" / "gt").mkdir(parents=True)
    pred.mkdir()
    dets.mkdir()
    rows = "".join(f"{f},1,{10 + f},20,20,20,1,-1,-1,-1\\n" for f in range(1, 6))
    (gt / "seq" / "gt" / "gt.txt").write_text(rows)
    (pred / "seq.txt").write_text(rows)
    (gt / "seq" / "seqinfo.ini").write_text("[Sequence]\\nname=seq\\nseqLength=2000000000\\nframeRate=25\\n")
    (dets / "seq.txt").write_text(rows + "2000000000,1,5,5,20,20,1,-1,-1,-1\\n")
    (root / "tracks.txt").write_text(rows)
    (root / "telemetry.csv").write_text("frame,time_s,lat,lon,alt_m\\n1,0.0,52.4,16.9,30.0\\n")

    def stop(signum, frame):
        raise TimeoutError("still running after 1 s: it works through the claimed frames")

    signal.signal(signal.SIGALRM, stop)
    jobs = {
        "eval": lambda: evaluate(gt, pred),
        "eval-loc": lambda: evaluate_localisation(gt, pred),
        "perturb": lambda: perturb_folder(gt, root / "out-perturb", seed=0),
        "detsim": lambda: detsim_folder(gt, root / "out-detsim", preset="dronecrowd", seed=0),
        "track-dets (seqinfo)": lambda: track_detections(pred, root / "out-td1", preset("paper"),
                                                         num_frames={"seq": 2_000_000_000}),
        "track-dets (a detection's frame)": lambda: track_detections(dets, root / "out-td2", preset("paper")),
        "geo --frames": lambda: video_facts(root / "tracks.txt", root / "telemetry.csv", num_frames=2_000_000_000,
                                            fps=25.0),
        "sim --frames": lambda: simulate("tiny", root / "out-sim", frames=2_000_000_000),
    }
    for name, job in jobs.items():
        signal.setitimer(signal.ITIMER_REAL, 1.0)
        try:
            job()
        except CrowdtrackError as err:
            print(f"{name}: refused: {err}")
        else:
            print(f"{name}: NOT REFUSED")
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        left = sorted(p.name for p in root.iterdir() if p.name.startswith("out-"))
        if left:
            print(f"{name}: LEFT {left}")
            for p in left:
                shutil.rmtree(root / p)
''')


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (AS_BYTES, AS_BYTES))


def test_a_claimed_two_billion_frames_is_refused_at_once_under_2_gb(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path)], capture_output=True, text=True,
                          timeout=120, preexec_fn=_limit, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.splitlines()
    assert len(lines) == 8 and all(": refused: " in ln for ln in lines), proc.stdout
    said = dict(ln.split(": refused: ", 1) for ln in lines)
    assert "seqinfo.ini" in said["eval"] and "seqLength" in said["eval"].replace("seqlength", "seqLength")
    assert "seq.txt" in said["track-dets (a detection's frame)"]
    assert "--frames" in said["geo --frames"] and "--frames" in said["sim --frames"]
