"""Small vectorised array helpers shared across the package."""

from __future__ import annotations

import numpy as np


def select(values: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``values[index]`` (rows) for an index or a boolean mask, by ``take`` / ``compress``.

    numpy's fancy indexing costs several times more than these on large arrays.

    >>> select(np.array([[1, 2], [3, 4]]), np.array([False, True])).tolist()
    [[3, 4]]
    """
    index = np.asarray(index)
    if index.dtype == bool:
        return values.compress(index, axis=0)
    return values.take(index, axis=0)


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
    return np.flatnonzero(present), rank.take(key)


def presence_bits(track: np.ndarray, frame: np.ndarray, n_tracks: int, num_frames: int) -> np.ndarray:
    """(n_tracks, words) uint64 bitsets of the frames (0 .. num_frames) in which each track has a row.

    >>> presence_bits(np.array([0, 0, 1]), np.array([1, 3, 3]), 2, 3)[:, 0].tolist()
    [10, 8]
    """
    words = num_frames // 64 + 1
    bits = np.zeros(n_tracks * words, dtype=np.uint64)
    bit = np.left_shift(np.uint64(1), (frame % 64).astype(np.uint64))
    np.bitwise_or.at(bits, track * words + frame // 64, bit)
    return bits.reshape(n_tracks, words)


def common_counts(bits_a: np.ndarray, bits_b: np.ndarray, chunk_cells: int = 1 << 22) -> np.ndarray:
    """(A, B) int64 number of set bits that each bitset of ``bits_a`` shares with each of ``bits_b``.

    Rows of ``a`` are taken a block at a time, so that no more than about ``chunk_cells`` words
    are held at once.

    >>> common_counts(np.array([[0b1011]], np.uint64), np.array([[0b0011], [0b1000]], np.uint64)).tolist()
    [[2, 1]]
    """
    n_a, n_b, words = bits_a.shape[0], bits_b.shape[0], bits_a.shape[1]
    out = np.zeros((n_a, n_b), dtype=np.int64)
    step = max(1, chunk_cells // max(1, n_b * words))
    for lo in range(0, n_a, step):
        both = bits_a[lo:lo + step, None, :] & bits_b[None, :, :]
        out[lo:lo + step] = np.bitwise_count(both).sum(axis=2, dtype=np.int64)
    return out
