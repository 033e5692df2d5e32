"""How much memory a job may take, so that a request that cannot fit is refused before it starts.

A size a file or an option claims (a clip of a million frames of a thousand people, a crowd of a
billion) would otherwise be found out by the kernel's out-of-memory killer, or by a ``MemoryError``
deep inside numpy, after minutes of work. :func:`check_fits` compares an estimate with what there
is: the memory the system has available and the room left under the process's address-space
limit (``ulimit -v``), whichever is smaller.
"""

from __future__ import annotations

import resource
from pathlib import Path

from crowdtrack.errors import ConfigError


def available_bytes() -> int | None:
    """Bytes this process may still allocate (None when the system does not say)."""
    limits = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                limits.append(int(line.split()[1]) * 1024)
                break
    except (OSError, ValueError, IndexError):
        pass
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        try:
            pages = int(Path("/proc/self/statm").read_text().split()[0])
            limits.append(max(0, soft - pages * resource.getpagesize()))
        except (OSError, ValueError, IndexError):
            limits.append(soft)
    return min(limits) if limits else None


def check_fits(nbytes: float, what: str, option: str) -> None:
    """Refuse a job whose arrays (about ``nbytes``) would not fit in :func:`available_bytes`.

    Raises:
        ConfigError: naming ``option``, with the estimate and what is available.

    >>> check_fits(1e30, "a clip of 1e12 frames", "--frames")
    Traceback (most recent call last):
    ...
    crowdtrack.errors.ConfigError: --frames: a clip of 1e12 frames needs about 9.31e+20 GB of memory; ...
    """
    room = available_bytes()
    if room is not None and nbytes > room:
        raise ConfigError(option, f"{what} needs about {_gb(nbytes)} of memory; {_gb(room)} is available")


def _gb(nbytes: float) -> str:
    return f"{nbytes / 1024**3:.3g} GB"
