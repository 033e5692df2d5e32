"""Rendering of evaluation results: the paper's table on the terminal, the count tables, and the JSON document."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from crowdtrack.metrics.counting import CountBreakdown
from crowdtrack.metrics.evaluate import EvalConfig, Results

#: Columns of the paper's Tables 2 and 3, then our additions.
PAPER_COLUMNS = ("HOTA", "T-mAP", "T-AP@10", "IDSW", "Tr-MAE", "Tr-nMAE")
EXTRA_COLUMNS = ("MOTA", "IDF1", "PointHOTA")
#: The count table under the paper's: per-frame count error pooled over all frames, and the unique count's bias.
COUNT_COLUMNS = ("Count-MAE", "Count-nMAE", "Count-bias", "Tr-bias", "Tr-nbias")
#: Columns of ``--explain``: the breakdown's fields, named as printed.
EXPLAIN_COLUMNS = (("GT_IDs", "gt_ids"), ("IDs", "ids"), ("IDs-GT", "error"), ("counted", "counted"),
                   ("fragments", "fragments"), ("duplicates", "duplicates"), ("false", "false_tracks"),
                   ("merged", "merged"), ("brief", "brief"), ("missed", "missed"))


def _fmt(summary: dict[str, float | int], key: str) -> str:
    if key in ("Tr-MAE", "Tr-nMAE"):
        return f"{summary[key]:.2f} ± {summary[key + '-std']:.2f}"
    value = summary[key]
    if isinstance(value, int):
        return str(value)
    if key in ("Count-MAE", "Count-bias", "Tr-bias"):  # people
        return f"{value:+.2f}" if key != "Count-MAE" else f"{value:.2f}"
    if key == "Tr-nbias":
        return f"{value:+.4f}"
    return f"{value:.2f}" if key.startswith("T-") else f"{value:.4f}"


def render_eval(result: Results, *, per_sequence: bool = False, console: Console | None = None) -> None:
    """Print the combined row (and optionally one row per sequence)."""
    console = console or Console(width=max(Console().width, 120))
    summary = result.summary()
    table = Table(title=f"crowdtrack eval: {len(result.sequences)} sequences, paper protocol")
    for col in PAPER_COLUMNS + EXTRA_COLUMNS:
        table.add_column(col, justify="right")
    table.add_row(*(_fmt(summary, c) for c in PAPER_COLUMNS + EXTRA_COLUMNS))
    console.print(table)
    counts = Table(title=f"count errors: per frame over {summary['Count-frames']} frames; Tr-: unique count")
    for col in COUNT_COLUMNS:
        counts.add_column(col, justify="right")
    counts.add_row(*(_fmt(summary, c) for c in COUNT_COLUMNS))
    console.print(counts)
    if per_sequence:
        seq_table = Table(title="per sequence")
        for col in ("sequence", "HOTA(0)", "IDSW", "GT_IDs", "IDs", "MOTA", "IDF1", "PointHOTA"):
            seq_table.add_column(col, justify="right")
        for s in result.sequences:
            seq_table.add_row(s.name, f"{s.hota.hota0:.4f}", str(s.clear.IDSW), str(s.gt_ids), str(s.ids),
                              f"{s.clear.MOTA:.4f}", f"{s.identity.IDF1:.4f}", f"{s.point_hota.HOTA.mean():.4f}")
        console.print(seq_table)
        seq_counts = Table(title="counts per sequence")
        for col in ("sequence", "frames", "Count-MAE", "Count-nMAE", "Count-bias", "IDs-GT_IDs"):
            seq_counts.add_column(col, justify="right")
        for s in result.sequences:
            c = s.counts
            seq_counts.add_row(s.name, str(c.num_frames), f"{c.mae:.2f}", f"{c.nmae:.4f}", f"{c.bias:+.2f}",
                               f"{s.signed_count_error:+d}")
        console.print(seq_counts)


def render_explain(result: Results, config: EvalConfig, console: Console | None = None) -> None:
    """Print the unique count's breakdown into causes, per sequence and pooled (``--explain``)."""
    console = console or Console(width=max(Console().width, 120))
    table = Table(title="why the unique count is off (crowdtrack.metrics.counting)",
                  caption=f"IDs = counted + fragments + duplicates + false;  GT_IDs = counted + merged + brief + "
                          f"missed.  CLEAR matching at IoU threshold {config.clear_threshold:g}; shared within "
                          f"{config.duplicate_radius_px:g} px; brief: < {config.brief_frames} frames.")
    table.add_column("sequence")
    for col, _ in EXPLAIN_COLUMNS:
        table.add_column(col, justify="right")

    def cells(b: CountBreakdown) -> list[str]:
        values = b.as_dict()
        return [f"{values[f]:+d}" if f == "error" else str(values[f]) for _, f in EXPLAIN_COLUMNS]

    for s in result.sequences:
        table.add_row(s.name, *cells(s.breakdown))
    table.add_section()
    table.add_row("all", *cells(result.breakdown()))
    console.print(table)


def eval_json(result: Results, config: EvalConfig, explain: bool = False) -> dict[str, Any]:
    """The ``--json`` document: the combined numbers, per-sequence numbers and HOTA curves.

    With ``explain``, also the unique count's breakdown into causes (``"explain"``: the settings
    it used, each sequence's and the pooled breakdown).
    """
    doc: dict[str, Any] = {"protocol": "paper", "combined": result.summary(), "sequences": {}}
    for s in result.sequences:
        doc["sequences"][s.name] = {
            "HOTA": s.hota.hota0,
            "IDSW": s.clear.IDSW,
            "GT_IDs": s.gt_ids,
            "IDs": s.ids,
            "MOTA": s.clear.MOTA,
            "IDF1": s.identity.IDF1,
            "PointHOTA": float(s.point_hota.HOTA.mean()),
            "Tr-error": s.signed_count_error,
            "Count-MAE": s.counts.mae,
            "Count-nMAE": s.counts.nmae,
            "Count-bias": s.counts.bias,
            "frames": s.counts.num_frames,
            "curves": {k: getattr(s.hota, k).tolist() for k in ("HOTA", "DetA", "AssA", "LocA")},
        }
    if explain:
        doc["explain"] = {
            "settings": {"clear_threshold": config.clear_threshold, "duplicate_radius_px": config.duplicate_radius_px,
                         "brief_frames": config.brief_frames},
            "sequences": {s.name: s.breakdown.as_dict() for s in result.sequences},
            "pooled": result.breakdown().as_dict(),
        }
    if config.tap_grid:
        ap = result.track_ap
        doc["T-AP-grid"] = {f"{d:g}px": dict(zip([f"{o:.2f}" for o in ap.ratios], row.tolist(), strict=True))
                            for d, row in zip(ap.distances, ap.ap, strict=True)}
    return doc
