"""Small array helpers, one copy each."""

from __future__ import annotations

import numpy as np

__all__ = ["distinct", "median"]


def distinct(values) -> np.ndarray:
    """The sorted distinct values of ``values`` (any shape, flattened): ``np.unique`` without
    its first call's import of ``numpy.ma`` (about 17 ms of a command's start-up)."""
    flat = np.sort(np.asarray(values).ravel())
    if flat.size == 0:
        return flat
    keep = np.empty(flat.size, dtype=bool)
    keep[0] = True
    np.not_equal(flat[1:], flat[:-1], out=keep[1:])
    return flat[keep]


def median(values) -> float:
    """The median of ``values`` (any shape, flattened; NaN if empty or holding a NaN):
    ``np.median`` without its first call's import of ``numpy.ma``."""
    flat = np.asarray(values, dtype=float).ravel()
    if flat.size == 0 or np.isnan(flat).any():
        return float("nan")
    half = flat.size // 2
    if flat.size % 2:
        return float(np.partition(flat, half)[half])
    low, high = np.partition(flat, (half - 1, half))[half - 1:half + 1]
    return float((low + high) / 2)
