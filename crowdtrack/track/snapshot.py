"""The mutable state of the online parts (tracker, correlation filters, camera motion) as plain arrays.

An interrupted ``crowdtrack track`` run continues from its last checkpoint (``--resume``) with
exactly the state it had there, so that the resumed tracks are the same bytes as an uninterrupted
run's. :func:`capture` flattens an object's attributes into named numpy arrays and a manifest of
plain values (JSON); :func:`restore` sets them back on a freshly built object of the same
configuration. Nothing here is pickled: the arrays go into an ``.npz`` read with
``allow_pickle=False`` (:mod:`crowdtrack.io.checkpoint`), so a checkpoint file can hold numbers
only, never code.

What is captured is every attribute of the object, walked recursively, except what the object
is built from and never changes: frozen configuration dataclasses and neural networks (weights
come from their own files). A value of a kind not listed in :func:`_entry` is an error rather
than a silent gap, so that state added to the tracker later cannot be forgotten by a resume.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

#: Kinds of manifest entries.
_ARRAY, _FLOAT, _VALUE, _TUPLE, _LIST, _OBJECT, _NAMEDTUPLE, _SKIP, _REDERIVED = (
    "array", "float", "value", "tuple", "list", "object", "namedtuple", "skip", "rederived")


class SnapshotError(Exception):
    """State that cannot be captured, or a snapshot that does not fit the object it is restored to (a
    checkpoint written by another version of crowdtrack or for another configuration)."""


def capture(obj: object, rederived: tuple[str, ...] = ()) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(manifest, arrays) of ``obj``'s state: the manifest holds plain JSON values and refers to the
    arrays by name. The attributes named in ``rederived`` are left out (the caller can compute them
    again); the manifest says whether each was None.

    >>> class Counter:
    ...     def __init__(self):
    ...         self.n, self.seen, self.scale = 3, np.arange(2), 0.1
    >>> manifest, arrays = capture(Counter())
    >>> manifest["n"], sorted(arrays)
    ({'kind': 'value', 'value': 3}, ['scale', 'seen'])
    """
    arrays: dict[str, np.ndarray] = {}
    manifest = {name: {"kind": _REDERIVED, "none": value is None} if name in rederived else _entry(value, name, arrays)
                for name, value in _attributes(obj).items()}
    return manifest, arrays


def rederived(manifest: dict[str, Any]) -> list[str]:
    """The attributes a snapshot left out for the caller to compute again (those that were not None)."""
    return [name for name, entry in manifest.items() if entry["kind"] == _REDERIVED and not entry["none"]]


def restore(obj: object, manifest: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    """Set the state captured by :func:`capture` back on ``obj`` (built with the same configuration).

    Raises:
        SnapshotError: when the snapshot's attributes are not ``obj``'s.

    >>> class Counter:
    ...     def __init__(self):
    ...         self.n, self.seen, self.scale = 0, np.zeros(0, int), 0.0
    >>> a, b = Counter(), Counter()
    >>> a.n, a.seen, a.scale = 3, np.arange(2), 0.1
    >>> restore(b, *capture(a))
    >>> b.n, b.seen.tolist(), b.scale
    (3, [0, 1], 0.1)
    """
    have = {name for name, value in _attributes(obj).items()}
    if have != set(manifest):
        missing, extra = sorted(have - set(manifest)), sorted(set(manifest) - have)
        raise SnapshotError(f"{type(obj).__name__}: the snapshot lacks {missing} and has {extra}")
    for name, entry in manifest.items():
        if entry["kind"] in (_SKIP, _REDERIVED):
            continue
        current = getattr(obj, name)
        if entry["kind"] == _OBJECT:
            if current is None or type(current).__name__ != entry["type"]:
                raise SnapshotError(f"{name}: the snapshot holds a {entry['type']}, the object a "
                                    f"{type(current).__name__}")
            restore(current, entry["state"], arrays)
        else:
            setattr(obj, name, _value(entry, arrays, current))


def _attributes(obj: object) -> dict[str, Any]:
    if hasattr(obj, "__dict__"):
        return dict(vars(obj))
    slots = [s for cls in type(obj).__mro__ for s in getattr(cls, "__slots__", ())]
    return {s: getattr(obj, s) for s in slots if hasattr(obj, s)}


def _is_config(value: object) -> bool:
    """Frozen dataclasses (configurations) and networks: what an object is built from."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return bool(value.__dataclass_params__.frozen)  # type: ignore[attr-defined]
    return type(value).__module__.startswith("torch") or any(
        c.__module__.startswith("torch.nn") for c in type(value).__mro__)


def _entry(value: object, name: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise SnapshotError(f"{name}: an array of Python objects")
        arrays[name] = value
        return {"kind": _ARRAY, "key": name}
    if isinstance(value, np.generic):
        arrays[name] = np.asarray(value)
        return {"kind": _ARRAY, "key": name, "scalar": True}
    if isinstance(value, float):  # stored as an array: every bit, NaN included
        arrays[name] = np.asarray(value, dtype=np.float64)
        return {"kind": _FLOAT, "key": name}
    if value is None or isinstance(value, bool | int | str):
        return {"kind": _VALUE, "value": value}
    if _is_config(value):
        return {"kind": _SKIP}
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        return {"kind": _NAMEDTUPLE, "items": [_entry(v, f"{name}.{i}", arrays) for i, v in enumerate(value)]}
    if isinstance(value, tuple | list):
        return {"kind": _TUPLE if isinstance(value, tuple) else _LIST,
                "items": [_entry(v, f"{name}.{i}", arrays) for i, v in enumerate(value)]}
    if type(value).__module__.startswith("crowdtrack.") and not callable(value):
        sub = {k: _entry(v, f"{name}.{k}", arrays) for k, v in _attributes(value).items()}
        return {"kind": _OBJECT, "type": type(value).__name__, "state": sub}
    raise SnapshotError(f"{name}: cannot capture a {type(value).__name__}")


def _value(entry: dict[str, Any], arrays: dict[str, np.ndarray], current: object) -> object:
    kind = entry["kind"]
    if kind == _ARRAY:
        array = arrays[entry["key"]]
        return array[()] if entry.get("scalar") else array
    if kind == _FLOAT:
        return float(arrays[entry["key"]])
    if kind == _VALUE:
        return entry["value"]
    items = [_value(item, arrays, None) for item in entry["items"]]
    if kind == _NAMEDTUPLE:
        if not (isinstance(current, tuple) and hasattr(current, "_fields")):
            raise SnapshotError(f"a named tuple in the snapshot, a {type(current).__name__} in the object")
        return type(current)(*items)
    return tuple(items) if kind == _TUPLE else items
