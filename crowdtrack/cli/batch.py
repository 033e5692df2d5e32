"""``crowdtrack batch``: many videos tracked in parallel on a Ray cluster (a local one by default)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from crowdtrack.cli._common import Settings


def batch_command(
    manifest: Annotated[Path, typer.Argument(help="A folder of videos (telemetry beside each as <stem>.csv or "
                                                  "<stem>.srt), of crowdtrack sim clips or of MOT sequences "
                                                  "(<name>/img1/); or a CSV or YAML file listing sources and "
                                                  "their options.")],
    out: Annotated[Path, typer.Option(help="Output folder: <source>/ for each source, as crowdtrack track writes "
                                           "it, and batch.json, batch.md.")],
    address: Annotated[str | None, typer.Option(help="A running Ray cluster: auto, HOST:PORT or ray://HOST:PORT "
                                                     "(default: start a local one on this machine).")] = None,
    workers: Annotated[int | None, typer.Option(min=1, max=4096, help="Worker processes, each holding the "
                                                                      "networks (default: one per core, or per "
                                                                      "CPU of the cluster).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the batch in --out: complete sources are "
                                                          "kept, the others tracked again.")] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace the earlier batch in --out.")] = False,
    tracker: Annotated[str, typer.Option(help="Tracker preset of every source a manifest row does not set: "
                                              "crowdtrack, paper, paper-alt, reference.")] = "crowdtrack",
    settings: Settings = None,
    lag: Annotated[float | None, typer.Option(help="--lag of crowdtrack track for every source (default: the "
                                                   "preset's).")] = None,
    no_report: Annotated[bool, typer.Option("--no-report", help="Map files but no report.html.")] = False,
    preset: Annotated[str | None, typer.Option(help="dronecrowd or upcount: the altitude to assume for the sources "
                                                    "without telemetry (100 m, 60 m).")] = None,
    altitude: Annotated[float | None, typer.Option(help="Altitude of every frame, m, for the sources without "
                                                        "telemetry.")] = None,
) -> None:
    """Track every source of MANIFEST as crowdtrack track would, one Ray task per source, the networks
    loaded once per worker; a source that fails is recorded and the batch goes on. Exit code 1 when
    any source failed."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from crowdtrack.io.batch_manifest import SourceOptions
    from crowdtrack.jobs.batch import BatchProgress, Cluster, plan_batch, run_batch

    defaults = SourceOptions(tracker=tracker, overrides=tuple(settings or ()), lag_s=lag, report=not no_report,
                             altitude_m=altitude, dataset=preset)
    cluster = Cluster(address=address, workers=workers)
    plan = plan_batch(manifest, out, defaults=defaults, resume=resume, overwrite=overwrite)
    if plan.complete:
        typer.echo(f"{len(plan.complete)} of {len(plan.sources)} sources are complete; tracking the other "
                   f"{len(plan.todo)}")
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task("starting Ray", total=len(plan.sources))

        def progress(p: BatchProgress) -> None:
            bar.update(task, completed=p.done + p.failed, description=f"{p.done} done, {p.failed} failed, "
                                                                       f"{len(p.running)} running, {p.fps:.1f} fps")

        result = run_batch(plan, cluster, progress)
    failed = result.failed
    for r in failed:
        typer.echo(f"crowdtrack: failed: {r['name']}: {r.get('error')}", err=True)
    done = len(result.records) - len(failed)
    typer.echo(f"{done} of {len(result.records)} sources done, {len(failed)} failed, in "
               f"{result.facts['wall_s']:.1f} s on {result.facts['workers']} workers; wrote {out / 'batch.json'} "
               f"and {out / 'batch.md'}")
    if failed:
        raise typer.Exit(code=1)
