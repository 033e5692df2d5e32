"""What crowdtrack assumes of the two benchmark datasets it is built for, where they do not say.

DroneCrowd has no telemetry: the paper emulates each sequence's altitude from the dataset's
object-size attribute, "small objects" sequences at 100 m and "large objects" ones at 50 m.
UP-COUNT-TRACK records its altitude per frame (29 to 100 m); without that file, its middle, 60 m,
is assumed. Both store a person as a point inside a 20 x 20 box; DroneCrowd's frames are
1920 x 1080, UP-COUNT-TRACK's 3840 x 2160.
"""

from __future__ import annotations

import re

#: The one altitude table: per dataset, and per DroneCrowd sequence number, m.
ALTITUDE_M: dict[str, float] = {
    "dronecrowd": 100.0,
    "upcount": 60.0,
    **{f"dronecrowd-{n:03d}": 100.0 for n in (11, 15, 16, 22, 23, 24, 34, 35, 42, 43, 44, 61, 62, 63, 65, 69, 70,
                                                74)},
    **{f"dronecrowd-{n:03d}": 50.0 for n in (17, 18, 75, 82, 88, 95, 101, 103, 105, 108, 111, 112)},
}
#: Frame size of each dataset (width, height), px.
FRAME_SIZE: dict[str, tuple[int, int]] = {"dronecrowd": (1920, 1080), "upcount": (3840, 2160)}


def dataset_altitude(dataset: str) -> float | None:
    """The altitude assumed for every sequence of ``dataset`` (``dronecrowd`` or ``upcount``), or None.

    >>> dataset_altitude("upcount"), dataset_altitude("other")
    (60.0, None)
    """
    return ALTITUDE_M.get(dataset) if dataset in ("dronecrowd", "upcount") else None


def dronecrowd_altitude(sequence: str) -> float | None:
    """The paper's emulated altitude of a DroneCrowd test sequence named like ``011`` or
    ``dronecrowd-011``, or None for a name that is not one.

    >>> dronecrowd_altitude("dronecrowd-017"), dronecrowd_altitude("070"), dronecrowd_altitude("upcount-0035")
    (50.0, 100.0, None)
    """
    number = re.fullmatch(r"(?:dronecrowd[-_])?(\d+)", sequence, flags=re.IGNORECASE)
    return ALTITUDE_M.get(f"dronecrowd-{int(number.group(1)):03d}") if number else None
