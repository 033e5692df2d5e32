"""The ``crowdtrack`` command line: thin commands that parse options and call the library.

Errors the user can fix (a bad file, a bad option) are printed on one line to stderr with exit
code 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import json
import shutil
import sys
from importlib import resources
from pathlib import Path
from typing import Annotated

import typer

from crowdtrack.errors import ConfigError, CrowdtrackError, InputError

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Track and count people in drone video.")

SAMPLE = "sample"


def _fail(err: CrowdtrackError) -> None:
    typer.echo(f"crowdtrack: error: {err}", err=True)
    raise typer.Exit(code=2)


def _write_json(path: Path, doc: object) -> None:
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    typer.echo(f"wrote {path}")


def _check_output(path: Path | None) -> None:
    if path is not None and path.exists() and path.is_dir():
        _fail(InputError(path, "is a folder; give a file name for the output"))
    if path is not None and not path.parent.exists():
        _fail(InputError(path, "the folder of this output file does not exist"))


@app.command("eval")
def eval_command(
    gt: Annotated[Path, typer.Option(help="Ground-truth folder: <seq>/gt/gt.txt and <seq>/seqinfo.ini.")],
    pred: Annotated[Path, typer.Option(help="Prediction folder: one <seq>.txt per sequence.")],
    seqmap: Annotated[Path | None, typer.Option(help="Sequence map (header 'name', one sequence per line).")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write all results as JSON here.")] = None,
    allow_missing: Annotated[bool, typer.Option(help="Score a sequence with no prediction file as empty.")] = False,
    tap_grid: Annotated[bool, typer.Option(help="Also report T-AP over distances 1..25 px (JSON).")] = False,
    per_sequence: Annotated[bool, typer.Option(help="Print one row per sequence too.")] = False,
    jobs: Annotated[int, typer.Option(help="Worker processes (sequences are scored in parallel).")] = 1,
) -> None:
    """Score tracker output with the paper's protocol (HOTA, T-mAP, T-AP@10, ID-SW, Tr-MAE, Tr-nMAE)."""
    from crowdtrack.cli.report import eval_json, render_eval
    from crowdtrack.metrics.evaluate import EvalConfig
    from crowdtrack.workflows import evaluate_folders

    _check_output(json_out)
    config = EvalConfig(tap_grid=tap_grid)
    try:
        result = evaluate_folders(gt, pred, seqmap=seqmap, allow_missing=allow_missing, config=config, jobs=jobs)
    except CrowdtrackError as err:
        _fail(err)
    render_eval(result, per_sequence=per_sequence)
    if json_out is not None:
        _write_json(json_out, eval_json(result, config))


@app.command("eval-loc")
def eval_loc_command(
    gt: Annotated[Path, typer.Option(help="Ground-truth folder: <seq>/gt/gt.txt and <seq>/seqinfo.ini.")],
    dets: Annotated[Path, typer.Option(help="Detection folder: one <seq>.txt of MOT rows per sequence.")],
    seqmap: Annotated[Path | None, typer.Option(help="Sequence map file.")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the results as JSON here.")] = None,
    allow_missing: Annotated[bool, typer.Option(help="Score a sequence with no detection file as empty.")] = False,
) -> None:
    """Score point detections with DroneCrowd's localisation protocol (L-mAP, L-AP@10/15/20)."""
    from crowdtrack.workflows import evaluate_localisation

    _check_output(json_out)
    try:
        res = evaluate_localisation(gt, dets, seqmap=seqmap, allow_missing=allow_missing)
    except CrowdtrackError as err:
        _fail(err)
    summary = {"L-mAP": res.l_map, "L-AP@10": res.at(10.0), "L-AP@15": res.at(15.0), "L-AP@20": res.at(20.0),
               "GT_points": res.num_gt, "detections": res.num_detections}
    typer.echo("  ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in summary.items()))
    if json_out is not None:
        summary["AP"] = dict(zip([f"{d:g}" for d in res.distances], res.ap.tolist(), strict=True))
        _write_json(json_out, summary)


@app.command("perturb")
def perturb_command(
    gt: Annotated[Path, typer.Option(help="Ground-truth folder to derive predictions from.")],
    out: Annotated[Path, typer.Option(help="Folder for the <seq>.txt prediction files.")],
    seed: Annotated[int, typer.Option(help="Random seed: the same seed gives the same files.")] = 0,
    jitter_px: Annotated[float, typer.Option(help="Position noise (Gaussian sigma, px).")] = 1.5,
    miss_rate: Annotated[float, typer.Option(help="Fraction of points dropped.")] = 0.05,
    fragment_rate: Annotated[float, typer.Option(help="Per-point chance of a track break.")] = 0.002,
    swap_rate: Annotated[float, typer.Option(help="Per-point chance of an id swap with a neighbour.")] = 0.001,
    false_track_ratio: Annotated[float, typer.Option(help="False tracks per ground-truth track.")] = 0.1,
) -> None:
    """Derive tracker-like predictions from ground truth with a seeded error model."""
    from crowdtrack.sim.perturb import PerturbConfig
    from crowdtrack.workflows import perturb_folder

    try:
        config = PerturbConfig(jitter_px=jitter_px, miss_rate=miss_rate, fragment_rate=fragment_rate,
                               swap_rate=swap_rate, false_track_ratio=false_track_ratio)
        written = perturb_folder(gt, out, seed=seed, config=config)
    except CrowdtrackError as err:
        _fail(err)
    typer.echo(f"wrote {len(written)} prediction files to {out}")


@app.command("sample")
def sample_command(
    out: Annotated[Path, typer.Argument(help="Folder to copy the built-in sample ground truth into.")],
) -> None:
    """Copy the built-in sample of real ground truth (one DroneCrowd, one UP-COUNT-TRACK sequence)."""
    if out.exists() and any(out.iterdir()):
        _fail(InputError(out, "exists and is not empty"))
    src = resources.files("crowdtrack") / "data" / SAMPLE
    with resources.as_file(src) as path:
        shutil.copytree(path, out, dirs_exist_ok=True)
    typer.echo(f"copied the sample ground truth to {out} (see {out / 'ATTRIBUTION.md'})")


@app.command("sim")
def sim_command(
    out: Annotated[Path, typer.Option(help="Folder to write the sequence folder <name>/ into.")],
    preset: Annotated[str, typer.Option(help="dronecrowd-like, upcount-like, dense, tiny, or a YAML file.")] = "tiny",
    frames: Annotated[int | None, typer.Option(help="Clip length (default: the preset's).")] = None,
    seed: Annotated[int, typer.Option(help="Random seed: the same seed gives the same clip.")] = 0,
    name: Annotated[str | None, typer.Option(help="Sequence name (default: the preset's).")] = None,
    images: Annotated[bool, typer.Option(help="Also write every frame as img1/000001.jpg (training data).")] = False,
) -> None:
    """Render a synthetic drone-crowd clip with exact ground truth, telemetry and camera model."""
    from dataclasses import replace

    from rich.progress import Progress

    from crowdtrack.sim.clip import simulate_clip
    from crowdtrack.sim.config import load_preset

    try:
        config, base = load_preset(preset)
        config = replace(config, **({"frames": frames} if frames is not None else {}),
                         **({"name": name} if name is not None else {}))
        with Progress(transient=True) as bar:
            task = bar.add_task(f"rendering {config.name}", total=config.frames)
            folder = simulate_clip(config, seed, out, base, progress=lambda k: bar.advance(task, k), images=images,
                                   preset=Path(preset).stem if base is not None else preset)
    except CrowdtrackError as err:
        _fail(err)
    typer.echo(f"wrote {folder} ({config.frames} frames, seed {seed})")


train_app = typer.Typer(no_args_is_help=True, help="Train the localiser or the crop classifier.")
app.add_typer(train_app, name="train")

#: The training commands' data options (the MOT layout ``crowdtrack sim --images`` writes).
TrainingData = Annotated[Path, typer.Option("--data", help="Training sequences: <seq>/img1/*.jpg with "
                                                           "<seq>/gt/gt.txt.")]
HeldOut = Annotated[Path | None, typer.Option("--val", help="Validation sequences, same layout (default: the last "
                                                            "sequence of --data, held out).")]


@train_app.command("localiser")
def train_localiser_command(
    data: TrainingData,
    out: Annotated[Path, typer.Option(help="Folder for the checkpoints (last.pt each epoch, best.pt).")],
    val: HeldOut = None,
    config: Annotated[str, typer.Option(help="Architecture: dot-lite.")] = "dot-lite",
    epochs: Annotated[int, typer.Option(help="Epochs.")] = 10,
    steps: Annotated[int, typer.Option(help="Optimiser steps per epoch.")] = 100,
    batch: Annotated[int, typer.Option(help="Crops per step.")] = 8,
    crop: Annotated[int, typer.Option(help="Crop side, px (a multiple of 32).")] = 256,
    lr: Annotated[float, typer.Option(help="Peak learning rate (AdamW, cosine decay).")] = 2e-3,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    resume: Annotated[Path | None, typer.Option(help="Continue from this last.pt.")] = None,
) -> None:
    """Train DOT-lite on frames with point labels (crowdtrack sim --images writes them)."""
    from rich.progress import Progress

    from crowdtrack.localise.train import TrainConfig, train

    if config != "dot-lite":
        _fail(ConfigError("config", f"only dot-lite trains here so far, got {config!r}"))
    try:
        cfg = TrainConfig(epochs=epochs, steps_per_epoch=steps, batch=batch, crop=crop, lr=lr, seed=seed)
        with Progress() as bar:
            task = bar.add_task("training", total=epochs * steps)

            def progress(step: int, total: int, parts: dict[str, float]) -> None:
                bar.update(task, completed=step, description=f"loss {parts['loss']:.3f}")

            best = train(data, val, out, cfg, resume=resume, log=bar.console.print, progress=progress)
    except CrowdtrackError as err:
        _fail(err)
    typer.echo(f"best checkpoint: {best}")


@train_app.command("classifier")
def train_classifier_command(
    data: TrainingData,
    out: Annotated[Path, typer.Option(help="Weights file to write (crowdtrack track --weights DIR reads DIR/cls.pt).")],
    val: HeldOut = None,
    epochs: Annotated[int, typer.Option(help="Epochs.")] = 10,
    every: Annotated[int, typer.Option(help="Use every N-th frame.")] = 5,
    batch: Annotated[int, typer.Option(help="Crops per optimiser step.")] = 128,
    lr: Annotated[float, typer.Option(help="Adam's learning rate (the paper's 5e-4).")] = 5e-4,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    hard_negatives: Annotated[bool, typer.Option(help="Also train against the clutter listed in "
                                                      "<seq>/gt/clutter.txt (crowdtrack sim writes it); "
                                                      "--no-hard-negatives: the paper's random background "
                                                      "only.")] = True,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the validation accuracy here.")] = None,
) -> None:
    """Train the crop classifier that validates trajectories (people against spread-out background)."""
    from crowdtrack.track.classify_train import ClassifierTrainConfig, train_classifier

    try:
        cfg = ClassifierTrainConfig(epochs=epochs, every=every, batch=batch, lr=lr, seed=seed,
                                    hard_negatives=hard_negatives)
        report = train_classifier(data, val, out, cfg, log=typer.echo)
    except CrowdtrackError as err:
        _fail(err)
    typer.echo(f"validation accuracy: background {report['background']:.3f}, person {report['person']:.3f}, "
               f"total {report['total']:.3f} ({report['crops']} crops); weights: {out}")
    if json_out is not None:
        _write_json(json_out, report)


@app.command("localise")
def localise_command(
    video: Annotated[Path, typer.Argument(help="A video file (e.g. a crowdtrack sim <seq>.mp4).")],
    out: Annotated[Path, typer.Option(help="Folder for <video stem>.txt (MOT detection rows).")],
    weights: Annotated[Path | None, typer.Option(help="A checkpoint: ours (crowdtrack train localiser) or the "
                                                      "authors' (default: the shipped DOT-lite).")] = None,
    features: Annotated[bool, typer.Option(help="Also write the 16-channel feature maps (float16 .npz).")] = False,
    threshold: Annotated[float, typer.Option(help="Peak probability threshold (the paper: 0.2).")] = 0.2,
    batch: Annotated[int, typer.Option(help="Frames per network pass (more helps on a GPU, little on a CPU).")] = 1,
) -> None:
    """Find the people in every frame of a video: points with confidences (and the feature maps)."""
    from rich.progress import Progress

    from crowdtrack.localise.infer import Localiser, localise_video

    try:
        localiser = Localiser.from_checkpoint(weights, threshold=threshold)
        with Progress(transient=True) as bar:
            task = bar.add_task(f"localising {video.name}", total=None)
            path = localise_video(localiser, video, out, features=features, batch=batch,
                                  progress=lambda frame: bar.update(task, completed=frame))
    except CrowdtrackError as err:
        _fail(err)
    typer.echo(f"wrote {path}")


@app.command("detsim")
def detsim_command(
    gt: Annotated[Path, typer.Option(help="Ground-truth folder to derive detections from.")],
    out: Annotated[Path, typer.Option(help="Folder for the <seq>.txt detection files.")],
    preset: Annotated[str, typer.Option(help="Noise model: dronecrowd or upcount (-image-fp: the earlier model, "
                                             "false positives fixed in the image).")] = "dronecrowd",
    seed: Annotated[int, typer.Option(help="Random seed: the same seed gives the same files.")] = 0,
) -> None:
    """Simulate an imperfect point detector on real trajectories (the detection-noise model)."""
    from crowdtrack.workflows import detsim_folder

    try:
        written = detsim_folder(gt, out, preset=preset, seed=seed)
    except CrowdtrackError as err:
        _fail(err)
    typer.echo(f"wrote {len(written)} detection files to {out}")


@app.command("track-dets")
def track_dets_command(
    dets: Annotated[Path, typer.Option(help="Detection folder: one <seq>.txt of MOT rows per sequence.")],
    out: Annotated[Path, typer.Option(help="Folder for the <seq>.txt tracks (MOT, 20 x 20 boxes).")],
    preset: Annotated[str, typer.Option(help="Tracker: paper, paper-alt, reference, crowdtrack.")] = "crowdtrack",
    altitude: Annotated[str | None, typer.Option(
        help="Flight altitude: 'dronecrowd' (the emulated one), metres, or a folder of <seq>.txt per-frame files.")
    ] = None,
    gt: Annotated[Path | None, typer.Option(help="Ground-truth folder, for the sequence lengths (and image sizes).")
                  ] = None,
    method: Annotated[str, typer.Option(help="online (the point tracker) or gog (the offline baseline).")] = "online",
    frame_size: Annotated[str | None, typer.Option(
        help="Image size WIDTHxHEIGHT, e.g. 1920x1080 (default: imWidth/imHeight of --gt's seqinfo.ini, if there).")
    ] = None,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", metavar="FIELD=VALUE",
        help="Change one setting of the tracker preset (repeatable), e.g. --set output_coasting=30 "
             "(the fields of crowdtrack.track.config.TrackerConfig).")
    ] = None,
) -> None:
    """Track point detections with the point tracker (or GOG), writing each sequence as it goes."""
    from rich.progress import Progress

    from crowdtrack.io.sequences import list_gt_sequences, read_seqinfo
    from crowdtrack.offline.gog import GOGConfig
    from crowdtrack.track.config import parse_settings, with_overrides
    from crowdtrack.track.config import preset as tracker_preset
    from crowdtrack.track.run import track_folder

    try:
        if method not in ("online", "gog"):
            raise ConfigError("method", f"unknown method {method!r}; choose online or gog")
        if method == "gog" and settings:
            raise ConfigError("--set", "changes settings of the online tracker, not of gog")
        config = (with_overrides(tracker_preset(preset), **parse_settings(settings or [])) if method == "online"
                  else GOGConfig())
        lengths, sizes = None, None
        if gt is not None:
            infos = [read_seqinfo(gt / n / "seqinfo.ini", n) for n in list_gt_sequences(gt)]
            lengths = {i.name: i.length for i in infos}
            sizes = {i.name: (i.width, i.height) for i in infos if i.width and i.height}
        if frame_size is not None:
            sizes = _frame_size(frame_size)
        with Progress(transient=True) as bar:
            task = bar.add_task("tracking", total=None)

            def progress(name: str, frame: int, frames: int) -> None:
                bar.update(task, description=f"tracking {name}", completed=frame, total=frames)

            written = track_folder(dets, out, config, altitude=altitude, num_frames=lengths, frame_size=sizes,
                                   progress=progress)
    except CrowdtrackError as err:
        _fail(err)
    typer.echo(f"wrote {len(written)} track files to {out}")


@app.command("ablation")
def ablation_command(
    data: Annotated[Path, typer.Option(help="Folder holding crowdtrack sim sequences (any depth).")],
    out: Annotated[Path, typer.Option(help="Folder for ablation.md and ablation.json.")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the JSON here.")] = None,
    remove_duplicates: Annotated[bool, typer.Option(
        help="Remove duplicate tracks in every paper row, as BoT-SORT does (not in the paper).")] = False,
) -> None:
    """The paper's ablation (Baseline, +CMC, +ALT, +CLS, +DDCF, and GOG) on simulated sequences."""
    from crowdtrack.ablation import ablation, markdown

    try:
        report = ablation(data, progress=lambda name: typer.echo(f"running {name}", err=True),
                          remove_duplicates=remove_duplicates)
    except CrowdtrackError as err:
        _fail(err)
    out.mkdir(parents=True, exist_ok=True)
    text = markdown(report)
    (out / "ablation.md").write_text(text)
    typer.echo(text)
    _write_json(out / "ablation.json", report)
    if json_out is not None:
        _write_json(json_out, report)


def _frame_size(text: str) -> tuple[int, int]:
    """``1920x1080`` -> (1920, 1080)."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() and int(p) > 0 for p in parts):
        raise ConfigError("--frame-size", f"expected WIDTHxHEIGHT in pixels like 1920x1080, got {text!r}")
    return int(parts[0]), int(parts[1])


from crowdtrack.cli import geo as _geo  # noqa: E402, F401  (registers ``crowdtrack geo``; needs ``app`` above)
from crowdtrack.cli import track as _track  # noqa: E402, F401  (registers ``crowdtrack track`` and ``demo``)


def main() -> None:
    """Console-script entry point."""
    app(prog_name="crowdtrack")


if __name__ == "__main__":
    sys.exit(main())
