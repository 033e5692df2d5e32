"""Frozen dataclasses from and to YAML: unknown keys are an error, tuples stay tuples.

``load(cls, mapping, source)`` builds a (nested) configuration dataclass from plain YAML values,
checking every key against the fields and naming the file and the key path when one is unknown or
of the wrong kind; ``dump(config)`` gives the plain mapping back (``load(dump(c)) == c``).
"""

from __future__ import annotations

import dataclasses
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
        if key not in names:
            raise InputError(source, f"unknown setting {path!r}; known here: {', '.join(sorted(names))}")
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
            raise InputError(source, f"{path} must be a list, got {value!r}")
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
        raise InputError(source, f"{path} must be {name}, got {value!r}")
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


def read_yaml(path: str | Path) -> object:
    """A YAML file's contents, with a clear error for a missing or malformed file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise InputError(path, f"not valid YAML ({err})") from None
