"""The paper's ablation in one call: Baseline, + CMC, + ALT, + CLS, + DDCF and GOG on the same frames.

``ablation(data_dir)`` finds every ``crowdtrack sim`` sequence under ``data_dir`` (any depth: a
folder holding ``sim.yaml``, its video and ``gt/gt.txt``), groups them by the preset recorded in
``sim.yaml``, and runs on each frame, once: the localiser (DOT-lite: points and features) and
CMC; then every configuration's tracker steps on the same frame, in lockstep:

* **Baseline**: the ``paper`` tracker preset (10 px gate, min hits 30, max age 60);
* **+CMC**: with the camera-motion warp;
* **+ALT**: and the altitude-aware gate (the sequence's telemetry altitude);
* **+CLS**: and the crop classifier's validation (shipped weights);
* **+DDCF**: and the correlation filters on the localiser's features: the paper's full system;
* **+DDCF (authors')**: the same with the authors' filter behaviour (``dcf.AUTHORS_DCF``);
* **crowdtrack**: our ``crowdtrack`` preset with all four modules;
* **GOG**: the offline baseline on the same detections.

With ``remove_duplicates`` (``crowdtrack ablation --remove-duplicates``) every paper row's tracker
also removes duplicate tracks (``LifecycleConfig.duplicate_radius``, ``DUPLICATE_RADIUS`` base
gates), as BoT-SORT, where the paper's CMC comes from, does: the paper's SORT lets a track that
lost its person coast beside the new track that took them over, and once CMC keeps that coasting
prediction on the person the two share the detections and the person's id flickers between
them, so without it CMC raises the ID switches it should lower.

Each row is scored against the sequence's ground truth with the paper's protocol; frames per
second is the tracker's own (its steps, plus CMC for the rows that use it; the localiser, shared
by all rows, is reported once).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from crowdtrack.config import read_yaml
from crowdtrack.errors import InputError
from crowdtrack.io.mot import read_mot
from crowdtrack.io.source import open_source
from crowdtrack.io.telemetry import read_altitudes
from crowdtrack.io.weights import load_classifier, load_localiser
from crowdtrack.jobs._online import altitude_at
from crowdtrack.jobs._ray import Cluster, ray_map
from crowdtrack.localise.infer import Localiser
from crowdtrack.metrics.evaluate import combine, evaluate_sequence
from crowdtrack.offline.gog import gog_tracks
from crowdtrack.track.classify import CropClassifier
from crowdtrack.track.cmc import CameraMotionEstimator
from crowdtrack.track.config import TrackerConfig, preset, with_overrides
from crowdtrack.track.dcf import AUTHORS_DCF
from crowdtrack.track.lag import DEFAULT_LAG_S, LaggedOutput, lag_frames
from crowdtrack.track.sequence import tracks_table
from crowdtrack.track.tracker import Tracker
from crowdtrack.types import FrameContext, MotTable, TrackedPoints

ROWS = ("Baseline", "+CMC", "+ALT", "+CLS", "+DDCF", "+DDCF (authors')", "crowdtrack")


@dataclass(frozen=True, slots=True)
class Row:
    """One configuration of the ablation: a tracker, whether it gets the CMC warp, and how late its
    output is settled (seconds; 0: strictly online, as the paper's rows are)."""

    tracker: TrackerConfig
    cmc: bool
    lag_s: float = 0.0


#: Duplicate removal's reach in base gates (``--remove-duplicates``): 5 px at the paper's 10 px gate,
#: about 0.35 m on the ground at any altitude under the ALT gate.
DUPLICATE_RADIUS = 0.5


def rows(remove_duplicates: bool = False, lag_s: float = DEFAULT_LAG_S) -> dict[str, Row]:
    """The paper's cumulative rows, strictly online as the paper wrote them (each with duplicate removal
    if asked), then ours with the bounded lag of ``crowdtrack track`` (``lag_s``)."""
    paper = with_overrides(preset("paper"),
                           {"lifecycle.duplicate_radius": DUPLICATE_RADIUS if remove_duplicates else 0.0})
    alt = paper.with_modules(alt=True)
    return {
        "Baseline": Row(paper, False),
        "+CMC": Row(paper, True),
        "+ALT": Row(alt, True),
        "+CLS": Row(alt.with_modules(cls=True), True),
        "+DDCF": Row(alt.with_modules(cls=True, ddcf=True), True),
        "+DDCF (authors')": Row(replace(alt.with_modules(cls=True, ddcf=True), dcf=AUTHORS_DCF), True),
        "crowdtrack": Row(preset("crowdtrack").with_modules(cls=True, ddcf=True), True, lag_s),
    }


def find_sequences(data_dir: Path) -> dict[str, list[Path]]:
    """``crowdtrack sim`` sequence folders under ``data_dir``, grouped by the preset their sim.yaml names."""
    groups: dict[str, list[Path]] = {}
    for meta in sorted(Path(data_dir).rglob("sim.yaml")):
        folder = meta.parent
        doc = read_yaml(meta)
        if not isinstance(doc, dict) or not isinstance(doc.get("preset", doc.get("name")), str):
            raise InputError(meta, "not a crowdtrack sim.yaml (no preset or name)")
        name = str(doc.get("preset", doc.get("name")))  # files of earlier versions hold only the name
        if not (folder / "gt" / "gt.txt").is_file():
            raise InputError(folder, "a sim sequence without gt/gt.txt")
        groups.setdefault(name, []).append(folder)
    if not groups:
        raise InputError(data_dir, "no crowdtrack sim sequences (folders with sim.yaml) under this folder")
    return groups


def _video_of(folder: Path) -> Path:
    """The sequence's video: ``<folder name>.mp4`` as ``crowdtrack sim`` names it, else its only ``.mp4``."""
    own = folder / f"{folder.name}.mp4"
    videos = sorted(folder.glob("*.mp4"))
    if own.exists() or not videos:
        if not own.exists():
            raise InputError(own, "no such video: a sim sequence holds <name>.mp4")
        return own
    return videos[0]


@dataclass(frozen=True, slots=True, eq=False)
class _Inputs:
    """One sequence's ground truth and altitudes, read (and its video opened) before any sequence runs."""

    truth: MotTable
    altitudes: np.ndarray | None


def check_sequence(folder: Path) -> _Inputs:
    """Read a sequence's ground truth and telemetry and open its video (its first frame decoded), so that a
    bad file in the last sequence is found before the first one has run."""
    truth = read_mot(folder / "gt" / "gt.txt")
    altitudes = read_altitudes(folder / "telemetry.csv") if (folder / "telemetry.csv").is_file() else None
    open_source(_video_of(folder)).close()
    return _Inputs(truth, altitudes)


def run_sequence(folder: Path, localiser: Localiser, classifier: CropClassifier, configs: dict[str, Row],
                 altitudes: np.ndarray | None = None) -> tuple[dict[str, MotTable], dict[str, float], float, int]:
    """Every configuration's tracks of one sequence, their tracker seconds, the localiser's seconds, frames."""
    source = open_source(_video_of(folder))
    fps = source.fps or 25.0
    trackers = {k: LaggedOutput(Tracker(r.tracker, classifier=classifier if r.tracker.classify else None),
                                lag_frames(r.lag_s, fps)) for k, r in configs.items()}
    outputs: dict[str, list[TrackedPoints]] = {k: [] for k in configs}
    seconds = dict.fromkeys(list(configs) + ["GOG"], 0.0)
    detections = []
    cmc = CameraMotionEstimator()
    localise_s, cmc_s, frames = 0.0, 0.0, 0
    for index, rgb in source:
        t0 = time.perf_counter()
        found, features = localiser(np.ascontiguousarray(rgb[..., ::-1]))
        t1 = time.perf_counter()
        motion = cmc.update(rgb, exclude=found[:, :2])
        cmc_s += time.perf_counter() - t1
        localise_s += t1 - t0
        frames += 1
        alt = altitude_at(altitudes, index)
        detections.append((np.full(len(found), index), found[:, :2].astype(np.float64), found[:, 2].astype(np.float64)))
        for key, row in configs.items():
            warp = motion.warp if row.cmc and motion.ok else None
            ctx = FrameContext.from_localiser(index, rgb, found, features, alt, warp)
            t2 = time.perf_counter()
            outputs[key].extend(trackers[key].step(ctx)[1])
            seconds[key] += time.perf_counter() - t2
    for key, row in configs.items():
        outputs[key].extend(trackers[key].flush())
        if row.cmc:
            seconds[key] += cmc_s
    f, xy, conf = (np.concatenate([d[i] for d in detections]) for i in range(3))
    det = MotTable.from_points(f, np.zeros(len(f), np.int64), xy.reshape(-1, 2), conf)
    t3 = time.perf_counter()
    tracks = {k: tracks_table(v) for k, v in outputs.items()}
    tracks["GOG"] = gog_tracks(det)
    seconds["GOG"] = time.perf_counter() - t3
    return tracks, seconds, localise_s, frames


def ablation(data_dir: Path, localiser: Localiser | None = None, classifier: CropClassifier | None = None,
             progress: Callable[[str], None] | None = None, remove_duplicates: bool = False,
             lag_s: float = DEFAULT_LAG_S, cluster: Cluster | None = None) -> dict[str, dict[str, dict[str, float]]]:
    """``{preset: {row: {combined metrics..., "fps": ...}}}`` over the sequences under ``data_dir``
    (``lag_s``: the ``crowdtrack`` row's lag; the paper's rows are strictly online).

    With ``cluster`` each sequence is one task on a Ray cluster (:func:`run_on_ray`), the rest as here."""
    groups = find_sequences(data_dir)
    inputs = {folder: check_sequence(folder) for folders in groups.values() for folder in folders}
    localiser = localiser or load_localiser()
    classifier = classifier or load_classifier()
    configs = rows(remove_duplicates, lag_s)
    if cluster is not None:
        runs = run_on_ray([f for folders in groups.values() for f in folders], localiser, classifier, configs,
                          {f: i.altitudes for f, i in inputs.items()}, cluster, progress)
        progress = None
    report: dict[str, dict[str, dict[str, float]]] = {}
    for group, folders in groups.items():
        results: dict[str, list] = {k: [] for k in [*configs, "GOG"]}
        seconds = dict.fromkeys(results, 0.0)
        localise_s, frames = 0.0, 0
        for folder in folders:
            if progress is not None:
                progress(f"{group}: {folder.name}")
            tracks, secs, loc_s, n = runs[folder] if cluster is not None else run_sequence(
                folder, localiser, classifier, configs, inputs[folder].altitudes)
            for key, table in tracks.items():
                results[key].append(evaluate_sequence(folder.name, inputs[folder].truth, table, n))
                seconds[key] += secs[key]
            localise_s, frames = localise_s + loc_s, frames + n
        report[group] = {key: {**combine(res).summary(), "fps": frames / max(seconds[key], 1e-9)}
                         for key, res in results.items()}
        report[group]["_localiser"] = {"fps": frames / max(localise_s, 1e-9), "sequences": len(folders),
                                       "frames": frames}
    return report


def run_on_ray(folders: list[Path], localiser: Localiser, classifier: CropClassifier, configs: dict[str, Row],
               altitudes: dict[Path, np.ndarray | None], cluster: Cluster,
               progress: Callable[[str], None] | None = None) -> dict[Path, tuple]:
    """:func:`run_sequence` of every folder, one Ray task each (the networks sent once to the object store)."""
    def done(index: int, _: object) -> None:
        if progress is not None:
            progress(f"done {folders[index].name}")

    runs = ray_map(_sequence_task, [(f.absolute(), configs, altitudes[f]) for f in folders], cluster, "--address", done,
                   shared=(localiser, classifier))
    return dict(zip(folders, runs, strict=True))


def _sequence_task(localiser: Localiser, classifier: CropClassifier, folder: Path, configs: dict[str, Row],
                   altitudes: np.ndarray | None) -> tuple:
    """:func:`run_sequence` as a Ray task: the networks first, from the object store."""
    return run_sequence(folder, localiser, classifier, configs, altitudes)


def markdown(report: dict[str, dict[str, dict[str, float]]]) -> str:
    """The report as the paper's tables, one per preset."""
    lines = []
    for group, table in report.items():
        loc = table["_localiser"]
        lines += [f"### {group}: {loc['sequences']} sequences, {loc['frames']} frames (localiser "
                  f"{loc['fps']:.1f} fps, not in the rows' fps)", "",
                  "| method | HOTA | T-mAP | T-AP@10 | ID-SW | Tr-MAE | Tr-nMAE | point-HOTA | fps |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for key in [*ROWS, "GOG"]:
            s = table[key]
            lines.append(f"| {key} | {s['HOTA']:.3f} | {s['T-mAP']:.1f} | {s['T-AP@10']:.1f} | {s['IDSW']} | "
                         f"{s['Tr-MAE']:.1f} ± {s['Tr-MAE-std']:.1f} | {s['Tr-nMAE']:.3f} ± {s['Tr-nMAE-std']:.3f} | "
                         f"{s['PointHOTA']:.3f} | {s['fps']:.0f} |")
        lines.append("")
    return "\n".join(lines)
