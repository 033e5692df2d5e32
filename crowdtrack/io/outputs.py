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
import tempfile
from collections.abc import Iterable
from pathlib import Path

from crowdtrack.errors import InputError

#: Files whose presence marks a folder as a crowdtrack run's (what ``--overwrite`` may clear).
RUN_MARKERS = ("summary.json", "tracks.txt", "geo_summary.json", "batch.json", "track-dets.json")
#: The folder a job writes a set of files into before it moves them into place together.
STAGING = ".crowdtrack-partial"


def _first_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists."""
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(".")


def _reason(err: OSError) -> str:
    return err.strerror or type(err).__name__


def _probe_folder(folder: Path, path: Path, option: str) -> None:
    """Create and remove a file in ``folder``: the only test of writing that holds for root, on
    read-only mounts and in pseudo file systems (``os.access`` says yes to root everywhere)."""
    try:
        handle, probe = tempfile.mkstemp(prefix=".crowdtrack-probe-", dir=folder)
    except OSError as err:
        where = "" if folder == path else f" in {folder}"
        raise InputError(path, f"cannot be written{where}: {_reason(err)} ({option})") from None
    os.close(handle)
    os.unlink(probe)


def _check_creatable(path: Path, option: str, kind: str) -> None:
    """Refuse a path that cannot be created: under a file, or under a folder we may not write."""
    anchor = _first_existing(path.parent if kind == "file" else path)
    if anchor != path and not anchor.is_dir():
        raise InputError(path, f"cannot be created: {anchor} is a file, not a folder ({option})")
    if anchor.is_dir() and anchor != path:
        if not os.access(anchor, os.W_OK | os.X_OK):
            raise InputError(path, f"cannot be created: no permission to write in {anchor} ({option})")
        _probe_folder(anchor, path, option)


def check_output_file(path: str | Path | None, option: str) -> None:
    """Refuse an output file path that cannot be written (None: no such output).

    An existing regular file is opened for appending (which changes nothing in it); a device or
    pipe (``/dev/stdout``) is taken as given.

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
    if path.exists():
        if not os.access(path, os.W_OK):
            raise InputError(path, f"is not writable ({option})")
        if path.is_file():
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_APPEND))
            except OSError as err:
                raise InputError(path, f"is not writable: {_reason(err)} ({option})") from None
        return
    _check_creatable(path, option, "file")


#: The largest existing ``--json`` file read to check that it is a JSON document before it is replaced: a
#: result crowdtrack writes is a few megabytes at most (T-AP grids of thousands of sequences), so
#: anything bigger is someone's other file.
MAX_JSON_CHECK_BYTES = 256 * 1024 * 1024


def check_json_output(path: str | Path | None, option: str) -> None:
    """Refuse a JSON output file that cannot be written, or that exists and is not a JSON document (None:
    no such output).

    An earlier result (any JSON document) or an empty file is replaced; anything else is a user's
    other file (a prediction file, a clip's sim.yaml) given by mistake, and replacing it would lose it.
    """
    check_output_file(path, option)
    if path is None or not Path(path).is_file() or Path(path).stat().st_size == 0:
        return
    path = Path(path)
    try:
        if path.stat().st_size > MAX_JSON_CHECK_BYTES:
            raise ValueError("too big")
        json.loads(path.read_bytes().decode("utf-8-sig"))
    except (ValueError, OSError):  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise InputError(path, f"exists and is not a JSON document (an earlier result); name a new file ({option})"
                         ) from None


def check_not_an_input(path: str | Path | None, option: str, inputs: dict[str, str | Path | None], *,
                       holds: bool = False) -> None:
    """Refuse an output (file or folder) that is one of the ``inputs`` (option name -> path; None: not
    given) or lies inside an input folder; with ``holds``, also an output folder that holds an input.

    Paths are compared resolved (symlinks, ``..``), so that no spelling of an input slips through:
    writing there would replace the user's data or mix results into it (and a folder that holds an
    input is what ``--overwrite`` would empty).
    """
    if path is None:
        return
    out = Path(path).resolve()
    for name, given in inputs.items():
        if given is None:
            continue
        source = Path(given).resolve()
        if out == source:
            raise InputError(path, f"is {name} ({given}); name another path for {option}")
        if source in out.parents:
            raise InputError(path, f"lies inside {name} ({given}); name a path outside it for {option}")
        if holds and out in source.parents:
            raise InputError(path, f"holds {name} ({given}); name a path apart from it for {option}")


def check_targets(folder: str | Path, names: Iterable[str], option: str, *, overwrite: bool) -> None:
    """Refuse an output folder that already holds one of the files a command would write there (``names``)
    unless ``overwrite``: a folder that collects files (one per sequence or video) may hold others, but a
    file of the same name may be the user's and is replaced only when asked."""
    folder = Path(folder)
    existing = [folder / n for n in names if (folder / n).exists() or (folder / n).is_symlink()]
    if existing and not overwrite:
        raise InputError(folder, f"already holds {_listing(existing)}, which this run would replace; name a new or "
                                 f"empty folder, or give --overwrite to replace them ({option})")
    for entry in existing:
        if entry.is_dir() and not entry.is_symlink():
            raise InputError(entry, f"is a folder where a result file goes; name another folder ({option})")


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
        _probe_folder(path, path, option)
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
    """Whether ``path`` holds a crowdtrack run (one of :data:`RUN_MARKERS`, or a job's staging folder)."""
    return any((path / name).is_file() for name in RUN_MARKERS) or (path / STAGING).is_dir()


def check_owned_outputs(path: str | Path, option: str, owned: Iterable[str], *, overwrite: bool,
                        beside: Iterable[str] = RUN_MARKERS) -> None:
    """Refuse an output folder for a set of files (``owned``, e.g. ``crowdtrack geo``'s) that already holds
    an earlier set unless ``overwrite``, or that holds files that are neither ours nor a crowdtrack
    run's (``beside``: a ``crowdtrack track`` folder may receive its map files).

    With ``overwrite`` only the ``owned`` files are replaced (:func:`remove_owned`), never others:
    the folder may hold the very tracks being mapped.
    """
    path = Path(path)
    check_output_folder(path, option)
    if not path.is_dir():
        return
    names = {p.name for p in path.iterdir()}
    owned, beside = set(owned), set(beside)
    earlier = sorted(names & owned)
    if earlier and not overwrite:
        raise InputError(path, f"already holds the files of an earlier run ({', '.join(earlier[:3])}"
                               f"{' ...' if len(earlier) > 3 else ''}); name a new or empty folder, or give "
                               "--overwrite to replace them")
    others = names - owned - {STAGING}
    if others and not others & beside:
        raise InputError(path, f"already holds other files ({_listing([path / n for n in others])}); name a new or "
                               "empty folder")


def remove_owned(path: str | Path, owned: Iterable[str]) -> None:
    """Remove the ``owned`` files (and a staging folder left by an interrupted job) from ``path``."""
    path = Path(path)
    for name in (*owned, STAGING):
        entry = path / name
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        elif entry.exists() or entry.is_symlink():
            entry.unlink()


def publish_staged(path: str | Path, last: str | None = None) -> list[str]:
    """Move every file of ``path``'s staging folder into ``path`` (``last`` after the others: the file
    that says the set is complete), then remove the staging folder; returns the names moved.

    Files of one job thus appear together (each by a rename), and a job killed before this point
    leaves only the staging folder, which the next run clears.
    """
    path = Path(path)
    staging = path / STAGING
    names = sorted(p.name for p in staging.iterdir())
    for name in sorted(names, key=lambda n: n == last):
        os.replace(staging / name, path / name)
    staging.rmdir()
    return names


def write_json(path: str | Path, doc: object) -> Path:
    """``doc`` as JSON, whole or not at all (see :func:`write_whole`)."""
    return write_whole(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def write_whole(path: str | Path, text: str) -> Path:
    """``text`` written whole or not at all: to a temporary file, then renamed over ``path`` (a reader
    never sees half a file, and an interrupted write leaves the earlier one).

    A path that is not a regular file (``/dev/stdout``, a pipe) is written directly: renaming over
    it would replace the device itself.

    Raises:
        InputError: naming ``path`` when the system refuses the write (a full disk, no permission).
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_file():
            with path.open("w", encoding="utf-8") as fh:
                fh.write(text)
            return path
        tmp = path.with_name(path.name + ".tmp")
        try:
            tmp.write_text(text, encoding="utf-8")
            tmp.replace(path)
        finally:
            tmp.unlink(missing_ok=True)
    except OSError as err:
        raise InputError(path, f"could not be written: {_reason(err)}") from None
    return path


def _listing(paths: list[Path], shown: int = 3) -> str:
    names = sorted(p.name for p in paths)
    return ", ".join(names[:shown]) + (f" and {len(names) - shown} more" if len(names) > shown else "")
