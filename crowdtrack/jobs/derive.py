"""``crowdtrack perturb`` and ``crowdtrack detsim``: files derived from real ground truth by a seeded
model (tracker-like predictions; a simulated detector's detections), one per sequence."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from crowdtrack.errors import check_range, check_seed
from crowdtrack.io.mot import write_mot
from crowdtrack.io.outputs import check_not_an_input, check_output_folder, check_targets
from crowdtrack.io.sequences import list_gt_sequences, read_gt_sequence
from crowdtrack.sim.perturb import PerturbConfig, perturb_tracks
from crowdtrack.types import MotTable

#: The largest ``--jitter-px`` (Gaussian sigma): a thousand pixels is half the width of a Full HD frame, noise
#: no tracker makes, and keeps every jittered point (six sigmas out at most) far inside the million pixels
#: that readers accept as a coordinate, so that the predictions written can be read back and scored.
MAX_JITTER_PX = 1000.0


def perturb_folder(gt_dir: str | Path, out_dir: str | Path, *, seed: int, config: PerturbConfig = PerturbConfig(),
                   seqmap: str | Path | None = None, overwrite: bool = False) -> list[Path]:
    """Write one perturbed prediction file per ground-truth sequence (``crowdtrack perturb``)."""
    check_range(config.jitter_px, "--jitter-px", 0, MAX_JITTER_PX)
    check_range(config.swap_radius_px, "swap_radius_px", 0, MAX_JITTER_PX)
    return _derive_folder(gt_dir, out_dir, seed, seqmap, lambda table, n, rng: perturb_tracks(table, n, config, rng),
                          overwrite)


def detsim_folder(gt_dir: str | Path, out_dir: str | Path, *, preset: str, seed: int,
                  seqmap: str | Path | None = None, overwrite: bool = False) -> list[Path]:
    """Write one simulated detection file per ground-truth sequence (``crowdtrack detsim``), in the
    MOTChallenge detection layout (id -1)."""
    from crowdtrack.sim.detections import noise_preset, simulate_detections

    noise = noise_preset(preset)
    return _derive_folder(gt_dir, out_dir, seed, seqmap,
                          lambda table, n, rng: as_detections(simulate_detections(table, n, noise, rng)), overwrite)


def as_detections(table: MotTable) -> MotTable:
    """The rows with id -1, as MOTChallenge's detection files (``det.txt``) carry them."""
    return MotTable(table.frame, np.full(len(table), -1, np.int64), table.box, table.conf)


def _derive_folder(gt_dir: str | Path, out_dir: str | Path, seed: int, seqmap: str | Path | None,
                   derive: Callable[[MotTable, int, np.random.Generator], MotTable], overwrite: bool) -> list[Path]:
    """``out_dir/<seq>.txt`` for every ground-truth sequence, from one seeded generator in sequence order.

    Every sequence is read (and so checked) before the first file is written, and every file is
    derived before any is written: a bad sequence or setting leaves nothing behind. ``out_dir`` may
    collect other files, but one that already holds a ``<seq>.txt`` this run would write is refused
    unless ``overwrite``, and one inside the ground truth always (it would mix files into it).
    """
    out_dir = Path(out_dir)
    check_seed(seed)
    check_output_folder(out_dir, "--out")
    check_not_an_input(out_dir, "--out", {"--gt": gt_dir})
    names = list_gt_sequences(gt_dir, seqmap)
    check_targets(out_dir, [f"{name}.txt" for name in names], "--out", overwrite=overwrite)
    sequences = [read_gt_sequence(gt_dir, name) for name in names]
    rng = np.random.default_rng(seed)
    derived = [(out_dir / f"{seq.info.name}.txt", derive(seq.table, seq.info.length, rng)) for seq in sequences]
    for path, table in derived:
        write_mot(path, table)
    return [path for path, _ in derived]
