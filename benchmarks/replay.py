"""Replay benchmark: the point tracker on simulated detections of real trajectories.

For each dataset of ``../shared/data``, the detection-noise model (its preset for that dataset,
seed 0) turns the ground truth into detections; each tracker preset and the offline GOG baseline
track them; ``crowdtrack``'s evaluation scores the tracks with the paper's protocol. With
``--synthetic N`` the same runs on N sequences of each of two ``crowdtrack sim`` presets that no
setting was chosen on (a hovering and a moving drone). Also printed: the detections' L-AP@10 (the
calibration anchor against the paper's localiser), the tracker's frames per second (detections in
memory, no I/O, one process), and its cost per frame on synthetic crowds of growing size.

Usage::

    python benchmarks/replay.py [--data ../shared/data/gt] [--sequences N] [--presets paper,crowdtrack]
                                [--synthetic N [--synthetic-seed 1000] [--skip-real]] [--set NAME=VALUE ...]
                                [--authors-code DIR] [--model classic,crowding,peaky]

``--model`` picks the detector model(s): ``classic`` (``sim/detections.py``, the default),
``crowding`` (``sim/crowding.py``) and ``peaky`` (``sim/peaky.py``), each dataset with that model's
preset for it (``dronecrowd-crowding``, ``upcount-peaky``, ...); several, comma-separated, run one
after the other, so that a setting can be judged on all of them at once.

Peers run on the same detections besides the presets: ``gog`` (crowdtrack's offline baseline),
``norfair`` (when installed) and ``authors``, the authors' own tracker from a checkout of
up-count/uav-dot-track (``authors_tracker.py``).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from authors_tracker import authors_tracks

from crowdtrack.errors import ConfigError
from crowdtrack.io.sequences import list_gt_sequences, read_gt_sequence
from crowdtrack.jobs.track_detections import sequence_altitude
from crowdtrack.metrics.evaluate import combine, evaluate_sequence
from crowdtrack.metrics.localisation import localisation_ap
from crowdtrack.offline.gog import gog_tracks
from crowdtrack.sim.detections import noise_preset, simulate_detections
from crowdtrack.track.config import PRESETS, TrackerConfig, parse_settings, preset, with_overrides
from crowdtrack.track.lag import default_lag_s, lag_frames
from crowdtrack.track.sequence import track_sequence, tracks_table
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, MotTable

DATASETS = {"dronecrowd": ("dronecrowd", "dronecrowd"), "upcount-track": ("upcount", None)}
#: Image sizes (``../shared/data/README.md``; the seqinfo files there do not hold them).
FRAME_SIZE = {"dronecrowd": (1920, 1080), "upcount-track": (3840, 2160)}
#: Trackers that are not presets of crowdtrack's: run on the same detections for comparison.
PEERS = ("gog", "norfair", "authors")
#: UP-COUNT-TRACK's per-frame altitude is not in ../shared/data; its flights span 29-100 m.
UPCOUNT_ALTITUDE_M = 60.0
#: Frame rate of both datasets (DroneCrowd 25 fps; UP-COUNT-TRACK annotated at 25 fps), for the lag.
FPS = 25.0


def norfair_tracks(det: MotTable, num_frames: int, altitude_m: np.ndarray) -> MotTable:
    """Norfair 2.3 (a peer tracker, benchmark only) on the same detections, set up like the paper's tracker.

    Euclidean distance with the paper's altitude-aware gate as ``distance_threshold`` (the altitude
    is constant within each sequence here), ``hit_counter_max = 60`` (max_age) and
    ``initialization_delay = 29`` (min_hits 30). Norfair pins numpy < 2 but runs on numpy 2:
    install it with ``pip install --no-deps norfair==2.3.0 filterpy``.
    """
    from norfair import Detection
    from norfair import Tracker as NorfairTracker

    gate = max(10.0, 100.0 / float(altitude_m[0]) * 10.0)
    tracker = NorfairTracker(distance_function="euclidean", distance_threshold=gate, hit_counter_max=60,
                             initialization_delay=29)
    bounds = np.searchsorted(det.frame, np.arange(1, num_frames + 2))
    xy, conf = det.xy, det.conf
    rows = []
    for f in range(1, num_frames + 1):
        lo, hi = bounds[f - 1], bounds[f]
        found = tracker.update([Detection(points=xy[i:i + 1], scores=conf[i:i + 1]) for i in range(lo, hi)])
        rows += [(f, o.id, *o.estimate[0], float(o.last_detection.scores[0])) for o in found if not o.is_initializing]
    if not rows:
        return MotTable.empty()
    a = np.array(rows)
    return MotTable.from_points(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2:4], a[:, 4])


Sequence = tuple[str, MotTable, int, np.ndarray, tuple[int, int]]


def tracker_config(name: str, overrides: dict[str, object] | None = None) -> TrackerConfig:
    """A tracker preset with the ``--set`` changes."""
    return with_overrides(preset(name), overrides or {})


def real_sequences(data: Path, dataset: str, n_seq: int | None) -> Iterator[Sequence]:
    """(name, ground truth, frames, per-frame altitude, image size) of the real sequences in ``../shared/data``."""
    _, altitude_spec = DATASETS[dataset]
    root = data / dataset
    for name in list_gt_sequences(root)[:n_seq]:
        seq = read_gt_sequence(root, name)
        n = seq.info.length
        alt = sequence_altitude(name, altitude_spec, n) if altitude_spec else np.full(n, UPCOUNT_ALTITUDE_M)
        yield name, seq.table, n, alt, FRAME_SIZE[dataset]


def synthetic_sequences(sim_preset: str, count: int, first_seed: int = 1000) -> Iterator[Sequence]:
    """Sequences no tracker setting was chosen on: ``crowdtrack sim`` crowds (seeds first_seed, first_seed + 1, ...),
    their ground truth projected through the simulated flight, with its true per-frame altitude."""
    from crowdtrack.sim.clip import ground_truth
    from crowdtrack.sim.config import load_preset

    config, base = load_preset(sim_preset)
    for seed in range(first_seed, first_seed + count):
        table, flight = ground_truth(config, seed, base)
        yield f"{sim_preset}-{seed}", table, config.frames, flight.alt_m, (config.camera.width, config.camera.height)


def replay(label: str, sequences: Iterator[Sequence], presets: list[str], noise_name: str, seed: int = 0,
           overrides: dict[str, object] | None = None, authors_code: Path | None = None,
           lag_s: float | None = None) -> None:
    """One table: every preset on ``sequences`` (our presets with their own default lag at 25 fps,
    ``crowdtrack`` 2 s and the paper's 0, unless ``lag_s`` is given)."""
    rng = np.random.default_rng(seed)
    results: dict[str, list] = {p: [] for p in presets}
    seconds = dict.fromkeys(presets, 0.0)
    loc, frames, offset, names = [], 0, 0, []
    for name, truth, n, alt, size in sequences:
        names.append(name)
        det = simulate_detections(truth, n, noise_preset(noise_name), rng)
        kept = truth.annotated()
        loc.append((kept.frame + offset, kept.xy, det.frame + offset, det.xy, det.conf))
        offset += n + 1
        frames += n
        for p in presets:
            t0 = time.perf_counter()
            if p == "gog":
                tracks = gog_tracks(det)
            elif p == "norfair":
                tracks = norfair_tracks(det, n, alt)
            elif p == "authors":
                tracks = authors_tracks(det, n, size, authors_code)
            else:
                lag = lag_frames(default_lag_s(p) if lag_s is None else lag_s, FPS)
                tracks = tracks_table(track_sequence(det, n, tracker_config(p, overrides), alt, frame_size=size,
                                                     lag=lag))
            seconds[p] += time.perf_counter() - t0
            results[p].append(evaluate_sequence(name, truth, tracks, n))
    if not names:
        return
    cat = np.concatenate
    lap = localisation_ap(*(cat([x[i] for x in loc]) for i in range(5))).at(10.0)
    lags = "each preset's own lag (crowdtrack 2 s)" if lag_s is None else f"lag {lag_s:g} s"
    print(f"\n### {label}: {len(names)} sequences, {frames} frames, noise {noise_name} seed {seed}, "
          f"detections L-AP@10 {lap:.1f}, {lags}\n")
    print("| tracker | HOTA | T-mAP | T-AP@10 | ID-SW / seq | ID-SW / 10k matches | Tr-MAE | Tr-nMAE | IDs (GT) "
          "| fps |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for p in presets:
        s = combine(results[p]).summary()
        matches = sum(r.clear.TP for r in results[p])  # CLEAR's matched ground-truth points: what was followed
        print(f"| {p} | {s['HOTA']:.3f} | {s['T-mAP']:.1f} | {s['T-AP@10']:.1f} | {s['IDSW'] / len(names):.1f} | "
              f"{s['IDSW'] / max(matches, 1) * 1e4:.1f} | {s['Tr-MAE']:.1f} | {s['Tr-nMAE']:.3f} | "
              f"{s['IDs']} ({s['GT_IDs']}) | {frames / seconds[p]:.0f} |")


def scaling(presets: list[str], sizes: tuple[int, ...] = (50, 200, 500, 1000, 2000), frames: int = 150,
            overrides: dict[str, object] | None = None, repeats: int = 3) -> None:
    """Milliseconds per frame on synthetic crowds: walkers with 80 % recall and 1 px jitter (best of ``repeats``)."""
    print("\n### Cost per frame against crowd size (synthetic walkers, 80 % recall, fastest of 3 runs)\n")
    print("| tracker | " + " | ".join(f"{n} people" for n in sizes) + " | log-log slope |")
    print("|---|" + "---|" * (len(sizes) + 1))
    for p in presets:
        ms = []
        for n in sizes:
            rng = np.random.default_rng(n)
            side = np.sqrt(n) * 60.0  # about one person per 60 x 60 px
            start = rng.uniform(0, side, (n, 2))
            velocity = rng.normal(0, 1.0, (n, 2))
            ctx = []
            for f in range(1, frames + 1):
                keep = rng.random(n) < 0.8
                pts = (start + velocity * f + rng.normal(0, 1.0, (n, 2)))[keep]
                ctx.append(FrameContext(f, pts, rng.uniform(0.3, 1.0, len(pts))))
            runs = []
            for _ in range(repeats):  # the fastest of a few runs: this machine's speed swings between runs
                tracker = Tracker(tracker_config(p, overrides))
                t0 = time.perf_counter()
                for c in ctx:
                    tracker.step(c)
                runs.append(time.perf_counter() - t0)
            ms.append(min(runs) / frames * 1e3)
        slope = np.polyfit(np.log(sizes), np.log(ms), 1)[0]
        print(f"| {p} | " + " | ".join(f"{m:.2f} ms" for m in ms) + f" | {slope:.2f} |")


def noise_names(models: list[str], noise: str | None, image_fixed_fp: bool) -> list[dict[str, str]]:
    """Per detector model, the noise preset for each dataset's own (``dronecrowd``, ``upcount``).

    ``classic`` is ``sim/detections.py``'s model (``-image-fp``: its earlier version); any other
    model ``M`` has the presets ``<dataset>-M``. ``noise``, when given, replaces the dataset's own.
    """
    if image_fixed_fp and models != ["classic"]:
        raise SystemExit("replay.py: --image-fixed-fp is a variant of the classic model only")
    names = []
    for model in models:
        suffix = ("-image-fp" if image_fixed_fp else "") if model == "classic" else f"-{model}"
        names.append({own: (noise or own) + suffix for own in ("dronecrowd", "upcount")})
    try:
        for name in (n for per_model in names for n in per_model.values()):
            noise_preset(name)
    except ConfigError as err:
        raise SystemExit(f"replay.py: {err}") from None
    return names


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path(__file__).parents[1] / "../shared/data/gt")
    parser.add_argument("--sequences", type=int, default=None, help="first N sequences of each dataset")
    parser.add_argument("--presets", default=",".join([*PRESETS, "gog"]),
                        help="tracker presets, gog, norfair (when installed) and authors (with --authors-code)")
    parser.add_argument("--authors-code", type=Path, default=None, metavar="DIR",
                        help="a checkout of up-count/uav-dot-track: run the authors' own tracker as preset 'authors'")
    parser.add_argument("--skip-scaling", action="store_true")
    parser.add_argument("--noise-seed", type=int, default=0)
    parser.add_argument("--noise", default=None, help="one noise preset for both datasets (default: each its own)")
    parser.add_argument("--image-fixed-fp", action="store_true",
                        help="the earlier noise model, false positives fixed in the image (presets *-image-fp)")
    parser.add_argument("--model", default="classic",
                        help="detector models, comma-separated: classic, crowding, peaky (presets <dataset>-<model>)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="change a tracker setting of every preset run (repeatable), e.g. lifecycle.max_age=60")
    parser.add_argument("--synthetic", type=int, default=0,
                        help="also N unseen crowdtrack sim sequences of each of dronecrowd-like and upcount-like")
    parser.add_argument("--synthetic-seed", type=int, default=1000, help="seed of the first synthetic sequence")
    parser.add_argument("--skip-real", action="store_true", help="only the synthetic sequences")
    parser.add_argument("--lag", type=float, default=None,
                        help="lag of our presets, s (default: each its own, crowdtrack 2 s, the paper's 0)")
    args = parser.parse_args()
    presets = args.presets.split(",")
    try:
        overrides = parse_settings(args.set)
        for p in presets:
            if p not in PEERS:
                tracker_config(p, overrides)
    except ConfigError as err:
        raise SystemExit(f"replay.py: {err}") from None
    if "authors" in presets and args.authors_code is None:
        raise SystemExit("replay.py: preset 'authors' needs --authors-code DIR (a checkout of up-count/uav-dot-track)")
    for noise_of in noise_names(args.model.split(","), args.noise, args.image_fixed_fp):
        for dataset, (noise, _) in ({} if args.skip_real else DATASETS).items():
            replay(dataset, real_sequences(args.data, dataset, args.sequences), presets, noise_of[noise],
                   args.noise_seed, overrides, args.authors_code, args.lag)
        for sim_preset, noise in (("dronecrowd-like", "dronecrowd"), ("upcount-like", "upcount")):
            if args.synthetic:
                last = args.synthetic_seed + args.synthetic - 1
                replay(f"crowdtrack sim {sim_preset} (seeds {args.synthetic_seed}-{last})",
                       synthetic_sequences(sim_preset, args.synthetic, args.synthetic_seed), presets,
                       noise_of[noise], args.noise_seed, overrides, args.authors_code, args.lag)
    if not args.skip_scaling:
        scaling([p for p in presets if p not in PEERS], overrides=overrides)


if __name__ == "__main__":
    main()
