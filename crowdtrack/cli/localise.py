"""``crowdtrack localise`` and ``crowdtrack train localiser | classifier``: finding people in frames, and
training the networks that do it."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from crowdtrack.cli._common import HeldOut, Seed, TrainingData, warn, write_json
from crowdtrack.errors import ConfigError, check_range

if TYPE_CHECKING:
    from crowdtrack.track.classify_train import ClassifierTrainConfig


def localise_command(
    video: Annotated[Path, typer.Argument(help="A video file (e.g. a crowdtrack sim <seq>.mp4).")],
    out: Annotated[Path, typer.Option(help="Folder for <video stem>.txt (MOT detection rows).")],
    weights: Annotated[Path | None, typer.Option(help="A checkpoint: ours (crowdtrack train localiser) or the "
                                                      "authors', or 'fast': the thinner shipped DOT-lite (default: "
                                                      "the shipped DOT-lite).")] = None,
    features: Annotated[bool, typer.Option(help="Also write the 16-channel feature maps (float16 .npz).")] = False,
    threshold: Annotated[float, typer.Option(help="Peak probability threshold in [0, 1) (the paper: 0.2).")] = 0.2,
    batch: Annotated[int, typer.Option(min=1, max=1024, help="Frames per network pass (more helps on a GPU, little "
                                                             "on a CPU).")] = 1,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace the files an earlier run on this video "
                                                                "left in --out (other files there are kept).")
                         ] = False,
) -> None:
    """Find the people in every frame of a video: points with confidences (and the feature maps)."""
    from rich.progress import Progress

    from crowdtrack.io.weights import load_localiser
    from crowdtrack.jobs.localise_video import check_localise_outputs, localise_video

    check_range(threshold, "--threshold", 0.0, 1.0, high_open=True)
    check_localise_outputs(video, out, features=features, overwrite=overwrite)
    localiser = load_localiser(weights, threshold=threshold)
    with Progress(transient=True) as bar:
        task = bar.add_task(f"localising {video.name}", total=None)
        path = localise_video(localiser, video, out, features=features, batch=batch, overwrite=overwrite,
                              progress=lambda frame: bar.update(task, completed=frame), warn=warn)
    typer.echo(f"wrote {path}")


def train_localiser_command(
    data: TrainingData,
    out: Annotated[Path, typer.Option(help="Folder for the checkpoints (last.pt each epoch, best.pt, train.json).")],
    val: HeldOut = None,
    init: Annotated[str | None, typer.Option(help="Fine-tune from these weights: 'shipped', 'fast' or a DOT-lite "
                                                  "best.pt (default: train from random weights).")] = None,
    config: Annotated[str, typer.Option(help="Architecture: dot-lite.")] = "dot-lite",
    epochs: Annotated[int | None, typer.Option(min=1, help="Epochs (default 10; 4 with --init).")] = None,
    steps: Annotated[int | None, typer.Option(min=1, help="Optimiser steps per epoch (default 100; 50 with "
                                                          "--init).")] = None,
    batch: Annotated[int, typer.Option(min=1, help="Crops per step.")] = 8,
    crop: Annotated[int, typer.Option(help="Crop side, px (a multiple of 32).")] = 256,
    lr: Annotated[float | None, typer.Option(help="Peak learning rate (AdamW, cosine decay; default 2e-3, 5e-4 "
                                                  "with --init).")] = None,
    augment: Annotated[str, typer.Option(help="wide (every scale, rotation, light, blur, noise and compression) "
                                              "or classic (the first shipped weights').")] = "wide",
    seed: Seed = 0,
    resume: Annotated[Path | None, typer.Option(help="Continue from this last.pt.")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace the checkpoints of an earlier training in "
                                                                "--out.")] = False,
) -> None:
    """Train DOT-lite on frames with point labels (crowdtrack sim --images or crowdtrack annotate writes
    them), from random weights or, with --init, from the shipped ones (fine-tuning to your footage)."""
    from rich.progress import Progress

    from crowdtrack.jobs.train import check_apart, train_localiser
    from crowdtrack.localise.train import TrainConfig

    if val is not None:
        check_apart(data, val)
    if config != "dot-lite":
        raise ConfigError("--config", f"only dot-lite trains here so far, got {config!r}")
    tune = init is not None
    try:
        cfg = TrainConfig(epochs=epochs or (4 if tune else 10), steps_per_epoch=steps or (50 if tune else 100),
                          batch=batch, crop=crop, lr=lr if lr is not None else (5e-4 if tune else 2e-3), seed=seed,
                          augment=augment)
    except ConfigError as err:  # its checks name its fields; the user typed the options
        option = {"steps_per_epoch": "--steps"}.get(err.field, f"--{err.field.replace('_', '-')}")
        raise ConfigError(option, err.problem) from None
    bar = Progress()
    task = bar.add_task("training", total=cfg.epochs * cfg.steps_per_epoch)

    def progress(step: int, total: int, parts: dict[str, float]) -> None:
        bar.start()  # at the first step, so that a refused input never shows a bar at 0% (no-op after)
        bar.update(task, completed=step, description=f"loss {parts['loss']:.3f}")

    try:
        report = train_localiser(data, val, out, cfg, resume=resume, init=init, log=bar.console.print,
                                 progress=progress, overwrite=overwrite)
    finally:
        bar.stop()
    typer.echo(f"validation L-AP@10 {report['before_ap10']:.1f} before, {report['best_ap10']:.1f} after "
               f"(L-mAP {report['before_lmap']:.1f} -> {report['best_lmap']:.1f}); best checkpoint: {report['best']}")


def train_classifier_command(
    data: TrainingData,
    out: Annotated[Path, typer.Option(help="Weights file to write (crowdtrack track --weights DIR reads DIR/cls.pt).")],
    val: HeldOut = None,
    epochs: Annotated[int, typer.Option(min=1, help="Epochs.")] = 10,
    every: Annotated[int, typer.Option(min=1, help="Use every N-th frame.")] = 5,
    batch: Annotated[int, typer.Option(min=1, help="Crops per optimiser step.")] = 128,
    lr: Annotated[float, typer.Option(help="Adam's learning rate (the paper's 5e-4).")] = 5e-4,
    seed: Seed = 0,
    hard_negatives: Annotated[bool, typer.Option(help="Also train against the clutter listed in "
                                                      "<seq>/gt/clutter.txt (crowdtrack sim writes it); "
                                                      "--no-hard-negatives: the paper's random background "
                                                      "only.")] = True,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the validation accuracy here.")] = None,
    init: Annotated[str | None, typer.Option(help="Fine-tune from these weights: 'shipped' (the classifier "
                                                  "crowdtrack ships) or a classifier file, ours or the authors' "
                                                  "(default: train from random weights).")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace an --out file that is not a classifier "
                                                                "crowdtrack wrote (an earlier one is replaced "
                                                                "anyway).")] = False,
) -> None:
    """Train the crop classifier that validates trajectories (people against spread-out background), from
    random weights or, with --init, from the shipped ones (fine-tuning to your footage)."""
    from crowdtrack.cli.evaluate import check_json
    from crowdtrack.jobs.train import check_apart, train_crop_classifier

    if val is not None:
        check_apart(data, val)
    check_json(json_out, {"--data": data, "--val": val, "--out": out})
    cfg = _classifier_config(epochs=epochs, every=every, batch=batch, lr=lr, seed=seed,
                             hard_negatives=hard_negatives)
    report = train_crop_classifier(data, val, out, cfg, log=typer.echo, init=init, overwrite=overwrite)
    typer.echo(f"validation accuracy: background {report['background']:.3f}, person {report['person']:.3f}, "
               f"total {report['total']:.3f} ({report['crops']} crops); weights: {out}")
    if json_out is not None:
        write_json(json_out, report)


def _classifier_config(**options: float | bool) -> ClassifierTrainConfig:
    """The classifier's training configuration from the command's options. Its range checks name its
    fields (``batch``); the user typed options (``--batch``), so an error names those."""
    from crowdtrack.track.classify_train import ClassifierTrainConfig

    try:
        return ClassifierTrainConfig(**options)
    except ConfigError as err:
        if err.field not in options:  # a field the command does not set: its default is at fault, not the user
            raise
        raise ConfigError(f"--{err.field.replace('_', '-')}", err.problem) from None
