"""Gross errors (a lost reflector, a mistyped row) found by a robust residual test.

Each sweep and target is fitted with the joint-aware circle model
``p_k = c + cos(q_k) A + sin(q_k) B`` (linear least squares), or, for a
sweep recorded as points only, with a plane and a circle in it (its
residuals are the distances to that circle); each base set with a plane. The noise scale σ is
estimated robustly from all residuals at
once (a median, so a few gross errors do not inflate it); the point with the
largest residual is removed while that residual exceeds ``THRESHOLD`` σ, and
its sweep refitted (one at a time, so that one gross error cannot hide
another by dragging the fit; a sweep's fit is held as its moments, so a
removal costs O(1) and only the few points that may have become the worst
are evaluated again). With ±e uniform or σ Gaussian noise per
coordinate, a clean 3D residual stays below 3σ (uniform: at most √3 e = 3σ)
and exceeds 5σ with probability 1.5e-5 (Gaussian), so ``THRESHOLD = 6``
rejects nothing clean in practice and catches errors of about 10σ and more.
Pose rows are tested against the identified model afterwards.

With a per-point uncertainty (``Measurements.sigma``) each residual is
compared in units of its own σ: scaled by ``σ_ref / σ_i`` (``σ_ref`` the RMS
of the σ's) before the robust scale and the threshold, so that a point stated
ten times less certain may stray ten times further. The circles and planes are
still fitted unweighted (a start for the test, not the result), and the
removal refits the whole group each time (rare: only outliers trigger it).
"""

from __future__ import annotations

import numpy as np

from ..geometry.circle import fit_circle_algebraic
from ..measurements import POSE, Measurements
from ..util.arrays import distinct, median

__all__ = ["THRESHOLD", "find_outliers", "find_pose_outliers"]

#: A point is an outlier beyond this many robust noise scales.
THRESHOLD = 6.0
#: Median of the chi distribution with 3 degrees of freedom.
_CHI3_MEDIAN = 1.5381722544550522
#: Residuals below this [m] are never outliers (a floor for noise-free data).
_FLOOR = 1e-9
#: At most this share of a sweep's points is removed.
_MAX_SHARE = 0.2


class _RemovableCircleFit:
    """The linear joint-aware circle fit of one sweep, held as its moments so that a point
    can be removed in O(1).

    ``p_k = c + cos(q_k) A + sin(q_k) B`` in the equivalent, better conditioned
    basis ``(1, sin t_k, 1 - cos t_k)``, ``t = q - mid-arc`` (the same span, so
    the same fit and residuals); the normal equations are solved Jacobi-scaled.
    """

    def __init__(self, points: np.ndarray, q: np.ndarray) -> None:
        half = 0.5 * (q.max() - q.min())
        t = q - (q.min() + half)
        self.design = np.column_stack([np.ones_like(t), np.sin(t), 1.0 - np.cos(t)])
        self.points = points
        self.gram = self.design.T @ self.design
        self.cross = self.design.T @ points
        #: Largest design row norm (|row|² = 3 - 2 cos t, |t| ≤ half): a coefficient change ΔC
        #: moves no residual by more than reach·|ΔC|.
        self.reach = float(np.sqrt(3.0 - 2.0 * np.cos(min(half, np.pi))))
        self.coef = self._solve()

    def _solve(self) -> np.ndarray:
        d = 1.0 / np.sqrt(np.diag(self.gram))
        scaled = np.linalg.lstsq(self.gram * np.outer(d, d), d[:, None] * self.cross, rcond=None)[0]
        return d[:, None] * scaled

    def residuals(self, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """3D residual norms [m] of the points ``rows`` (local indices) at the current fit."""
        r = self.points[rows] - self.design[rows] @ self.coef
        return np.sqrt(np.einsum("ij,ij->i", r, r))

    def remove(self, k: int) -> float:
        """Refit without point ``k``; returns a bound on how far any residual moved [m]."""
        f = self.design[k]
        self.gram -= np.outer(f, f)
        self.cross -= np.outer(f, self.points[k])
        coef = self._solve()
        drift = self.reach * float(np.linalg.norm(coef - self.coef))
        self.coef = coef
        return drift


def _circle_residuals(points: np.ndarray) -> np.ndarray:
    """(N,) distances [m] to the plane-and-circle fit of ``points`` (a points-only sweep)."""
    return fit_circle_algebraic(points, None).residuals


def _plane_residuals(points: np.ndarray) -> np.ndarray:
    """(N,) distances to the least-squares plane [m]."""
    centred = points - points.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][2]
    return np.abs(centred @ normal)


def _prune(residual_fn, rows: np.ndarray, sigma: float, threshold: float, minimum: int,
           first: np.ndarray | None = None) -> list[int]:
    """Remove the worst row while its residual exceeds threshold·σ; returns removed rows.

    ``first``: the residuals of all ``rows``, if already known.
    """
    removed: list[int] = []
    keep = rows.copy()
    limit = int(_MAX_SHARE * len(rows))
    r = first
    while len(removed) < limit and len(keep) > minimum:
        if r is None:
            r = residual_fn(keep)
        worst = int(np.argmax(r))
        if r[worst] <= threshold * sigma:
            break
        removed.append(int(keep[worst]))
        keep = np.delete(keep, worst)
        r = None
    return removed


def _prune_sweep(fit: _RemovableCircleFit, rows: np.ndarray, residuals: np.ndarray, sigma: float,
                 threshold: float, minimum: int) -> list[int]:
    """``_prune`` of one sweep (the same rows removed, in the same order) without
    refitting and re-evaluating the whole sweep per removed point.

    Removing a point moves the fit by ``ΔC`` and so every residual by at most
    ``bound = reach·|ΔC|`` (summed over removals). Residuals are kept stale; the
    worst point is among those whose stale residual is within ``2·bound`` of the
    stale maximum, and only those are evaluated exactly. All residuals are
    evaluated again only when the bound no longer narrows the search.
    """
    removed: list[int] = []
    limit = int(_MAX_SHARE * len(rows))
    bar = threshold * sigma
    stale = residuals.copy()  # -inf once removed
    bound, n_kept = 0.0, len(rows)
    while len(removed) < limit and n_kept > minimum:
        top = float(stale.max())
        slack = bound + 1e-12 * top  # rounding of the stale values
        if top + slack <= bar:
            break
        candidates = np.flatnonzero(stale >= top - 2.0 * slack)
        if bound > 0.0 and len(candidates) > max(64, n_kept // 8):
            kept = stale > -np.inf
            stale[kept] = fit.residuals(kept)
            bound = 0.0
            continue
        exact = fit.residuals(candidates)
        k = int(np.argmax(exact))  # the first of equal maxima, as np.argmax over all
        if exact[k] <= bar:
            break
        worst = int(candidates[k])
        removed.append(int(rows[worst]))
        stale[worst] = -np.inf
        n_kept -= 1
        bound += fit.remove(worst)
    return removed


def find_outliers(meas: Measurements, threshold: float = THRESHOLD) -> np.ndarray:
    """Row indices of gross errors among the sweep and base rows, sorted (each against its own σ
    with per-point uncertainties)."""
    if meas.sigma is not None:
        return _find_weighted_outliers(meas, threshold)
    groups = _groups(meas)  # (rows, joint or None for points only), one per sweep and target
    base = meas.base_rows()
    removed: list[int] = []
    if groups:
        fits = [_RemovableCircleFit(*_sweep_data(meas, j, rows)) if j is not None else None for rows, j in groups]
        residuals = [fit.residuals() if fit is not None else _circle_residuals(meas.points[rows])
                     for fit, (rows, _) in zip(fits, groups)]
        sigma = max(median(np.concatenate(residuals)) / _CHI3_MEDIAN, _FLOOR)
        for (rows, _), fit, res in zip(groups, fits, residuals):
            if fit is not None:
                removed += _prune_sweep(fit, rows, res, sigma, threshold, minimum=4)
            else:
                removed += _prune(lambda k: _circle_residuals(meas.points[k]), rows, sigma, threshold,
                                  minimum=4, first=res)
    if len(base) > 4:
        first = _plane_residuals(meas.points[base])
        sigma = max(1.4826 * median(first), _FLOOR)
        removed += _prune(lambda k: _plane_residuals(meas.points[k]), base, sigma, threshold, minimum=3,
                          first=first)
    return np.array(sorted(removed), dtype=int)


def _groups(meas: Measurements) -> list[tuple[np.ndarray, int | None]]:
    """(rows, swept joint or None for points only) of each sweep and target with more than 4 points."""
    groups = []
    for s in range(meas.n_sweeps):
        rows_s = meas.rows_of_sweep(s)
        j = int(meas.kind[rows_s[0]])
        for t in distinct(meas.target[rows_s]):
            rows = rows_s[meas.target[rows_s] == t]
            if len(rows) > 4:
                groups.append((rows, None if np.isnan(meas.q[rows[0], j]) else j))
    return groups


def _find_weighted_outliers(meas: Measurements, threshold: float) -> np.ndarray:
    """``find_outliers`` with each residual scaled by ``σ_ref / σ_i`` (per-point uncertainties)."""
    scale = np.sqrt(np.mean(meas.sigma**2)) / meas.sigma

    def residual_fn(j: int | None):
        if j is None:
            return lambda k: _circle_residuals(meas.points[k]) * scale[k]
        return lambda k: _RemovableCircleFit(*_sweep_data(meas, j, k)).residuals() * scale[k]

    groups = _groups(meas)
    removed: list[int] = []
    if groups:
        residuals = [residual_fn(j)(rows) for rows, j in groups]
        sigma = max(median(np.concatenate(residuals)) / _CHI3_MEDIAN, _FLOOR)
        for (rows, j), res in zip(groups, residuals):
            removed += _prune(residual_fn(j), rows, sigma, threshold, minimum=4, first=res)
    base = meas.base_rows()
    if len(base) > 4:
        first = _plane_residuals(meas.points[base]) * scale[base]
        sigma = max(1.4826 * median(first), _FLOOR)
        removed += _prune(lambda k: _plane_residuals(meas.points[k]) * scale[k], base, sigma, threshold, minimum=3,
                          first=first)
    return np.array(sorted(removed), dtype=int)


def _sweep_data(meas: Measurements, j: int, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Compact copies of the points (N, 3) and swept readings (N,) of the sweep ``rows``."""
    if rows[-1] - rows[0] + 1 == len(rows):  # one run of rows: a slice, no index array
        rows = slice(rows[0], rows[-1] + 1)
    return np.ascontiguousarray(meas.points[rows]), np.ascontiguousarray(meas.q[rows, j])


def find_pose_outliers(meas: Measurements, predicted: np.ndarray, threshold: float = THRESHOLD) -> np.ndarray:
    """Row indices of pose rows far from the model's prediction ``predicted`` (N, 3) [m], device frame
    (each against its own σ with per-point uncertainties)."""
    rows = np.flatnonzero(meas.kind == POSE)
    if len(rows) < 5:
        return np.zeros(0, dtype=int)
    r = np.linalg.norm(predicted[rows] - meas.points[rows], axis=1)
    if meas.sigma is not None:
        sigma_rows = meas.sigma[rows]
        r = r * (np.sqrt(np.mean(sigma_rows**2)) / sigma_rows)
    sigma = max(median(r) / _CHI3_MEDIAN, _FLOOR)
    return rows[r > threshold * sigma]

