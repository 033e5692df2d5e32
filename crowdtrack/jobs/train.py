"""``crowdtrack train localiser`` and ``crowdtrack train classifier``: training data on disk in,
weights on disk out.

The training itself is :func:`crowdtrack.localise.train.train` and
:func:`crowdtrack.track.classify_train.train_classifier`, which see frames and points only; these
jobs read the folders (``crowdtrack.io.training_data``), check the outputs before any work, and
write the checkpoints whole (a temporary file, then a rename) as training goes.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from crowdtrack.errors import InputError
from crowdtrack.io.outputs import (
    check_not_an_input,
    check_output_file,
    check_owned_outputs,
    make_output_folder,
    remove_owned,
)
from crowdtrack.io.training_data import read_labelled_frames
from crowdtrack.io.weights import check_dot_lite, read_dot_lite, read_weights, save_classifier, save_weights
from crowdtrack.localise.train import LabelledFrames, TrainConfig, train
from crowdtrack.track.classify_train import ClassifierTrainConfig, train_classifier


def training_split(data: Path, val: Path | None, log: Callable[[str], None]) -> tuple[LabelledFrames, LabelledFrames]:
    """The training and validation frames: ``val``'s; or, without it, the last sequence of ``data``
    held out; or, when ``data`` is one sequence (a few annotated frames), its last fifth."""
    if val is not None:
        return read_labelled_frames(data), read_labelled_frames(val)
    whole = read_labelled_frames(data)
    sequences = sorted({name.split("/")[0] for name in whole.names})
    if len(sequences) == 1:
        held = max(1, len(whole) // 5)
        if len(whole) < 2:
            raise InputError(data, "one frame cannot be split into training and validation; give --val")
        log(f"validating on the last {held} of the {len(whole)} frames of {sequences[0]}")
        return _frames(whole, range(len(whole) - held)), _frames(whole, range(len(whole) - held, len(whole)))
    held_out = read_labelled_frames(data, only_last=True)
    log(f"validating on the held-out sequence {held_out.names[0].split('/')[0]}")
    return read_labelled_frames(data, skip_last=True), held_out


def check_apart(data: Path, val: Path) -> None:
    """Refuse a validation folder that is the training folder, lies inside it or holds it, or shares a
    sequence with it (by resolved path: a link to the same frames): a score on frames the network
    trained on says nothing of how it does on others.

    The training commands call it before any work; the jobs themselves take any ``val`` (a test
    may validate on the training frames on purpose, to see that training fits them)."""
    data_root, val_root = Path(data).resolve(), Path(val).resolve()
    if data_root == val_root or data_root in val_root.parents or val_root in data_root.parents:
        raise InputError(val, f"is {'' if data_root == val_root else 'inside or around '}the training folder "
                              f"--data ({data}); validate on other sequences (--val), or leave --val out to hold "
                              "out the last sequence of --data")
    shared = sorted(set(_sequences(data_root)) & set(_sequences(val_root)))
    if shared:
        raise InputError(val, f"shares the sequence {shared[0]} with --data ({data}); validate on other sequences")


def _sequences(root: Path) -> list[Path]:
    """The resolved sequence folders of a training folder (``<seq>/img1``, as :func:`read_labelled_frames`
    finds them)."""
    return [p.parent.resolve() for p in root.glob("*/img1") if p.is_dir()] if root.is_dir() else []


def _frames(frames: LabelledFrames, keep: range) -> LabelledFrames:
    """The frames ``keep`` of ``frames``."""
    index = list(keep)
    return LabelledFrames([frames.names[i] for i in index], [frames.points[i] for i in index],
                          lambda i: frames.read(index[i]),
                          [frames.altitude_m[i] for i in index] if frames.altitude_m else [],
                          [frames.clutter[i] for i in index] if frames.clutter else [])


#: What ``crowdtrack train localiser`` writes into its folder.
CHECKPOINTS = ("last.pt", "best.pt", "train.json")


def train_localiser(data: Path, val: Path | None, out: Path, config: TrainConfig = TrainConfig(), *,
                    resume: Path | None = None, init: str | Path | None = None, log: Callable[[str], None] = print,
                    progress: Callable[[int, int, dict[str, float]], None] | None = None,
                    overwrite: bool = False) -> dict[str, float | str]:
    """Train DOT-lite on ``data``; ``out/last.pt`` after every epoch, ``out/best.pt`` (best validation
    L-mAP) and ``out/train.json`` (the validation scores before and after). Returns that report.

    Args:
        init: fine-tune from these weights instead of training from random ones: ``"shipped"`` (the
            shipped DOT-lite), ``"fast"`` (the thinner shipped one) or a DOT-lite checkpoint
            (``best.pt``, of any widths).

    A folder that holds an earlier training's checkpoints is refused unless ``overwrite`` (they are
    removed first) or ``resume`` continues from one of them.

    Raises:
        InputError: bad training folders, an output that cannot be written or holds an earlier
            training, a ``resume`` file that is not one of our ``last.pt`` checkpoints, or an ``init``
            that is not a DOT-lite checkpoint.
    """
    from crowdtrack.io.outputs import write_json
    from crowdtrack.io.weights import SHIPPED_LOCALISER, named_localiser

    out = Path(out)
    check_owned_outputs(out, "--out", CHECKPOINTS, overwrite=overwrite or resume is not None, beside=CHECKPOINTS)
    state = _resume_state(resume) if resume is not None else None
    start = None
    if init is not None and state is None:
        path = named_localiser(init) or SHIPPED_LOCALISER  # "shipped", "fast" or a file
        start = read_dot_lite(path)  # refuses anything but a DOT-lite checkpoint whose weights fit its layout
    train_frames, val_frames = training_split(data, val, log)
    check_has_people(train_frames, data, "training", "training on frames without people teaches nothing")
    check_has_people(val_frames, val if val is not None else data, "validation",
                     "the localisation AP that picks the best checkpoint cannot be scored without people")
    make_output_folder(out)
    if overwrite and resume is None:
        remove_owned(out, CHECKPOINTS)

    def save(kind: str, checkpoint: dict) -> None:
        save_weights(checkpoint, out / f"{kind}.pt")

    report = train(train_frames, val_frames, config, save=save, resume=state, init=start, log=log, progress=progress)
    doc: dict[str, float | str] = {**report, "best": str(out / "best.pt"),
                                   "init": str(init) if init is not None else "random"}
    write_json(out / "train.json", doc)
    return doc


def _resume_state(path: Path) -> dict:
    state = read_weights(path, "checkpoint")
    needed = ("model", "optimizer", "scheduler", "epoch", "best")
    if not isinstance(state, dict) or state.get("architecture") != "dot-lite" or any(k not in state for k in needed):
        raise InputError(path, "not a last.pt of crowdtrack train localiser (it has no optimiser state to "
                               "resume from)")
    check_dot_lite(state, path)
    return state


def check_has_people(frames: LabelledFrames, folder: Path, role: str, why: str) -> None:
    """Refuse training or validation frames with no person in any of them (every gt.txt empty, or
    all its rows of confidence 0), before training starts rather than when scoring fails after it."""
    if not any(len(points) for points in frames.points):
        raise InputError(folder, f"the {role} frames ({len(frames)}) hold no people (no gt.txt rows of confidence "
                                 f"> 0): {why}")


def train_crop_classifier(data: Path, val: Path | None, out: Path,
                          config: ClassifierTrainConfig = ClassifierTrainConfig(), *,
                          log: Callable[[str], None] = print, init: str | Path | None = None,
                          overwrite: bool = False) -> dict[str, float]:
    """Train the crop classifier on ``data``, write its weights to ``out`` and return the validation
    accuracy (with ``init``, also before training).

    Args:
        init: fine-tune these weights instead of training from random ones: ``"shipped"`` (the
            classifier shipped with crowdtrack) or a classifier file (ours, or the authors' BGR ones).

    Raises:
        InputError: bad training folders (or training or validation frames without people), an ``out``
            that cannot be written, lies inside ``data`` or ``val``, or is a file other than a crowdtrack
            classifier without ``overwrite`` (all checked first), or an ``init`` that is not a crop classifier.
    """
    from crowdtrack.io.weights import load_classifier

    out = Path(out)
    check_output_file(out, "--out")
    check_not_an_input(out, "--out", {"--data": data, "--val": val})
    if out.is_file() and not overwrite and not _is_our_classifier(out):
        raise InputError(out, "exists and is not a crop classifier crowdtrack wrote; name a new file, or give "
                              "--overwrite to replace it (--out)")
    start = load_classifier(None if str(init) == "shipped" else Path(init)) if init is not None else None
    train_frames, val_frames = training_split(data, val, lambda _: None)
    check_has_people(train_frames, data, "training", "a classifier trained without people teaches nothing")
    check_has_people(val_frames, val if val is not None else data, "validation",
                     "the accuracy on people cannot be scored without people")
    classifier, report = train_classifier(train_frames, val_frames, config, source=str(out), log=log, init=start)
    make_output_folder(out.parent)
    save_classifier(classifier, out)
    return report


def _is_our_classifier(path: Path) -> bool:
    """Whether ``path`` holds a crop classifier checkpoint of crowdtrack's (an earlier training's, which a new
    one may replace without asking)."""
    from crowdtrack.track.classify import classifier_from_state

    try:
        blob = read_weights(path, "classifier weights")
        classifier_from_state(blob, str(path))
    except InputError:
        return False
    return isinstance(blob, dict) and "state_dict" in blob and "channels" in blob
