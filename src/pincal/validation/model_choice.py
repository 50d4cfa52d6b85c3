"""``--joint-errors auto``: the joint error model chosen by cross-validation.

Every candidate (``robot.joint_errors.AUTO_CANDIDATES``: none, compliance, harmonics, both) is
calibrated and K-fold cross-validated on the same folds (``cross_validation``). Its held-out RMS
``r`` has a standard error ``se = std(e²) / (2 r √E)`` over its E held-out rows (the delta method on
the mean of e²). The candidate with the lowest ``r`` is the best; the one chosen is the simplest
whose ``r`` is within one standard error of the best's (the one-standard-error rule): a larger
model must beat a simpler one by more than the noise of the comparison to be kept. A candidate
whose calibration or folds fail is listed with why and not chosen.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import PincalError
from ..identification.calibration import Calibration
from ..measurements import Measurements
from ..robot.joint_errors import AUTO_CANDIDATES, JointErrorTerms
from .cross_validation import CrossValidation, cross_validate

__all__ = ["Candidate", "ModelChoice", "choose_joint_errors", "model_choice_dict", "model_choice_table"]


@dataclass(frozen=True, eq=False)
class Candidate:
    """One candidate joint error model and how it cross-validated.

    Attributes:
        terms: Its terms.
        parameters: Free parameters of its main calibration (0 when it failed).
        rms: Cross-validated RMS position error [m] (``nan`` when it failed).
        se: Its standard error [m].
        failed: Why it could not be calibrated or cross-validated (empty when it was).
        main: Its calibration of every row, or ``None``.
        cross_validation: Its cross-validation, or ``None``.
    """

    terms: JointErrorTerms
    parameters: int
    rms: float
    se: float
    failed: str = ""
    main: Calibration | None = None
    cross_validation: CrossValidation | None = None


@dataclass(frozen=True, eq=False)
class ModelChoice:
    """The candidates, in order (simplest first), and the one chosen."""

    candidates: tuple[Candidate, ...]
    chosen: int
    folds: int

    @property
    def best(self) -> Candidate:
        return self.candidates[self.chosen]


def _standard_error(errors: np.ndarray) -> tuple[float, float]:
    squared = np.asarray(errors, dtype=float) ** 2
    rms = float(np.sqrt(squared.mean()))
    return rms, float(squared.std(ddof=1) / (2 * rms * np.sqrt(len(squared)))) if rms > 0 else 0.0


def choose_joint_errors(meas: Measurements, calibrate_with: Callable[[JointErrorTerms], Callable], k: int,
                        candidates: tuple[JointErrorTerms, ...] = AUTO_CANDIDATES, seed: int = 0) -> ModelChoice:
    """Cross-validate every candidate on ``meas`` and choose (module docstring).

    Args:
        meas: The measurements.
        calibrate_with: terms -> the main run's calibration with them (``meas -> Calibration``).
        k: Folds, 2 or more.
        candidates: Simplest first.
        seed: Seed of the pose configurations' deal (the same folds for every candidate).

    Raises:
        PincalError: no candidate could be cross-validated (the first one's reason).
    """
    out = []
    for terms in candidates:
        calibrate = calibrate_with(terms)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                main = calibrate(meas)
            cv = cross_validate(meas, calibrate, k, main=main, seed=seed)
        except (PincalError, ValueError) as exc:
            out.append(Candidate(terms, 0, float("nan"), float("nan"), str(exc)))
            continue
        rms, se = _standard_error(cv.errors)
        free = int(main.refinement.fit.free.sum()) if main.refinement is not None else 0
        out.append(Candidate(terms, free, rms, se, "", main, cv))
    ok = [i for i, c in enumerate(out) if not c.failed]
    if not ok:
        raise PincalError(f"--joint-errors auto: no candidate could be cross-validated ({out[0].failed})")
    best = min(ok, key=lambda i: out[i].rms)
    chosen = next(i for i in ok if out[i].rms <= out[best].rms + out[best].se)
    return ModelChoice(tuple(out), chosen, k)


def model_choice_table(choice: ModelChoice) -> str:
    """The candidates as printed: terms, parameters, cross-validated RMS ± se [mm], the one chosen marked."""
    lines = [f"joint errors, chosen by {choice.folds}-fold cross-validation (the simplest within one standard "
             "error of the best):", f"  {'terms':<24} {'params':>6} {'CV RMS [mm]':>12} {'± se':>8}"]
    for i, c in enumerate(choice.candidates):
        mark = "  <- chosen" if i == choice.chosen else ""
        if c.failed:
            lines.append(f"  {str(c.terms):<24} {'':>6} {'failed':>12}           {c.failed}")
        else:
            lines.append(f"  {str(c.terms):<24} {c.parameters:>6} {c.rms * 1e3:>12.4f} {c.se * 1e3:>8.4f}{mark}")
    return "\n".join(lines)


def model_choice_dict(choice: ModelChoice) -> dict:
    """``report.json``'s ``joint_errors_choice``: the rule, each candidate, the one chosen [m]."""
    return {
        "about": f"{choice.folds}-fold cross-validation by configuration; the simplest candidate within one "
                 "standard error of the lowest cross-validated RMS is chosen",
        "chosen": str(choice.best.terms),
        "candidates": [{"terms": str(c.terms), "parameters": c.parameters,
                        "cv_rms_m": None if c.failed else c.rms, "cv_rms_se_m": None if c.failed else c.se,
                        **({"failed": c.failed} if c.failed else {})} for c in choice.candidates],
    }
