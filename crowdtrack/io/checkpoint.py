"""A run's checkpoint on disk: the state an interrupted ``crowdtrack track`` continues from.

One ``.npz`` file (numpy's zip of ``.npy`` arrays) holds the arrays of the state
(:mod:`crowdtrack.track.snapshot`) and, as one more array of UTF-8 bytes, a JSON manifest of the
plain values. It is written to a temporary file and renamed into place, so a run killed while
writing it keeps the previous one; and it is read with ``allow_pickle=False``, so a crafted file
can hold numbers and text only, never objects that run code as they load.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from crowdtrack.errors import InputError

#: The array that holds the manifest.
MANIFEST = "__manifest__"


def write_checkpoint(path: str | Path, manifest: dict[str, Any], arrays: dict[str, np.ndarray]) -> int:
    """Write the checkpoint whole (temporary file, then rename); returns its size in bytes.

    Raises:
        InputError: when the system refuses the write (a full disk).
    """
    path = Path(path)
    if MANIFEST in arrays:
        raise ValueError(f"{MANIFEST} is the manifest's own name")
    text = json.dumps(manifest, allow_nan=False, separators=(",", ":")).encode("utf-8")
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{MANIFEST: np.frombuffer(text, np.uint8)}, **arrays)
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise InputError(path, f"could not be written: {err.strerror or type(err).__name__}") from None
    return path.stat().st_size


def read_checkpoint(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(manifest, arrays) of a checkpoint :func:`write_checkpoint` wrote.

    Raises:
        InputError: a missing file, or one that is not such a checkpoint (damaged, or holding
            Python objects, which are refused unread).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no checkpoint to resume from (the run was not started, or not by this version)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
        raw = arrays.pop(MANIFEST)
        manifest = json.loads(raw.astype(np.uint8).tobytes().decode("utf-8"))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as err:
        raise InputError(path, f"not a readable checkpoint ({type(err).__name__}: "
                               f"{' '.join(str(err).split())[:120]}); start the run again with --overwrite") from None
    if not isinstance(manifest, dict):
        raise InputError(path, "not a crowdtrack checkpoint; start the run again with --overwrite")
    return manifest, arrays
