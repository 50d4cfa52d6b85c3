"""The accuracy benchmark's small helpers: errors over poses, their aggregates over seeds, and
numbers formatted for its tables (``benchmarks/accuracy.py``)."""

from __future__ import annotations

import numpy as np


def errors(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    e = np.linalg.norm(a - b, axis=1)
    return float(np.sqrt(np.mean(e**2))), float(e.max())


def aggregate(runs, field):
    values = np.array([getattr(r, field) for r in runs])
    return float(np.sqrt(np.mean(values[:, 0] ** 2))), float(np.mean(values[:, 1]))


def own_ratio(runs) -> float:
    """(c)/(d): each seed's RMS error over its own prediction, root mean square over seeds
    (1 when the prediction is right: E[rms²] is the predicted rms²)."""
    return float(np.sqrt(np.mean([(r.pincal[0] / r.predicted[0]) ** 2 for r in runs])))


def mm(value: float, width: int) -> str:
    """``value`` [m] in mm, four decimals (one from 100 mm: a failed case stays readable)."""
    millimetres = value * 1e3
    return f"{millimetres:>{width}.4f}" if abs(millimetres) < 100 else f" {millimetres:>{width - 1}.1f}"


def ratio(value: float, width: int, decimals: int) -> str:
    return f"{value:>{width}.{decimals}f}" if abs(value) < 10 else f" {value:>{width - 1}.1f}"
