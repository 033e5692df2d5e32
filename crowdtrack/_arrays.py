"""Small vectorised array helpers shared across the package."""

from __future__ import annotations

import numpy as np


def concat_ranges(starts: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(starts[i], stops[i])`` for all i, without a Python loop.

    >>> concat_ranges(np.array([0, 5]), np.array([2, 8])).tolist()
    [0, 1, 5, 6, 7]
    """
    lens = stops - starts
    total = int(lens.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    offsets = np.repeat(starts - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
    return offsets + np.arange(total)


#: Key ranges up to this size (and up to 16 keys per value) are indexed by a table instead of sorted.
DENSE_KEYS = 1 << 24


def dense_keys(n_keys: int, n_values: int) -> bool:
    """Whether a table over ``n_keys`` keys is cheaper than sorting ``n_values`` values."""
    return n_keys <= DENSE_KEYS and n_keys <= 16 * n_values + (1 << 16)


def unique_inverse(key: np.ndarray, n_keys: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(key, return_inverse=True)`` for keys below ``n_keys``, by a table when it is small.

    >>> [a.tolist() for a in unique_inverse(np.array([5, 2, 5]), 8)]
    [[2, 5], [1, 0, 1]]
    """
    if not dense_keys(n_keys, len(key)) or (len(key) and int(key.min()) < 0):
        return np.unique(key, return_inverse=True)
    present = np.zeros(n_keys, dtype=bool)
    present[key] = True
    rank = np.cumsum(present) - 1
    return np.flatnonzero(present), rank[key]


def unique_ints(values: np.ndarray) -> np.ndarray:
    """Sorted distinct values of an integer array (sort-based: faster than hashing here).

    >>> unique_ints(np.array([3, 1, 3, 2])).tolist()
    [1, 2, 3]
    """
    values = np.sort(values)
    if len(values) == 0:
        return values
    return values[np.concatenate([[True], values[1:] != values[:-1]])]
