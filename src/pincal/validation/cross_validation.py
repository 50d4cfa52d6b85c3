"""K-fold cross-validation of a whole calibration: the honest accuracy figure on real data.

A calibration's own figures, its residuals and its predicted error, are exactly what a real arm's
unmodelled errors make optimistic. Here the rows are dealt into K folds; each fold's rows are held
out, the rest calibrated by the same ``calibrate`` call as the main run (the caller passes it, so
the options are the same by construction), and the held-out rows predicted by that fold's own
model and registration: nothing of them is used to fit what predicts them.

Folds go by configuration: the rows of one configuration (identical readings, one sweep or the
poses: every target measured there) are in one fold.

- Pose configurations are dealt at random (``seed``), each to the fold holding the fewest rows.
- A sweep is held out whole when its joint has another sweep to stand in for it (its sweeps are
  dealt to different folds, or a points-only sweep of the joint stays in every fold). A joint's
  only sweep cannot be held out whole: its joint would have no data left (or only what a few
  poses say), and the fold would test another, weaker model than the one calibrated. Its
  configurations in reading order are cut into K arcs instead, arc c in fold (c + s) mod K for
  sweep s, so that every fold keeps (K-1)/K of every sweep and holds out a stretch of new readings.
- Points-only sweep rows and base rows are in every fold's training: no model predicts them.
- Rows the main run rejected as gross outliers are not predicted (they are not points of the arm).

Each held-out row ``i`` of fold ``k`` is expected, by fold k's own refinement, to miss by
``3 σ_k² + tr(J_i C_k J_iᵀ)`` squared on average: the device noise (σ_k per coordinate, stated or
from the fold's residuals) and the fold model's error there in the device frame (its covariance
``C_k``, its point Jacobian ``J_i``). The cross-validated RMS over the predicted RMS is near 1 when
the model describes the data; more than ``UNMODELLED_RATIO`` says the data hold errors the model
does not describe. The main run's own predicted error at the same configurations (base frame,
noise-free, as the refinement prints it) is reported beside.

The folds run one after the other: each calibration already runs on every core where it is
parallel (the reader's checks, a big file's pose rows), and the warnings a calibration records
are the process's, which threads would mix up.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import PincalError
from ..identification.calibration import Calibration
from ..measurements import Measurements
from .folds import CrossValidationError, configuration_ids, fold_assignment
from .heldout import predictable_rows

__all__ = ["UNMODELLED_RATIO", "CrossValidation", "CrossValidationError", "Fold", "cross_validate"]

#: Cross-validated over predicted RMS above this: the data hold errors the model does not describe.
UNMODELLED_RATIO = 1.3
#: Rows per block of the expected errors' Jacobians.
_BLOCK_ROWS = 20000
#: The main run's predicted error is taken at this many of the held-out rows at most, evenly spread.
_MAIN_PREDICTED_ROWS = 1000


@dataclass(frozen=True, eq=False)
class Fold:
    """One fold: its held-out rows and how its own model predicted them.

    Attributes:
        rows: (E,) the rows predicted (held out, every reading known, not rejected by the main run).
        configurations: Configurations among them.
        errors: (E,) ``|measured - predicted|`` [m] (device frame).
        expected: (E,) each row's expected squared error [m²] (noise and model error), or ``None``
            without the refinement.
        sigma: The fold's noise σ per coordinate [m], or ``None`` without the refinement.
        sigma_source: ``"stated"`` or ``"residuals"`` (``ModelFit.sigma_source``), or ``None``.
        whole_sweeps: The sweeps held out whole, by their joint's name.
        warnings: What the fold's calibration warned of.
    """

    rows: np.ndarray
    configurations: int
    errors: np.ndarray
    expected: np.ndarray | None
    sigma: float | None
    sigma_source: str | None
    whole_sweeps: tuple[str, ...]
    warnings: tuple[str, ...]

    @property
    def rms(self) -> float:
        """RMS held-out error [m] (NaN for a fold left with no row to predict)."""
        return float(np.sqrt(np.mean(self.errors**2))) if len(self.errors) else float("nan")

    @property
    def predicted_rms(self) -> float | None:
        """RMS error the fold's model expects of its held-out rows [m]."""
        if self.expected is None:
            return None
        return float(np.sqrt(np.mean(self.expected))) if len(self.expected) else float("nan")


@dataclass(frozen=True, eq=False)
class CrossValidation:
    """The folds of a cross-validation and what they add up to.

    Attributes:
        k: Number of folds.
        folding: How the rows were dealt into folds, in words.
        folds: (k,) the folds.
        main_predicted_rms: The main run's predicted RMS error at the predicted rows' configurations
            [m] (base frame, device noise not included), or ``None`` without the refinement.
        excluded: Rows not predicted because the main run rejected them as outliers.
    """

    k: int
    folding: str
    folds: tuple[Fold, ...]
    main_predicted_rms: float | None
    excluded: int

    @property
    def errors(self) -> np.ndarray:
        """(E,) every held-out row's error [m], fold after fold."""
        return np.concatenate([f.errors for f in self.folds])

    @property
    def rms(self) -> float:
        """The cross-validated RMS error [m]: the honest accuracy figure, device noise included."""
        return float(np.sqrt(np.mean(self.errors**2)))

    @property
    def predicted_rms(self) -> float | None:
        """The RMS error the folds' models expected of their held-out rows [m]."""
        if any(f.expected is None for f in self.folds):
            return None
        return float(np.sqrt(np.mean(np.concatenate([f.expected for f in self.folds]))))

    @property
    def ratio(self) -> float | None:
        """Cross-validated over predicted RMS (about 1 when the model describes the data)."""
        predicted = self.predicted_rms
        return None if predicted is None or not np.isfinite(predicted) else self.rms / predicted

    @property
    def model_error_rms(self) -> float | None:
        """The cross-validated RMS error less the device noise, ``sqrt(rms² - mean 3σ²)`` [m]: the
        error of the calibrated robot itself, comparable with ``main_predicted_rms``."""
        if any(f.sigma is None for f in self.folds):
            return None
        noise = np.concatenate([np.full(len(f.errors), 3 * f.sigma**2) for f in self.folds])
        return float(np.sqrt(max(0.0, self.rms**2 - float(np.mean(noise)))))

    @property
    def unmodelled(self) -> bool:
        """Whether the cross-validated error exceeds the prediction by more than 30 %."""
        return self.ratio is not None and self.ratio > UNMODELLED_RATIO

    @property
    def note(self) -> str | None:
        """The finding, in words, when the data hold errors the model does not describe."""
        if not self.unmodelled:
            return None
        return (f"the cross-validated error is {self.ratio:.2f} x the predicted one (more than "
                f"{(UNMODELLED_RATIO - 1) * 100:.0f} % above): the data hold errors the model does not describe "
                "(joint-angle errors that repeat with the joint's turn, elasticity, backlash, thermal drift or the "
                "device's own); the calibration's predicted accuracy is optimistic")


def cross_validate(meas: Measurements, calibrate: Callable[[Measurements], Calibration], k: int,
                   main: Calibration | None = None, seed: int = 0) -> CrossValidation:
    """K-fold cross-validation of ``calibrate`` on ``meas`` (the module docstring says how).

    Args:
        meas: The measurements, as the main run was given them.
        calibrate: The main run's calibration, ``meas -> Calibration`` (e.g. ``functools.partial(
            pipeline.calibrate, robot=robot, **options)``): each fold is calibrated by it.
        k: Number of folds, 2 or more.
        main: The main run's result: its rejected outliers are not predicted, and its predicted
            error at the held-out configurations (at most 1000 of them, evenly spread) is reported beside.
        seed: Seed of the pose configurations' deal.

    Raises:
        CrossValidationError: ``k`` folds cannot be made (fewer configurations to hold out), or a
            fold's calibration fails or leaves a parameter undetermined that the main run determines.
    """
    fold, whole, folding = fold_assignment(meas, k, seed)
    excluded = _rejected(meas, main)
    predictable = np.zeros(len(meas), dtype=bool)
    predictable[predictable_rows(meas)] = True
    folds = []
    for i in range(k):
        rows = np.flatnonzero((fold == i) & predictable & ~excluded)
        names = tuple(meas.joint_names[meas.sweep_joint(s)] for s in whole if (fold[meas.rows_of_sweep(s)] == i).any())
        folds.append(_run_fold(meas, calibrate, fold == i, rows, names, main, k, i + 1))
    main_predicted = None
    if main is not None and main.refinement is not None:
        evaluated = np.sort(np.concatenate([f.rows for f in folds]))
        spread = evaluated[np.unique(np.linspace(0, len(evaluated) - 1, min(len(evaluated), _MAIN_PREDICTED_ROWS))
                                     .round().astype(int))]
        main_predicted = float(main.refinement.predicted_position_error(meas.q[spread]).rms)
    return CrossValidation(k, folding, tuple(folds), main_predicted, int(excluded.sum()))


def _run_fold(meas: Measurements, calibrate, held: np.ndarray, rows: np.ndarray, whole: tuple[str, ...],
              main: Calibration | None, k: int, number: int) -> Fold:
    """Calibrate without the ``held`` rows; predict ``rows`` by that model."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            cal = calibrate(meas.subset(~held))
        except PincalError as exc:
            raise CrossValidationError(k, number, f"its calibration fails: {exc}") from None
    ref = cal.refinement
    if ref is not None:
        known = set() if main is None or main.refinement is None else {f.name for f in main.refinement.unidentified}
        lost = [f for f in ref.unidentified if f.name not in known]
        if lost:
            raise CrossValidationError(k, number, f"without its held-out rows {lost[0].name} is not determined "
                                       f"({lost[0].reason}): give more folds (each holds out less) or measure more")
    q, target = meas.q[rows], meas.target[rows]
    errors = np.linalg.norm(meas.points[rows] - cal.predict_device(q, target), axis=1)
    configurations = int(configuration_ids(meas, rows).max()) + 1 if len(rows) else 0
    return Fold(rows, configurations, errors, _expected(cal, q, target), None if ref is None else ref.fit.sigma,
                None if ref is None else ref.fit.sigma_source, whole, tuple(str(w.message) for w in caught))


def _expected(cal: Calibration, q: np.ndarray, target: np.ndarray) -> np.ndarray | None:
    """(E,) expected squared error of each row [m²]: 3σ² plus the trace of the model point's
    covariance in the device frame; infinite where an undetermined parameter moves it."""
    ref = cal.refinement
    if ref is None:
        return None
    fit = ref.fit
    out = np.empty(len(q))
    for start in range(0, len(q), _BLOCK_ROWS):
        block = slice(start, start + _BLOCK_ROWS)
        jac = fit.model.point_jacobian(q[block], target[block])[1]  # (B, 3, p)
        free = jac[:, :, fit.free]
        out[block] = np.sum((free @ ref.covariance) * free, axis=(1, 2))
        if ref.unidentified:
            moved = np.abs(jac[:, :, ~fit.free & ~fit.known]).max(axis=(1, 2), initial=0.0) > 0
            out[block][moved] = np.inf
    return out + 3 * fit.sigma**2


def _rejected(meas: Measurements, main: Calibration | None) -> np.ndarray:
    """(N,) the rows the main run rejected as outliers (by file line; none for rows made in memory)."""
    if main is None or not main.rejected_lines or not (meas.source_lines > 0).all():
        return np.zeros(len(meas), dtype=bool)
    return np.isin(meas.source_lines, main.rejected_lines)
