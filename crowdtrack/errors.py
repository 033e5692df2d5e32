"""The errors crowdtrack raises on purpose.

Everything a user can cause (a bad file, a bad option) is a :class:`CrowdtrackError`; the CLI
prints its message on one line and exits with code 2. Anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from pathlib import Path

#: The most frames a sequence may have (a claimed length, a frame number, ``--frames``): 111 hours at
#: 25 fps. Arrays are sized by frame counts, so a typo of a few digits in a seqinfo.ini must be
#: refused before anything is allocated by it, not after the machine's memory is gone.
MAX_FRAMES = 10_000_000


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


class RunInterruptedError(CrowdtrackError):
    """A run stopped on the user's request (Ctrl-C), its state saved so that it can be resumed."""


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
        if not _finite(value) or not ok(value):
            raise ConfigError(name, f"must be {rule}, got {value}")


def _finite(value: object) -> bool:
    """False for an infinite or NaN number, or a tuple holding one (every range check refuses them)."""
    if isinstance(value, tuple | list):
        return all(_finite(v) for v in value)
    return not isinstance(value, float) or math.isfinite(value)


def check_range(value: float | None, option: str, low: float | None = None, high: float | None = None, *,
                low_open: bool = False, high_open: bool = False) -> float | None:
    """Refuse an option's value that is not a finite number in its range (None: not given).

    ``low``/``high`` bound it (None: unbounded on that side), inclusive unless ``low_open`` /
    ``high_open``.

    >>> check_range(0.5, "--threshold", 0, 1, high_open=True)
    0.5
    >>> check_range(float("nan"), "--threshold", 0, 1, high_open=True)
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: --threshold: must be a finite number in [0, 1), got nan
    """
    if value is None:
        return None
    ok = math.isfinite(value)
    if low is not None:
        ok = ok and (value > low if low_open else value >= low)
    if high is not None:
        ok = ok and (value < high if high_open else value <= high)
    if not ok:
        rule = _rule(low, high, low_open, high_open)
        raise ConfigError(option, f"must be a finite number{' ' + rule if rule else ''}, got {value}")
    return value


def _rule(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return ""


def check_frames(count: int | None, option: str, *, low: int = 1) -> int | None:
    """Refuse a frame count (or frame number) below ``low`` or above :data:`MAX_FRAMES` (None: not given).

    >>> check_frames(2_000_000_000, "--frames")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: --frames: must be a whole number from 1 to 10,000,000, got 2000000000
    """
    if count is None:
        return None
    if isinstance(count, bool) or not isinstance(count, int) or not low <= count <= MAX_FRAMES:
        raise ConfigError(option, f"must be a whole number from {low} to {MAX_FRAMES:,}, got {count}")
    return count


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
