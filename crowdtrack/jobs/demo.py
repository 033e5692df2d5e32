"""``crowdtrack demo``: render a short clip, track it with every module, and score the tracks against the
clip's exact ground truth (the same numbers on every run)."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from crowdtrack.errors import InputError, check_seed
from crowdtrack.io.outputs import check_output_folder
from crowdtrack.jobs.track_video import Run, track_video
from crowdtrack.metrics.evaluate import Results


@dataclass(frozen=True, slots=True, eq=False)
class DemoResult:
    """The demo's clip, its tracking run, and the tracks' scores against the clip's ground truth."""

    clip: Path
    run: Run
    results: Results
    people: int


def demo(out: str | Path = "demo-run", *, frames: int = 100, seed: int = 1,
         progress: Callable[[int, float], None] | None = None, log: Callable[[str], None] | None = None
         ) -> DemoResult:
    """Render the ``demo`` preset (a drone drifting and turning over about 120 people, 960 x 540) into
    ``out/demo/``, track it into ``out/tracks/`` and score it.

    The clip's JPEG frames are tracked rather than its video: x264 does not encode the same frames
    bit for bit from run to run, the JPEG encoder does. A second run replaces the first.
    """
    from crowdtrack.io.mot import read_mot
    from crowdtrack.metrics.evaluate import combine, evaluate_sequence
    from crowdtrack.sim.clip import simulate_clip
    from crowdtrack.sim.config import load_preset

    check_seed(seed)
    out = Path(out)
    check_output_folder(out, "--out")
    tracks = out / "tracks"
    if tracks.is_dir() and any(tracks.iterdir()) and not (tracks / "summary.json").is_file():
        # an earlier demo's run has its summary.json; anything else there is someone's, kept
        raise InputError(tracks, "holds files that are not an earlier demo's tracking run (no summary.json); name "
                                 "another --out for the demo")
    config, base = load_preset("demo")
    config = replace(config, frames=frames)
    earlier = out / config.name
    if earlier.exists():
        if not (earlier / "sim.yaml").is_file():  # replace an earlier demo's clip, never someone's folder
            raise InputError(earlier, "exists and is not a crowdtrack clip; name another --out for the demo")
        shutil.rmtree(earlier)
    clip = simulate_clip(config, seed, out, base, images=True)
    if log is not None:
        log(f"rendered {clip / (config.name + '.mp4')} and {clip / 'img1'} ({frames} frames)")
    run = track_video(clip / "img1", out / "tracks", telemetry=clip / "telemetry.csv", overwrite=True,
                      progress=progress, log=log)
    truth = read_mot(clip / "gt" / "gt.txt")
    results = combine([evaluate_sequence(config.name, truth, run.tracks(), frames)])
    return DemoResult(clip, run, results, len(set(truth.annotated().id.tolist())))
