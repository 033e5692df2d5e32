"""Speed of ``read_mot`` on a large MOT file and on the shared ground truth.

Usage::

    python benchmarks/mot_read_speed.py [--rows 1900000] [--repeat 5] [--gt ../shared/data/gt]
                                        [--baseline GIT_REV]

Writes a seeded MOT file of about 1.9 million rows (2,000 tracks over 10,000 frames, boxes at full
float precision as ``write_mot`` writes them: the size of the scene of ``benchmarks/geo_files.py``)
in a temporary folder, then times ``read_mot`` on it and on every ``gt.txt`` under ``--gt`` (the 24
DroneCrowd and 21 UP-COUNT-TRACK sequences). With ``--baseline`` the ``crowdtrack/io/mot.py`` of
that git revision is loaded from git and timed in the same run, on the same files, and its tables
are checked to be identical to today's. Best of ``--repeat`` runs, wall and CPU time (CPU time is
the steadier figure on a shared machine; pyarrow may use a second core on the large file).
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from crowdtrack.io.mot import read_mot, write_mot
from crowdtrack.types import MotTable

ROOT = Path(__file__).resolve().parents[1]


def write_big_file(path: Path, rows: int, seed: int = 0) -> int:
    """A MOT file of about ``rows`` rows: random walks of 2,000 people over 10,000 frames."""
    rng = np.random.default_rng(seed)
    tracks = 2000
    per_track = rows // tracks
    start = rng.integers(1, 10_001 - per_track, tracks)
    frame = (start[:, None] + np.arange(per_track)).ravel()
    ids = np.repeat(np.arange(1, tracks + 1), per_track)
    xy = rng.uniform(0, [1920, 1080], (tracks, 1, 2)) + np.cumsum(rng.normal(0, 1, (tracks, per_track, 2)), axis=1)
    write_mot(path, MotTable.from_points(frame, ids, xy.reshape(-1, 2), rng.uniform(0.3, 1.0, len(frame))))
    return len(frame)


def load_baseline(rev: str, folder: Path) -> Callable[..., MotTable]:
    """``read_mot`` as it was at git revision ``rev`` (it imports today's ``crowdtrack.types``)."""
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:crowdtrack/io/mot.py"], check=True,
                            capture_output=True, text=True).stdout
    (folder / "mot_baseline.py").write_text(source)
    spec = importlib.util.spec_from_file_location("mot_baseline", folder / "mot_baseline.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.read_mot


def _cpu() -> float:
    u = resource.getrusage(resource.RUSAGE_SELF)
    return u.ru_utime + u.ru_stime


def best_of(repeat: int, run: Callable[[], object]) -> tuple[float, float, object]:
    """Best wall and best CPU seconds of ``repeat`` runs, and the last result."""
    walls, cpus, result = [], [], None
    for _ in range(repeat):
        w, c = time.perf_counter(), _cpu()
        result = run()
        walls.append(time.perf_counter() - w)
        cpus.append(_cpu() - c)
    return min(walls), min(cpus), result


def _same(a: list[MotTable], b: list[MotTable]) -> bool:
    return all(np.array_equal(x.frame, y.frame) and np.array_equal(x.id, y.id) and np.array_equal(x.conf, y.conf)
               and np.array_equal(x.box.view(np.int64), y.box.view(np.int64)) for x, y in zip(a, b, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=1_900_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--gt", type=Path, default=ROOT / ".." / "shared" / "data" / "gt")
    parser.add_argument("--baseline", default=None, help="git revision whose read_mot to time as well")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ct-motread-") as tmp:
        run(args, Path(tmp))


def run(args: argparse.Namespace, folder: Path) -> None:
    """The timings, with the large file (and the baseline's module) in ``folder``."""
    big = folder / "tracks.txt"
    rows = write_big_file(big, args.rows)
    gt_files = sorted(Path(p) for p in glob.glob(str(args.gt / "*" / "*" / "gt" / "gt.txt")))
    readers = {"read_mot": read_mot}
    if args.baseline:
        readers[f"read_mot at {args.baseline}"] = load_baseline(args.baseline, folder)
    for name, reader in readers.items():  # the first call imports pyarrow: timed on its own
        wall, cpu, _ = best_of(1, lambda reader=reader: reader(gt_files[0] if gt_files else big))
        print(f"{name:28s} first call:    {wall:6.2f} s wall, {cpu:6.2f} s CPU (imports included)")
    gt_rows = sum(len(read_mot(p)) for p in gt_files)
    print(f"large file: {rows:,} rows, {big.stat().st_size / 1e6:.0f} MB; ground truth: {len(gt_files)} files, "
          f"{gt_rows:,} rows, {sum(p.stat().st_size for p in gt_files) / 1e6:.0f} MB")
    results: dict[str, list[MotTable]] = {}
    for name, reader in readers.items():
        wall, cpu, table = best_of(args.repeat, lambda reader=reader: reader(big))
        print(f"{name:28s} large file:    {wall:6.2f} s wall, {cpu:6.2f} s CPU")
        if gt_files:
            g_wall, g_cpu, tables = best_of(args.repeat, lambda reader=reader: [reader(p) for p in gt_files])
            print(f"{name:28s} ground truth:  {g_wall:6.2f} s wall, {g_cpu:6.2f} s CPU")
        else:
            tables = []
        results[name] = [table, *tables]  # type: ignore[list-item]
    if args.baseline:
        first, *others = results.values()
        print("tables identical to the baseline's:", all(_same(first, o) for o in others))


if __name__ == "__main__":
    sys.exit(main())
