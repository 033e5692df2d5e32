"""``crowdtrack sample``, ``sim``, ``perturb`` and ``detsim``: ground truth, synthetic clips and files
derived from them."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Annotated

import typer

from crowdtrack.cli._common import Seed

#: ``perturb`` and ``detsim``'s --overwrite: the folder collects one file per sequence.
Overwrite = Annotated[bool, typer.Option("--overwrite", help="Replace the <seq>.txt files an earlier run left in "
                                                             "--out (other files there are kept).")]

#: The built-in sample of real ground truth.
SAMPLE = "sample"


def sample_command(
    out: Annotated[Path, typer.Argument(help="Folder to copy the built-in sample ground truth into.")],
) -> None:
    """Copy the built-in sample of real ground truth (one DroneCrowd, one UP-COUNT-TRACK sequence)."""
    import shutil

    from crowdtrack.errors import InputError
    from crowdtrack.io.outputs import check_output_folder

    check_output_folder(out, "OUT")
    if out.is_dir() and any(out.iterdir()):
        raise InputError(out, "exists and is not empty")
    src = resources.files("crowdtrack") / "data" / SAMPLE
    with resources.as_file(src) as path:
        shutil.copytree(path, out, dirs_exist_ok=True)
    typer.echo(f"copied the sample ground truth to {out} (see {out / 'ATTRIBUTION.md'})")


def sim_command(
    out: Annotated[Path, typer.Option(help="Folder to write the sequence folder <name>/ into.")],
    preset: Annotated[str, typer.Option(help="dronecrowd-like, upcount-like, dense, tiny, demo, or a YAML file.")
                      ] = "tiny",
    frames: Annotated[int | None, typer.Option(help="Clip length (default: the preset's).")] = None,
    seed: Seed = 0,
    name: Annotated[str | None, typer.Option(help="Sequence name (default: the preset's).")] = None,
    images: Annotated[bool, typer.Option(help="Also write every frame as img1/000001.jpg (training data).")] = False,
) -> None:
    """Render a synthetic drone-crowd clip with exact ground truth, telemetry and camera model."""
    from rich.progress import Progress

    from crowdtrack.jobs.simulate import simulate

    with Progress(transient=True) as bar:
        task = bar.add_task("rendering", total=frames)
        folder = simulate(preset, out, seed=seed, frames=frames, name=name, images=images,
                          progress=lambda k: bar.advance(task, k))
    typer.echo(f"wrote {folder} (seed {seed})")


def perturb_command(
    gt: Annotated[Path, typer.Option(help="Ground-truth folder to derive predictions from.")],
    out: Annotated[Path, typer.Option(help="Folder for the <seq>.txt prediction files.")],
    seed: Seed = 0,
    jitter_px: Annotated[float, typer.Option(help="Position noise (Gaussian sigma, px).")] = 1.5,
    miss_rate: Annotated[float, typer.Option(help="Fraction of points dropped.")] = 0.05,
    fragment_rate: Annotated[float, typer.Option(help="Per-point chance of a track break.")] = 0.002,
    swap_rate: Annotated[float, typer.Option(help="Per-point chance of an id swap with a neighbour.")] = 0.001,
    false_track_ratio: Annotated[float, typer.Option(help="False tracks per ground-truth track.")] = 0.1,
    overwrite: Overwrite = False,
) -> None:
    """Derive tracker-like predictions from ground truth with a seeded error model."""
    from crowdtrack.jobs.derive import perturb_folder
    from crowdtrack.sim.perturb import PerturbConfig

    config = PerturbConfig(jitter_px=jitter_px, miss_rate=miss_rate, fragment_rate=fragment_rate,
                           swap_rate=swap_rate, false_track_ratio=false_track_ratio)
    written = perturb_folder(gt, out, seed=seed, config=config, overwrite=overwrite)
    typer.echo(f"wrote {len(written)} prediction files to {out}")


def detsim_command(
    gt: Annotated[Path, typer.Option(help="Ground-truth folder to derive detections from.")],
    out: Annotated[Path, typer.Option(help="Folder for the <seq>.txt detection files.")],
    preset: Annotated[str, typer.Option(help="Noise model: dronecrowd or upcount (-image-fp: the earlier model, "
                                             "false positives fixed in the image; -crowding, -peaky: the crowding "
                                             "and density-map detector models).")] = "dronecrowd",
    seed: Seed = 0,
    overwrite: Overwrite = False,
) -> None:
    """Simulate an imperfect point detector on real trajectories (the detection-noise model)."""
    from crowdtrack.jobs.derive import detsim_folder

    written = detsim_folder(gt, out, preset=preset, seed=seed, overwrite=overwrite)
    typer.echo(f"wrote {len(written)} detection files to {out}")
