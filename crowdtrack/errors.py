"""The errors crowdtrack raises on purpose.

Everything a user can cause (a bad file, a bad option) is a :class:`CrowdtrackError`; the CLI
prints its message on one line and exits with code 2. Anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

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
