"""Position errors summed up: N, RMS, mean, 95th percentile and max, overall and per target.

An error here is the length ``|measured - predicted|`` of one row's position error [m] (device
frame). The 95th percentile interpolates linearly between the sorted errors (numpy's default).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ErrorStatistics", "ModelErrors", "error_statistics", "model_errors"]


@dataclass(frozen=True)
class ErrorStatistics:
    """What a set of position errors amounts to.

    Attributes:
        n: How many errors.
        rms: Root mean square [m].
        mean: Mean [m].
        p95: 95th percentile [m].
        max: Largest [m].
    """

    n: int
    rms: float
    mean: float
    p95: float
    max: float

    def as_dict(self) -> dict:
        """``{"n", "rms_m", "mean_m", "p95_m", "max_m"}`` (SI units)."""
        return {"n": self.n, "rms_m": self.rms, "mean_m": self.mean, "p95_m": self.p95, "max_m": self.max}


def error_statistics(errors: np.ndarray) -> ErrorStatistics:
    """The statistics of ``errors`` (N,) [m], N > 0.

    Raises:
        ValueError: no errors, or one that is negative or not finite.
    """
    errors = np.asarray(errors, dtype=float).ravel()
    if errors.size == 0 or not np.isfinite(errors).all() or (errors < 0).any():
        raise ValueError("error statistics need one or more finite, non-negative errors")
    return ErrorStatistics(int(errors.size), float(np.sqrt(np.mean(errors**2))), float(np.mean(errors)),
                           float(np.percentile(errors, 95)), float(np.max(errors)))


@dataclass(frozen=True, eq=False)
class ModelErrors:
    """The position errors of one model at the rows predicted.

    Attributes:
        errors: (N,) ``|measured - predicted|`` per row [m].
        target: (N,) each row's target, an index into ``target_names``.
        target_names: (T,) the targets' names (``""``: the one unnamed target).
        overall: The statistics of every row.
        per_target: {name: statistics of its rows}, for each target with rows, in ``target_names`` order.
    """

    errors: np.ndarray
    target: np.ndarray
    target_names: tuple[str, ...]
    overall: ErrorStatistics
    per_target: dict[str, ErrorStatistics]


def model_errors(errors: np.ndarray, target: np.ndarray, target_names: tuple[str, ...]) -> ModelErrors:
    """The errors (N,) [m] of rows of targets ``target`` (N,) (indices into ``target_names``), summed up."""
    errors = np.asarray(errors, dtype=float)
    target = np.asarray(target, dtype=int)
    per_target = {name: error_statistics(errors[target == t]) for t, name in enumerate(target_names)
                  if (target == t).any()}
    return ModelErrors(errors, target, tuple(target_names), error_statistics(errors), per_target)
