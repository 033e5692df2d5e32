"""The sources of a ``crowdtrack batch``: a folder of videos or sequences, or a CSV/YAML list of them.

A manifest is read whole and checked before any source is tracked, so that a typo in row 180 of
a list does not end a night's batch in its small hours: every source must exist, names must be
unique and usable as folder names, every option must be one ``crowdtrack track`` takes.

Three kinds of manifest:

* **a folder**: each video in it (``.mp4 .mov .avi .mkv``), with its telemetry beside it as
  ``<stem>.csv`` or ``<stem>.srt`` (and ``camera.json`` beside it, which ``crowdtrack track``
  finds itself); and each folder in it that is a ``crowdtrack sim`` clip (``<name>/<name>.mp4``
  with ``telemetry.csv``, ``camera.json`` and ``gt/gt.txt``) or a MOT sequence (``<name>/img1/``
  with ``gt/gt.txt`` and ``seqinfo.ini``);
* **a CSV file**: one source a row, columns ``source`` (required) and any of :data:`COLUMNS`;
* **a YAML file**: ``sources:`` a list of mappings with the same keys, and ``defaults:`` the
  options of every source (a row's own values win).

Relative paths in a CSV or YAML file are relative to the file's folder.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from crowdtrack.config import parse_yaml, read_text
from crowdtrack.errors import InputError

#: Video files a folder manifest takes as sources.
VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv")
#: Telemetry beside a video of a folder manifest: ``<stem><suffix>``, the first found.
TELEMETRY_SUFFIXES = (".csv", ".srt", ".SRT")
#: A source's name: its results folder under ``--out``.
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
#: Path columns of a CSV or YAML manifest.
PATHS = ("source", "telemetry", "camera", "gt", "weights")
#: Every column of a CSV manifest (the keys of a YAML one).
COLUMNS = ("name", *PATHS, "tracker", "set", "lag", "altitude", "preset", "report")


@dataclass(frozen=True, slots=True)
class SourceOptions:
    """How one source is tracked: the options of ``crowdtrack track`` a manifest may set.

    Attributes:
        tracker: the tracker preset.
        overrides: ``--set NAME=VALUE`` items.
        lag_s: ``--lag`` (None: the preset's default).
        altitude_m: ``--altitude`` (m) without telemetry.
        dataset: ``--preset`` (``dronecrowd`` or ``upcount``).
        report: write ``report.html`` with the map (``--no-report``: False).
        weights: ``--weights`` (None: the shipped ones).
    """

    tracker: str = "crowdtrack"
    overrides: tuple[str, ...] = ()
    lag_s: float | None = None
    altitude_m: float | None = None
    dataset: str | None = None
    report: bool = True
    weights: Path | None = None


@dataclass(frozen=True, slots=True)
class BatchSource:
    """One source of a batch.

    Attributes:
        name: its results folder under ``--out`` (unique in the batch).
        source: the video file or frames folder.
        telemetry: its flight telemetry, if any.
        camera: its camera file (None: ``camera.json`` in or beside the source, as ``track`` finds it).
        gt: a sequence folder holding ``gt/gt.txt`` and ``seqinfo.ini``, for the metrics.
        options: how it is tracked.
    """

    name: str
    source: Path
    telemetry: Path | None = None
    camera: Path | None = None
    gt: Path | None = None
    options: SourceOptions = field(default_factory=SourceOptions)

    def identity(self) -> dict[str, object]:
        """What the source's results depend on, as JSON values: a batch record made with another
        identity is not this source's (``--resume`` tracks it again).

        >>> BatchSource("a", Path("a.mp4")).identity()["source"]
        'a.mp4'
        """
        options = {k: (str(v) if isinstance(v, Path) else list(v) if isinstance(v, tuple) else v)
                   for k, v in ((f, getattr(self.options, f)) for f in SourceOptions.__dataclass_fields__)}
        return {"source": str(self.source), "telemetry": str(self.telemetry) if self.telemetry else None,
                "camera": str(self.camera) if self.camera else None, "options": options}


def read_manifest(path: str | Path, defaults: SourceOptions = SourceOptions()) -> tuple[BatchSource, ...]:
    """Every source of a manifest (a folder, a ``.csv`` or a ``.yaml``/``.yml`` file), checked.

    ``defaults`` are the options of every source that its row does not set.

    Raises:
        InputError: naming the manifest (and its row) for a missing file, an unknown column, a bad
            value, a repeated or unusable name, or a manifest with no source.
    """
    path = Path(path)
    if path.is_dir():
        sources = _folder(path, defaults)
    elif not path.is_file():
        raise InputError(path, "no such manifest: give a folder of videos or sequences, or a .csv or .yaml file")
    elif path.suffix.lower() == ".csv":
        sources = _csv(path, defaults)
    elif path.suffix.lower() in (".yaml", ".yml"):
        sources = _yaml(path, defaults)
    else:
        raise InputError(path, "a manifest is a folder, a .csv or a .yaml file")
    if not sources:
        raise InputError(path, "holds no source (videos, crowdtrack sim clips or MOT sequences with img1/)")
    _check_names(path, sources)
    return tuple(sources)


def _check_names(path: Path, sources: list[BatchSource]) -> None:
    seen: set[str] = set()
    for s in sources:
        if not NAME.fullmatch(s.name):
            raise InputError(path, f"source name {s.name!r} cannot name a results folder (letters, digits, . _ -, "
                                   "not first); give a name")
        if s.name.lower() in seen:
            raise InputError(path, f"two sources are named {s.name!r} (their results would share a folder); "
                                   "give each a name")
        seen.add(s.name.lower())


def _folder(path: Path, defaults: SourceOptions) -> list[BatchSource]:
    sources = []
    for entry in sorted(path.iterdir()):
        if entry.is_file() and entry.suffix.lower() in VIDEO_SUFFIXES:
            telemetry = next((entry.with_suffix(s) for s in TELEMETRY_SUFFIXES if entry.with_suffix(s).is_file()),
                             None)
            sources.append(BatchSource(entry.stem, entry, telemetry, options=defaults))
        elif entry.is_dir() and _sequence_video(entry) is not None:
            sources.append(_sequence(entry, entry.name, defaults))
    return sources


def _sequence_video(folder: Path) -> Path | None:
    """The frames of a clip or sequence folder: ``<name>.mp4`` (a ``crowdtrack sim`` clip), its only
    video, or ``img1/`` (a MOT sequence); None for a folder that is none of these."""
    own = folder / f"{folder.name}.mp4"
    if own.is_file():
        return own
    videos = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES]
    if len(videos) == 1:
        return videos[0]
    return folder / "img1" if (folder / "img1").is_dir() else None


def _sequence(folder: Path, name: str, options: SourceOptions) -> BatchSource:
    """A clip or sequence folder as a source: its frames, telemetry, camera and ground truth."""
    video = _sequence_video(folder) or folder
    telemetry = folder / "telemetry.csv" if (folder / "telemetry.csv").is_file() else None
    gt = folder if (folder / "gt" / "gt.txt").is_file() and (folder / "seqinfo.ini").is_file() else None
    return BatchSource(name, video, telemetry, gt=gt, options=options)


def _csv(path: Path, defaults: SourceOptions) -> list[BatchSource]:
    text = read_text(path, "manifest")
    reader = csv.DictReader(io.StringIO(text))
    header = [c.strip() for c in reader.fieldnames or []]
    unknown = [c for c in header if c not in COLUMNS]
    if unknown:
        raise InputError(path, f"unknown column {unknown[0]!r}; the columns are {', '.join(COLUMNS)}", line=1)
    if "source" not in header:
        raise InputError(path, "has no 'source' column (the video file or folder of each row)", line=1)
    rows = []
    for row in reader:
        values = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
        if None in row:
            raise InputError(path, "more values than columns", line=reader.line_num)
        rows.append((reader.line_num, {k: v for k, v in values.items() if v != ""}))
    return [_row(path, line, values, defaults) for line, values in rows if values]


def _yaml(path: Path, defaults: SourceOptions) -> list[BatchSource]:
    doc = parse_yaml(read_text(path, "manifest"), path)
    if isinstance(doc, list):
        doc = {"sources": doc}
    if not isinstance(doc, Mapping) or not set(doc) <= {"sources", "defaults"}:
        raise InputError(path, "expected 'sources:' (a list of sources) and optionally 'defaults:' (their options)")
    common = doc.get("defaults") or {}
    if not isinstance(common, Mapping):
        raise InputError(path, "'defaults:' must be a mapping of options")
    defaults = _options(path, None, {str(k): v for k, v in common.items()}, defaults, "defaults")
    items = doc.get("sources") or []
    if not isinstance(items, list):
        raise InputError(path, "'sources:' must be a list")
    sources = []
    for i, item in enumerate(items, start=1):
        if isinstance(item, str):
            item = {"source": item}
        if not isinstance(item, Mapping):
            raise InputError(path, f"source {i} must be a path or a mapping with 'source:'")
        sources.append(_row(path, None, {str(k): v for k, v in item.items() if v is not None}, defaults,
                            f"source {i}"))
    return sources


def _row(path: Path, line: int | None, values: dict[str, object], defaults: SourceOptions,
         where: str = "") -> BatchSource:
    """One row of a CSV or YAML manifest as a source (its paths relative to the manifest's folder)."""
    prefix = f"{where}: " if where else ""

    def fail(problem: str) -> InputError:
        return InputError(path, prefix + problem, line=line)

    unknown = sorted(set(values) - set(COLUMNS))
    if unknown:
        raise fail(f"unknown key {unknown[0]!r}; the keys are {', '.join(COLUMNS)}")
    if "source" not in values:
        raise fail("no 'source' (the video file or folder)")
    paths = {}
    for key in PATHS:
        if key in values:
            given = Path(str(values[key])).expanduser()
            paths[key] = given if given.is_absolute() else path.parent / given
            if not paths[key].exists() and not (key == "weights" and _named_weights(values[key])):
                raise fail(f"{key} {paths[key]} does not exist")
    source = paths["source"]
    options = _options(path, line, values, defaults, where)
    if source.is_dir() and _sequence_video(source) is not None:
        found = _sequence(source, str(values.get("name") or source.name), options)
    else:
        found = BatchSource(str(values.get("name") or source.stem), source, options=options)
    return replace(found, telemetry=paths.get("telemetry", found.telemetry), camera=paths.get("camera"),
                   gt=paths.get("gt", found.gt))


def _options(path: Path, line: int | None, values: Mapping[str, object], defaults: SourceOptions,
             where: str) -> SourceOptions:
    """The tracking options of a row (or of ``defaults:``) over ``defaults``, each parsed."""
    prefix = f"{where}: " if where else ""
    unknown = sorted(set(values) - set(COLUMNS))
    if unknown:
        raise InputError(path, f"{prefix}unknown key {unknown[0]!r}; the keys are {', '.join(COLUMNS)}", line=line)
    changes: dict[str, object] = {}
    if "tracker" in values:
        changes["tracker"] = str(values["tracker"])
    if "set" in values:
        given = values["set"]
        items = given if isinstance(given, list) else str(given).split(";")
        changes["overrides"] = tuple(str(s).strip() for s in items if str(s).strip())
    for key, name in (("lag", "lag_s"), ("altitude", "altitude_m")):
        if key in values:
            changes[name] = _number(path, line, prefix, key, values[key])
    if "preset" in values:
        changes["dataset"] = str(values["preset"])
    if "report" in values:
        changes["report"] = _flag(path, line, prefix, values["report"])
    if "weights" in values and values["weights"] is not None:
        weights = Path(str(values["weights"])).expanduser()
        beside = weights if weights.is_absolute() else path.parent / weights
        changes["weights"] = weights if _named_weights(values["weights"]) and not beside.exists() else beside
    return replace(defaults, **changes)


def _named_weights(value: object) -> bool:
    """Whether ``value`` names shipped weights (``fast``) rather than a file."""
    from crowdtrack.io.weights import NAMED_LOCALISERS

    return str(value) in NAMED_LOCALISERS


def _number(path: Path, line: int | None, prefix: str, key: str, value: object) -> float:
    try:
        return float(str(value))
    except ValueError:
        raise InputError(path, f"{prefix}{key} must be a number, got {value!r}", line=line) from None


def _flag(path: Path, line: int | None, prefix: str, value: object) -> bool:
    text = str(value).strip().lower()
    if text in ("true", "yes", "1"):
        return True
    if text in ("false", "no", "0"):
        return False
    raise InputError(path, f"{prefix}report must be true or false, got {value!r}", line=line)


__all__ = ["BatchSource", "SourceOptions", "read_manifest"]
