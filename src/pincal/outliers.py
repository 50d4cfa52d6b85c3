"""Gross errors (a lost reflector, a mistyped row) found by a robust residual test.

Each sweep is fitted with the joint-aware circle model
``p_k = c + cos(q_k) A + sin(q_k) B`` (linear least squares), each base set
with a plane. The noise scale σ is estimated robustly from all residuals at
once (a median, so a few gross errors do not inflate it); the point with the
largest residual is removed while that residual exceeds ``THRESHOLD`` σ, and
its sweep refitted (one at a time, so that one gross error cannot hide
another by dragging the fit). With ±e uniform or σ Gaussian noise per
coordinate, a clean 3D residual stays below 3σ (uniform: at most √3 e = 3σ)
and exceeds 5σ with probability 1.5e-5 (Gaussian), so ``THRESHOLD = 6``
rejects nothing clean in practice and catches errors of about 10σ and more.
Pose rows are tested against the identified model afterwards.
"""

from __future__ import annotations

import numpy as np

from .measurements import POSE, Measurements

__all__ = ["THRESHOLD", "find_outliers", "find_pose_outliers"]

#: A point is an outlier beyond this many robust noise scales.
THRESHOLD = 6.0
#: Median of the chi distribution with 3 degrees of freedom.
_CHI3_MEDIAN = 1.5381722544550522
#: Residuals below this [m] are never outliers (a floor for noise-free data).
_FLOOR = 1e-9
#: At most this share of a sweep's points is removed.
_MAX_SHARE = 0.2


def _sweep_residuals(points: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(N,) 3D residual norms of the linear joint-aware circle fit [m]."""
    design = np.column_stack([np.ones_like(q), np.cos(q), np.sin(q)])
    coef, *_ = np.linalg.lstsq(design, points, rcond=None)
    return np.linalg.norm(points - design @ coef, axis=1)


def _plane_residuals(points: np.ndarray) -> np.ndarray:
    """(N,) distances to the least-squares plane [m]."""
    centred = points - points.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][2]
    return np.abs(centred @ normal)


def _prune(residual_fn, rows: np.ndarray, sigma: float, threshold: float, minimum: int) -> list[int]:
    """Remove the worst row while its residual exceeds threshold·σ; returns removed rows."""
    removed: list[int] = []
    keep = rows.copy()
    limit = int(_MAX_SHARE * len(rows))
    while len(removed) < limit and len(keep) > minimum:
        r = residual_fn(keep)
        worst = int(np.argmax(r))
        if r[worst] <= threshold * sigma:
            break
        removed.append(int(keep[worst]))
        keep = np.delete(keep, worst)
    return removed


def find_outliers(meas: Measurements, threshold: float = THRESHOLD) -> np.ndarray:
    """Row indices of gross errors among the sweep and base rows, sorted."""
    sweeps = [meas.sweep_rows(j) for j in range(meas.n_joints)]
    sweeps = [rows for rows in sweeps if len(rows) > 4]
    base = meas.base_rows()
    removed: list[int] = []
    if sweeps:
        all_res = np.concatenate([_sweep_residuals(meas.points[r], meas.q[r, j]) for j, r in
                                  ((int(meas.kind[r[0]]), r) for r in sweeps)])
        sigma = max(np.median(all_res) / _CHI3_MEDIAN, _FLOOR)
        for rows in sweeps:
            j = int(meas.kind[rows[0]])
            removed += _prune(lambda k, j=j: _sweep_residuals(meas.points[k], meas.q[k, j]),
                              rows, sigma, threshold, minimum=4)
    if len(base) > 4:
        sigma = max(1.4826 * np.median(_plane_residuals(meas.points[base])), _FLOOR)
        removed += _prune(lambda k: _plane_residuals(meas.points[k]), base, sigma, threshold, minimum=3)
    return np.array(sorted(removed), dtype=int)


def find_pose_outliers(meas: Measurements, predicted: np.ndarray, threshold: float = THRESHOLD) -> np.ndarray:
    """Row indices of pose rows far from the model's prediction ``predicted`` (N, 3) [m], device frame."""
    rows = np.flatnonzero(meas.kind == POSE)
    if len(rows) < 5:
        return np.zeros(0, dtype=int)
    r = np.linalg.norm(predicted[rows] - meas.points[rows], axis=1)
    sigma = max(np.median(r) / _CHI3_MEDIAN, _FLOOR)
    return rows[r > threshold * sigma]

