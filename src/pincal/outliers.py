"""Gross errors (a lost reflector, a mistyped row) found by a robust residual test.

Each sweep or pose point is compared with the circle point model's
prediction at its readings, each base point with the base plane. The noise
scale is estimated robustly (medians, so a few gross errors do not inflate
it) and a point is an outlier when its residual exceeds ``THRESHOLD`` times
that scale. With ±e uniform or σ Gaussian noise per coordinate, clean points
stay below 3σ (uniform: at most √3 e = 3σ) and below 5σ with probability
1 - 1.5e-5 (Gaussian, 3D), so ``THRESHOLD = 6`` rejects nothing clean in
practice and catches errors of ~10σ and more.
"""

from __future__ import annotations

import numpy as np

from .identify import Calibration
from .measurements import BASE

__all__ = ["THRESHOLD", "find_outliers", "residual_scores"]

#: A point is an outlier beyond this many robust noise scales.
THRESHOLD = 6.0
#: Median of the chi distribution with 3 degrees of freedom.
_CHI3_MEDIAN = 1.5381722544550522
#: Residuals below this [m] are never outliers (a floor for noise-free data).
_FLOOR = 1e-9


def residual_scores(cal: Calibration) -> np.ndarray:
    """(N,) residual of each row over its robust noise scale (dimensionless)."""
    meas = cal.measurements
    scores = np.zeros(len(meas))
    moving = np.flatnonzero(meas.kind != BASE)
    if len(moving):
        r = np.linalg.norm(cal.predict_device(meas.q[moving]) - meas.points[moving], axis=1)
        sigma = max(np.median(r) / _CHI3_MEDIAN, _FLOOR)
        scores[moving] = r / sigma
    base = meas.base_rows()
    if len(base):
        d = np.abs(cal.base_residuals)
        sigma = max(1.4826 * np.median(d), _FLOOR)
        scores[base] = d / sigma
    return scores


def find_outliers(cal: Calibration, threshold: float = THRESHOLD) -> np.ndarray:
    """Row indices (into ``cal.measurements``) whose score exceeds ``threshold``."""
    return np.flatnonzero(residual_scores(cal) > threshold)
