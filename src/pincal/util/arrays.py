"""Small array helpers, one copy each."""

from __future__ import annotations

import numpy as np

__all__ = ["distinct", "median", "rows_by_value"]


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


def rows_by_value(values, skip: int | None = None) -> dict[int, slice | np.ndarray]:
    """The rows of each value of the (N,) integer ``values`` (``skip`` left out), ascending.

    A slice where every value's rows are one run (as files hold them: one pass),
    else index arrays from one stable sort (a radix sort where the values fit 16 bits).
    """
    values = np.asarray(values)
    if values.size == 0:
        return {}
    cuts = np.flatnonzero(values[1:] != values[:-1]) + 1
    starts, stops = np.concatenate(([0], cuts)), np.concatenate((cuts, [values.size]))
    heads = values[starts]
    keep = heads != skip if skip is not None else np.ones(heads.size, dtype=bool)
    present = distinct(heads[keep])
    if present.size == np.count_nonzero(keep):
        return {int(v): slice(int(a), int(b)) for v, a, b in zip(heads[keep], starts[keep], stops[keep])}
    small = -(2**15) <= values.min() and values.max() < 2**15
    order = np.argsort(values.astype(np.int16) if small else values, kind="stable")
    ordered = values[order]
    lo, hi = np.searchsorted(ordered, present, "left"), np.searchsorted(ordered, present, "right")
    return {int(v): order[a:b] for v, a, b in zip(present.tolist(), lo, hi)}
