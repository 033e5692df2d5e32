"""Where results go: output files and folders, checked before any work, written whole.

Every command checks its outputs before it reads a frame: a long run must not end in "cannot
write here". A path is refused when it is a folder where a file is wanted (or the reverse), lies
under a file, cannot be created, or is not writable, naming the option it came from. A run
folder (``crowdtrack track``'s) always holds one run: a folder that already holds files is
refused unless the user asks for it to be replaced (``--overwrite``), and then it is emptied
first, but only when what it holds is a crowdtrack run (never a folder of someone's other files).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable
from pathlib import Path

from crowdtrack.errors import InputError

#: Files whose presence marks a folder as a crowdtrack run's (what ``--overwrite`` may clear).
RUN_MARKERS = ("summary.json", "tracks.txt", "geo_summary.json", "batch.json")


def _first_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists."""
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(".")


def _check_creatable(path: Path, option: str, kind: str) -> None:
    """Refuse a path that cannot be created: under a file, or under a folder we may not write."""
    anchor = _first_existing(path.parent if kind == "file" else path)
    if anchor != path and not anchor.is_dir():
        raise InputError(path, f"cannot be created: {anchor} is a file, not a folder ({option})")
    if anchor.is_dir() and anchor != path and not os.access(anchor, os.W_OK | os.X_OK):
        raise InputError(path, f"cannot be created: no permission to write in {anchor} ({option})")


def check_output_file(path: str | Path | None, option: str) -> None:
    """Refuse an output file path that cannot be written (None: no such output).

    >>> check_output_file("/", "--json")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: /: is a folder; give a file name (--json)
    """
    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise InputError(path, f"is a folder; give a file name ({option})")
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(path, f"is not writable ({option})")
    _check_creatable(path, option, "file")


def check_output_folder(path: str | Path, option: str, *, fresh: bool = False, overwrite: bool = False,
                        keep: Iterable[str] = ()) -> None:
    """Refuse an output folder that cannot be written; with ``fresh``, also one that already holds
    files (other than ``keep``) unless ``overwrite`` and they are a crowdtrack run's.

    Nothing is created or removed here: :func:`make_output_folder` does that once every input
    has been checked.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(path, f"is a file; name a folder for the results ({option})")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise InputError(path, f"is not writable ({option})")
        held = [p for p in path.iterdir() if p.name not in set(keep)]
        if fresh and held and not overwrite:
            raise InputError(path, f"already holds files ({_listing(held)}); name a new or empty folder, or give "
                                   "--overwrite to replace an earlier run")
        if fresh and held and overwrite and not is_run_folder(path):
            raise InputError(path, f"holds files that are not a crowdtrack run's ({_listing(held)}); --overwrite "
                                   "only replaces an earlier run: name a new or empty folder")
        return
    _check_creatable(path, option, "folder")


def make_output_folder(path: str | Path, *, clear: bool = False, keep: Iterable[str] = ()) -> Path:
    """Create ``path`` (and its parents); with ``clear``, first empty it of everything but ``keep``
    (after :func:`check_output_folder` said it holds a crowdtrack run)."""
    path = Path(path)
    if clear and path.is_dir():
        kept = set(keep)
        for entry in path.iterdir():
            if entry.name in kept:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
    path.mkdir(parents=True, exist_ok=True)
    return path


def prepare_output_folder(path: str | Path, option: str, *, keep: Iterable[str] = ()) -> Path:
    """Check and create a folder that collects files (earlier files in it may be replaced)."""
    check_output_folder(path, option, keep=keep)
    return make_output_folder(path)


def is_run_folder(path: Path) -> bool:
    """Whether ``path`` holds a crowdtrack run (one of :data:`RUN_MARKERS`)."""
    return any((path / name).is_file() for name in RUN_MARKERS)


def write_json(path: str | Path, doc: object) -> Path:
    """``doc`` as JSON, whole or not at all: written to a temporary file, then renamed over ``path``
    (a reader never sees half a file, and an interrupted write leaves the earlier one)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def _listing(paths: list[Path], shown: int = 3) -> str:
    names = sorted(p.name for p in paths)
    return ", ".join(names[:shown]) + (f" and {len(names) - shown} more" if len(names) > shown else "")
