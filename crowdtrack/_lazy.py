"""Lazy public names: a package lists what it offers without importing it all at once.

``import crowdtrack`` must stay cheap (the command line imports it for every command, and most
commands never touch torch), yet ``crowdtrack.track_video`` and its neighbours should be one
attribute away. :func:`exports` gives a package a module ``__getattr__`` (PEP 562) that imports a
name's module the first time the name is asked for.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def exports(package: str, names: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package``, whose public ``names`` live in the given modules.

    >>> getattr_, dir_ = exports("pkg", {"sqrt": "math"})
    >>> getattr_("sqrt")(9.0), "sqrt" in dir_()
    (3.0, True)
    """

    def attribute(name: str) -> Any:
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(names[name]), name)

    def listing() -> list[str]:
        return sorted(names)

    return attribute, listing
