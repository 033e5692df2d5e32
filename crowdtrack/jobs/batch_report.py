"""The table at the end of ``crowdtrack batch``: ``DIR/batch.json`` and ``DIR/batch.md``.

Per source: its status, frames, people counted, the time its task took, frames per second and
its error; with ground truth, the paper's metrics (HOTA, MOTA, IDF1, Tr-MAE, ...); and the
metrics pooled over every scored source as ``crowdtrack eval`` pools them.
"""

from __future__ import annotations

from pathlib import Path

from crowdtrack.io.outputs import write_json, write_whole

#: The metric columns of ``batch.md`` (``batch.json`` holds them all).
SHOWN = ("HOTA", "MOTA", "IDF1", "IDSW", "Tr-MAE", "Count-MAE")


def write_report(out: Path, manifest: Path, records: tuple[dict, ...], pooled: dict | None, facts: dict) -> None:
    """Write ``batch.json`` (everything) and ``batch.md`` (the table), ``batch.json`` last: its
    ``finished: true`` says the batch ended."""
    done = sum(r.get("status") == "done" for r in records)
    doc = {"finished": True, "manifest": str(manifest), "done": done, "failed": len(records) - done,
           **facts, "sources": list(records), "metrics": pooled}
    write_whole(out / "batch.md", markdown(doc))
    write_json(out / "batch.json", doc)


def markdown(doc: dict) -> str:
    """``batch.md``: a line of totals, then one row per source (and the pooled metrics).

    >>> print(markdown({"done": 1, "failed": 0, "workers": 2, "wall_s": 3.0, "metrics": None,
    ...                 "sources": [{"name": "a", "status": "done", "frames": 10, "unique_count": 4,
    ...                              "task_s": 2.0, "fps": 5.0, "ran": True}]}))
    # crowdtrack batch
    <BLANKLINE>
    1 done, 0 failed, on 2 workers in 3.0 s.
    <BLANKLINE>
    | source | status | frames | people | time s | fps | error |
    |---|---|---|---|---|---|---|
    | a | done | 10 | 4 | 2.0 | 5.0 |  |
    <BLANKLINE>
    """
    metrics = doc.get("metrics") is not None
    head = ["source", "status", "frames", "people", "time s", "fps", *(SHOWN if metrics else ()), "error"]
    lines = ["# crowdtrack batch", "",
             f"{doc['done']} done, {doc['failed']} failed, on {doc['workers']} workers in {doc['wall_s']:.1f} s.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in doc["sources"]:
        status = r.get("status", "?") if r.get("ran", True) else f"{r.get('status', '?')} (earlier run)"
        cells = [r["name"], status, _cell(r.get("frames")), _cell(r.get("unique_count")), _cell(r.get("task_s")),
                 _cell(r.get("fps"))]
        if metrics:
            cells += [_cell((r.get("metrics") or {}).get(k)) for k in SHOWN]
        cells.append(_escape(r.get("error") or r.get("metrics_error") or ""))
        lines.append("| " + " | ".join(cells) + " |")
    if metrics:
        lines += ["", "Pooled over the sources with ground truth:", "",
                  "| " + " | ".join(SHOWN) + " |", "|" + "---|" * len(SHOWN),
                  "| " + " | ".join(_cell(doc["metrics"].get(k)) for k in SHOWN) + " |"]
    return "\n".join(lines) + "\n"


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1 else f"{value:.1f}"
    return str(value)


def _escape(text: str) -> str:
    return text.replace("|", "\\|")


__all__ = ["markdown", "write_report"]
