"""Frozen dataclasses from and to YAML: unknown keys are an error, tuples stay tuples.

``load(cls, mapping, source)`` builds a (nested) configuration dataclass from plain YAML values,
checking every key against the fields and naming the file and the key path when one is unknown or
of the wrong kind; ``dump(config)`` gives the plain mapping back (``load(dump(c)) == c``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import reprlib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from crowdtrack.errors import CrowdtrackError, InputError

T = TypeVar("T")


def load(cls: type[T], mapping: object, source: str | Path, where: str = "") -> T:
    """``cls`` from a mapping of its fields (missing ones keep their defaults).

    Raises:
        InputError: naming ``source`` and the key, for an unknown key, a value of the wrong kind,
            or a value the dataclass itself refuses.
    """
    if not isinstance(mapping, dict):
        raise InputError(source, f"{where or 'the file'} must be a mapping of settings, got {type(mapping).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values: dict[str, Any] = {}
    for key, value in mapping.items():
        path = f"{where}.{key}" if where else str(key)
        if not isinstance(key, str) or key not in names:
            raise InputError(source, f"unknown setting {shown(path)}; known here: {', '.join(sorted(names))}")
        values[key] = _convert(hints[key], value, source, path)
    try:
        return cls(**values)
    except CrowdtrackError as err:
        raise InputError(source, f"{where or 'settings'}: {err}") from None
    except (TypeError, ValueError) as err:
        raise InputError(source, f"{where or 'settings'}: {err}") from None


def _convert(hint: Any, value: object, source: str | Path, path: str) -> object:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return load(hint, value, source, path)  # type: ignore[arg-type]
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _convert(options[0], value, source, path)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise InputError(source, f"{path} must be a list, got {shown(value)}")
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, source, f"{path}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise InputError(source, f"{path} must have {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, source, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    return _scalar(hint, value, source, path)


#: What YAML value each scalar field takes, and how to say so.
_SCALARS: dict[type, tuple[tuple[type, ...], str]] = {
    float: ((int, float), "a number"), int: ((int,), "a whole number"), bool: ((bool,), "true or false"),
    str: ((str,), "text"),
}


def _scalar(hint: Any, value: object, source: str | Path, path: str) -> object:
    if hint not in _SCALARS:
        return value
    kinds, name = _SCALARS[hint]
    if (isinstance(value, bool) and hint is not bool) or not isinstance(value, kinds):
        raise InputError(source, f"{path} must be {name}, got {shown(value)}")
    if hint is float and not math.isfinite(value):  # type: ignore[arg-type]
        raise InputError(source, f"{path} must be a finite number, got {value}")
    return float(value) if hint is float else value  # type: ignore[arg-type]


def dump(config: object) -> dict[str, Any]:
    """The plain mapping of a configuration dataclass (tuples as lists), for YAML."""
    def plain(value: object) -> object:
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, tuple | list):
            return [plain(v) for v in value]
        return value

    return plain(config)  # type: ignore[return-value]


#: Settings files (YAML, seqinfo.ini, seqmaps, camera files, lines and zones) are small; a larger
#: file is not one of them (and is not read into memory to find that out).
MAX_SETTINGS_BYTES = 16 * 1024**2


def read_text(path: str | Path, what: str = "file", max_bytes: int = MAX_SETTINGS_BYTES) -> str:
    """The UTF-8 text of a small settings file (a byte-order mark is dropped).

    Raises:
        InputError: a missing file, a folder, a file over ``max_bytes``, or bytes that are not UTF-8
            (naming the line).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"no such {what}" if not path.is_dir() else f"is a folder, not a {what}")
    size = path.stat().st_size
    if size > max_bytes:
        raise InputError(path, f"is {size / 1024**2:.0f} MB; a {what} is at most {max_bytes // 1024**2} MB")
    raw = path.read_bytes()
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[:err.start].count(b"\n") + 1
        raise InputError(path, f"not UTF-8 text (byte 0x{raw[err.start]:02x} cannot be decoded); save the "
                               "file as UTF-8", line=line) from None


def yaml_error(path: str | Path, err: yaml.YAMLError) -> InputError:
    """One line for a YAML parser's error: the file, the line, the problem and the column (the parser's
    own message spans several lines and quotes the file)."""
    mark = getattr(err, "problem_mark", None)
    problem = " ".join(str(getattr(err, "problem", None) or "malformed").split())
    context = getattr(err, "context", None)
    if context:
        problem = f"{problem} ({' '.join(str(context).split())})"
    column = f", column {mark.column + 1}" if mark is not None else ""
    return InputError(path, f"not valid YAML: {problem}{column}", line=mark.line + 1 if mark is not None else None)


class _NoAliasLoader(yaml.SafeLoader):
    """PyYAML's safe loader without anchors and aliases (``&a``, ``*a``): a settings file has no use
    for them, and they make structures that refer to themselves or grow exponentially when walked
    (a few hundred bytes can stand for billions of values)."""

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node | None:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, "anchors and aliases (&name, *name) are not supported "
                                              "here; write the values out", event.start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        """The mapping, a repeated key refused: PyYAML keeps the last value silently, so a setting
        written twice (an edit that added a line without removing the old one) would be half ignored."""
        _refuse_repeated_keys(self, node)
        return super().construct_mapping(node, deep=deep)


def _refuse_repeated_keys(loader: yaml.SafeLoader, node: yaml.Node) -> None:
    """Refuse a mapping node whose keys repeat, naming the key and the line of its first use (YAML merge
    keys ``<<`` are skipped: their keys are meant to be overridden)."""
    if not isinstance(node, yaml.MappingNode):
        return
    first: dict[object, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node)
        try:
            repeated = key in first
        except TypeError:  # an unhashable key: the constructor refuses it in its own words
            continue
        if repeated:
            raise yaml.constructor.ConstructorError(
                None, None, f"the key {shown(key)} is repeated (first on line {first[key]}); keep one of its values",
                key_node.start_mark)
        first[key] = key_node.start_mark.line + 1


def parse_yaml(text: str, path: str | Path) -> object:
    """``text`` as YAML (safe: plain values only, no aliases), a malformed file refused in one line."""
    try:
        return yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as err:
        raise yaml_error(path, err) from None
    except (ValueError, OverflowError, RecursionError) as err:  # e.g. a timestamp like 2026-13-45
        raise InputError(path, f"not valid YAML: {' '.join(str(err).split())}") from None


def parse_json(text: str, path: str | Path) -> object:
    """``text`` as JSON, a malformed file refused in one line naming its line (NaN and Infinity, which
    Python's reader takes but JSON has not, are refused too)."""
    def constant(name: str) -> object:
        raise ValueError(f"{name} is not a JSON number")

    try:
        return json.loads(text, parse_constant=constant)
    except json.JSONDecodeError as err:
        raise InputError(path, f"not valid JSON: {err.msg} (column {err.colno})", line=err.lineno) from None
    except (ValueError, RecursionError) as err:  # a number of thousands of digits; nesting thousands deep
        reason = "nested too deep" if isinstance(err, RecursionError) else " ".join(str(err).split())[:120]
        raise InputError(path, f"not valid JSON: {reason}") from None


def shown(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to about ``limit`` characters, for quoting a file's value in a message.

    >>> shown("x" * 100, 20)
    "'xxxxxxx...xxxxxxxx'"
    """
    short = reprlib.Repr()
    short.maxstring = short.maxother = short.maxlong = limit
    short.maxlist = short.maxtuple = short.maxdict = short.maxset = 4
    short.maxlevel = 2
    text = short.repr(value)
    return text if len(text) <= limit + 10 else text[:limit] + "..."


def read_yaml(path: str | Path) -> object:
    """A YAML file's contents, with a one-line error for a missing, non-UTF-8 or malformed file."""
    return parse_yaml(read_text(path, "YAML file"), path)
