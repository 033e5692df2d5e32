"""``crowdtrack eval`` and ``crowdtrack eval-loc``: the paper's tracking and localisation metrics."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from crowdtrack.cli._common import write_json
from crowdtrack.errors import ConfigError

GroundTruth = Annotated[Path, typer.Option(help="Ground-truth folder: <seq>/gt/gt.txt and <seq>/seqinfo.ini.")]
JsonOut = Annotated[Path | None, typer.Option("--json", help="Write all results as JSON here.")]
SeqMap = Annotated[Path | None, typer.Option(help="Sequence map (header 'name', one sequence per line).")]


def eval_command(
    gt: GroundTruth,
    pred: Annotated[Path, typer.Option(help="Prediction folder: one <seq>.txt per sequence.")],
    seqmap: SeqMap = None,
    json_out: JsonOut = None,
    allow_missing: Annotated[bool, typer.Option(help="Score a sequence with no prediction file as empty.")] = False,
    tap_grid: Annotated[bool, typer.Option(help="Also report T-AP over distances 1..25 px (JSON).")] = False,
    per_sequence: Annotated[bool, typer.Option(help="Print one row per sequence too.")] = False,
    jobs: Annotated[int, typer.Option(min=1, help="Worker processes (sequences are scored in parallel).")] = 1,
    explain: Annotated[bool, typer.Option(help="Also split each sequence's unique-count error into causes (false "
                                               "tracks, duplicates, fragments, people merged, brief or missed); "
                                               "in --json too.")] = False,
    brief_frames: Annotated[int | None, typer.Option(help="--explain: people never confirmed and in view fewer "
                                                          "annotated frames than this are 'brief' (default 25).")
                            ] = None,
    address: Annotated[str | None, typer.Option(help="Score each sequence as one task on Ray: local (a cluster "
                                                     "started here), auto, HOST:PORT or ray://HOST:PORT (pip install "
                                                     "'crowdtrack[batch]').")] = None,
) -> None:
    """Score tracker output with the paper's protocol (HOTA, T-mAP, T-AP@10, ID-SW, Tr-MAE, Tr-nMAE), and the
    count errors: people in view per frame (Count-MAE, Count-nMAE, Count-bias) and the unique count's bias."""
    from crowdtrack.cli.report import eval_json, render_eval, render_explain
    from crowdtrack.jobs.evaluate import evaluate
    from crowdtrack.metrics.evaluate import EvalConfig

    if brief_frames is not None and not explain:
        raise ConfigError("--brief-frames", "sets what --explain counts as brief: give --explain with it")
    config = EvalConfig(tap_grid=tap_grid, **({"brief_frames": brief_frames} if brief_frames is not None else {}))
    check_json(json_out, {"--gt": gt, "--pred": pred, "--seqmap": seqmap})
    from crowdtrack.jobs._ray import Cluster

    result = evaluate(gt, pred, seqmap=seqmap, allow_missing=allow_missing, config=config, jobs=jobs,
                      cluster=Cluster(address) if address is not None else None)
    render_eval(result, per_sequence=per_sequence)
    if explain:
        render_explain(result, config)
    if json_out is not None:
        write_json(json_out, eval_json(result, config, explain=explain))


def eval_loc_command(
    gt: GroundTruth,
    dets: Annotated[Path, typer.Option(help="Detection folder: one <seq>.txt of MOT rows per sequence.")],
    seqmap: SeqMap = None,
    json_out: JsonOut = None,
    allow_missing: Annotated[bool, typer.Option(help="Score a sequence with no detection file as empty.")] = False,
) -> None:
    """Score point detections with DroneCrowd's localisation protocol (L-mAP, L-AP@10/15/20)."""
    from crowdtrack.jobs.evaluate import evaluate_localisation

    check_json(json_out, {"--gt": gt, "--dets": dets, "--seqmap": seqmap})
    res = evaluate_localisation(gt, dets, seqmap=seqmap, allow_missing=allow_missing)
    summary = {"L-mAP": res.l_map, "L-AP@10": res.at(10.0), "L-AP@15": res.at(15.0), "L-AP@20": res.at(20.0),
               "GT_points": res.num_gt, "detections": res.num_detections}
    typer.echo("  ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in summary.items()))
    if json_out is not None:
        summary["AP"] = dict(zip([f"{d:g}" for d in res.distances], res.ap.tolist(), strict=True))
        write_json(json_out, summary)


def check_json(json_out: Path | None, inputs: dict[str, Path | None]) -> None:
    """Refuse a --json path that cannot be written, is one of the inputs (or inside one), or is a file
    other than an earlier JSON result: a slip of the shell must not replace a prediction file."""
    from crowdtrack.io.outputs import check_json_output, check_not_an_input

    check_not_an_input(json_out, "--json", inputs)
    check_json_output(json_out, "--json")
