"""What validation prints and writes: the held-out table and its JSON, the cross-validation's.

SI units in JSON (``*_m``); millimetres only in the printed tables.
"""

from __future__ import annotations

import numpy as np

from ..exports.urdf import MEASURED_POINT
from .cross_validation import CrossValidation
from .heldout import Validation
from .statistics import ErrorStatistics, ModelErrors

__all__ = ["cross_validation_dict", "cross_validation_table", "validation_dict", "validation_table"]

_COLUMNS = ("N", "RMS", "mean", "p95", "max")


def _cells(stats: ErrorStatistics) -> str:
    return f"{stats.n:>8}" + "".join(f"{v * 1e3:>10.4f}" for v in (stats.rms, stats.mean, stats.p95, stats.max))


def _ratio_cells(nominal: ErrorStatistics, calibrated: ErrorStatistics) -> str:
    values = (nominal.rms, nominal.mean, nominal.p95, nominal.max)
    over = (calibrated.rms, calibrated.mean, calibrated.p95, calibrated.max)
    return f"{'':>8}" + "".join(f"{a / b:>10.4g}" if b > 0 else f"{'inf':>10}" for a, b in zip(values, over))


def validation_table(v: Validation) -> str:
    """The printed report of a validation: per target (when named) and overall, calibrated and
    nominal, in mm, and the nominal over calibrated ratio; the base plane; what was left out."""
    named = v.calibrated.per_target.keys() != {""}
    groups = [("", v.calibrated.overall, v.nominal.overall if v.nominal else None)]
    if named:
        groups += [(name, stats, v.nominal.per_target[name] if v.nominal else None)
                   for name, stats in v.calibrated.per_target.items()]
    width = 22 + (max(len(n) for n, _, _ in groups) + 1 if named else 0)
    lines = [f"pincal validate: {v.result} on {v.source}: {v.calibrated.overall.n} row(s) predicted",
             f"{'position error [mm]':<{width}}" + "".join(f"{c:>{8 if c == 'N' else 10}}" for c in _COLUMNS)]
    for name, calibrated, nominal in groups:
        suffix = f" {name}" if name else ""
        lines.append(f"{'calibrated' + suffix:<{width}}" + _cells(calibrated))
        if nominal is not None:
            lines.append(f"{'nominal' + suffix:<{width}}" + _cells(nominal))
            lines.append(f"{'nominal / calibrated' + suffix:<{width}}" + _ratio_cells(nominal, calibrated))
    if v.nominal is None:
        lines.append(f"nominal: {v.nominal_note}")
    if v.base_plane is not None:
        b = v.base_plane
        lines.append(f"base rows: {b.n}, distance to the identified base plane: RMS {b.rms * 1e3:.4f} mm, "
                     f"mean {b.mean * 1e3:.4f} mm, p95 {b.p95 * 1e3:.4f} mm, max {b.max * 1e3:.4f} mm")
    for entry in v.left_out:
        lines.append(f"left out: {entry}")
    return "\n".join(lines)


def _model_dict(errors: ModelErrors) -> dict:
    return {**errors.overall.as_dict(),
            "per_target": {name or MEASURED_POINT: s.as_dict() for name, s in errors.per_target.items()}}


def validation_dict(v: Validation) -> dict:
    """``{"calibrated": {"n", "rms_m", "mean_m", "p95_m", "max_m", "per_target": {NAME: {...}}},
    "nominal": {...} or None, ...}``: what ``pincal validate --json`` writes (SI units)."""
    ratio = v.ratio
    return {
        "result": str(v.result),
        "heldout": v.source,
        "position_error": "|measured - predicted| per row, device frame [m]",
        "calibrated": _model_dict(v.calibrated),
        "nominal": None if v.nominal is None else _model_dict(v.nominal),
        "nominal_note": v.nominal_note or None,
        "ratio_rms": None if ratio is None else {
            "overall": _json(ratio[""]), "per_target": {n: _json(r) for n, r in ratio.items() if n}},
        "base_plane": None if v.base_plane is None else {
            **v.base_plane.as_dict(), "about": "|distance| of the base rows to the identified base plane [m]"},
        "left_out": list(v.left_out),
    }


def _mm(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1e3:.4f}"


def _ratio(value: float | None) -> str:
    return "n/a" if value is None or not np.isfinite(value) else f"{value:.3f}"


def cross_validation_table(cv: CrossValidation) -> str:
    """The printed cross-validation: per fold and overall, held-out and predicted RMS (mm) and
    their ratio; the main run's predicted error there; the finding when the ratio is too high."""
    lines = [f"cross-validation: {cv.folding}",
             f"{'fold':<6}{'rows':>8}{'configs':>9}{'held-out RMS [mm]':>19}{'predicted [mm]':>16}{'ratio':>8}"]
    for i, f in enumerate(cv.folds, 1):
        predicted = f.predicted_rms
        ratio = None if predicted is None else f.rms / predicted
        lines.append(f"{i:<6}{len(f.rows):>8}{f.configurations:>9}{_mm(f.rms):>19}{_mm(predicted):>16}"
                     f"{_ratio(ratio):>8}")
        lines += [f"      fold {i} warned: {w}" for w in f.warnings]
    rows = sum(len(f.rows) for f in cv.folds)
    configs = sum(f.configurations for f in cv.folds)
    lines.append(f"{'all':<6}{rows:>8}{configs:>9}{_mm(cv.rms):>19}{_mm(cv.predicted_rms):>16}{_ratio(cv.ratio):>8}")
    lines.append("predicted: each fold's own model's expectation of its held-out error (device noise and model "
                 "error, device frame)")
    if any(f.sigma_source == "residuals" for f in cv.folds):
        lines.append("noise σ from each fold's residuals: errors the model cannot describe partly hide in it; "
                     "the device's stated noise (--noise) judges the held-out error against the device alone")
    if cv.excluded:
        lines.append(f"not predicted: {cv.excluded} row(s) the main run rejected as outliers")
    if cv.main_predicted_rms is not None:
        lines.append(f"calibrated robot: main run's predicted error at these configurations RMS "
                     f"{_mm(cv.main_predicted_rms)} mm (base frame, without device noise); cross-validated, "
                     f"device noise removed: {_mm(cv.model_error_rms)} mm (device frame)")
    if cv.note:
        lines.append(f"NOTE: {cv.note}")
    return "\n".join(lines)


def cross_validation_dict(cv: CrossValidation) -> dict:
    """``report.json``'s ``cross_validation`` (SI units)."""
    folds = []
    for f in cv.folds:
        predicted = f.predicted_rms
        folds.append({
            "rows": int(len(f.rows)), "configurations": int(f.configurations), "rms_m": _json(f.rms),
            "predicted_rms_m": _json(predicted), "ratio": _json(None if predicted is None else f.rms / predicted),
            "noise_sigma_m": f.sigma, "noise_sigma_source": f.sigma_source,
            "sweeps_held_out_whole": list(f.whole_sweeps), "warnings": list(f.warnings),
        })
    return {
        "k": cv.k,
        "folding": cv.folding,
        "rows": int(sum(len(f.rows) for f in cv.folds)),
        "rms_m": cv.rms,
        "predicted_rms_m": _json(cv.predicted_rms),
        "ratio": _json(cv.ratio),
        "model_error_rms_m": _json(cv.model_error_rms),
        "main_predicted_rms_m": _json(cv.main_predicted_rms),
        "excluded_outlier_rows": cv.excluded,
        "unmodelled_errors": cv.unmodelled,
        "note": cv.note,
        "about": "rms_m: held-out rows predicted by the model of the folds that did not see them (device noise "
        "included); predicted_rms_m: what those models expected (noise and model error); ratio near 1: the model "
        "describes the data; main_predicted_rms_m: the main run's predicted error at those configurations (base "
        "frame, no device noise), beside model_error_rms_m (the cross-validated error less the device noise)",
        "folds": folds,
    }


def _json(value: float | None) -> float | None:
    return None if value is None or not np.isfinite(value) else float(value)
