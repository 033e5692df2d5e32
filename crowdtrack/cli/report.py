"""Rendering of evaluation results: the paper's table on the terminal, and the JSON document."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from crowdtrack.metrics.evaluate import EvalConfig, Results

#: Columns of the paper's Tables 2 and 3, then our additions.
PAPER_COLUMNS = ("HOTA", "T-mAP", "T-AP@10", "IDSW", "Tr-MAE", "Tr-nMAE")
EXTRA_COLUMNS = ("MOTA", "IDF1", "PointHOTA")


def _fmt(summary: dict[str, float | int], key: str) -> str:
    if key in ("Tr-MAE", "Tr-nMAE"):
        return f"{summary[key]:.2f} ± {summary[key + '-std']:.2f}"
    value = summary[key]
    if isinstance(value, int):
        return str(value)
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
    if per_sequence:
        seq_table = Table(title="per sequence")
        for col in ("sequence", "HOTA(0)", "IDSW", "GT_IDs", "IDs", "MOTA", "IDF1", "PointHOTA"):
            seq_table.add_column(col, justify="right")
        for s in result.sequences:
            seq_table.add_row(s.name, f"{s.hota.hota0:.4f}", str(s.clear.IDSW), str(s.gt_ids), str(s.ids),
                              f"{s.clear.MOTA:.4f}", f"{s.identity.IDF1:.4f}", f"{s.point_hota.HOTA.mean():.4f}")
        console.print(seq_table)


def eval_json(result: Results, config: EvalConfig) -> dict[str, Any]:
    """The ``--json`` document: the combined numbers, per-sequence numbers and HOTA curves."""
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
            "curves": {k: getattr(s.hota, k).tolist() for k in ("HOTA", "DetA", "AssA", "LocA")},
        }
    if config.tap_grid:
        ap = result.track_ap
        doc["T-AP-grid"] = {f"{d:g}px": dict(zip([f"{o:.2f}" for o in ap.ratios], row.tolist(), strict=True))
                            for d, row in zip(ap.distances, ap.ap, strict=True)}
    return doc
