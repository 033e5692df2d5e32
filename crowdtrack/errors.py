"""The errors crowdtrack raises on purpose.

Everything a user can cause (a bad file, a bad option) is a :class:`CrowdtrackError`; the CLI
prints its message on one line and exits with code 2. Anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path


class CrowdtrackError(Exception):
    """Base class of the errors that describe bad input rather than a bug."""


class InputError(CrowdtrackError):
    """A file or an input array that crowdtrack cannot use.

    Args:
        path: the file (or a description of the input) at fault.
        problem: what is wrong, and where possible how to fix it.
        line: 1-based line number inside ``path``, when one line is at fault.
    """

    def __init__(self, path: str | Path, problem: str, line: int | None = None) -> None:
        self.path = str(path)
        self.problem = problem
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {problem}")

    def __reduce__(self) -> tuple[type, tuple[str, str, int | None]]:
        return (InputError, (self.path, self.problem, self.line))  # so that it crosses process pools


class ConfigError(CrowdtrackError):
    """A configuration value out of its valid range.

    Args:
        field: name of the configuration field (or command-line option).
        problem: what is wrong with its value.
    """

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        return (ConfigError, (self.field, self.problem))


def require(config: object, names: Iterable[str], ok: Callable[[float], bool], rule: str) -> None:
    """Refuse the first named field of a configuration whose value fails ``ok``.

    The range checks of every configuration dataclass (``__post_init__``) go through here, so
    their messages read alike: ``<field>: must be <rule>, got <value>``.

    >>> from types import SimpleNamespace
    >>> require(SimpleNamespace(rate=2.0), ["rate"], lambda v: 0 <= v <= 1, "in [0, 1]")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: rate: must be in [0, 1], got 2.0
    """
    for name in names:
        value = getattr(config, name)
        if not ok(value):
            raise ConfigError(name, f"must be {rule}, got {value}")


def check_seed(seed: int, option: str = "--seed") -> int:
    """A random seed must be a whole number >= 0 (numpy's generators refuse negative ones).

    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: --seed: must be a whole number >= 0, got -1
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(option, f"must be a whole number >= 0, got {seed}")
    return seed
