"""Validation of a calibration on points it did not see: held-out files and cross-validation.

``validate_result`` predicts a held-out file by a result folder (``exports.result_dir``) and by
the nominal robot registered to the training rows (``register_nominal``, kept in ``report.json``);
``cross_validate`` runs a whole calibration K times, each fold predicted by the others' model;
``statistics`` sums errors up; ``report`` prints and writes them.
"""

from .cross_validation import UNMODELLED_RATIO, CrossValidation, Fold, cross_validate
from .folds import CrossValidationError, fold_assignment
from .heldout import Validation, check_heldout, check_heldout_header, predictable_rows, validate_result
from .nominal import register_nominal, validation_report
from .report import cross_validation_dict, cross_validation_table, validation_dict, validation_table
from .statistics import ErrorStatistics, ModelErrors, error_statistics, model_errors

__all__ = [
    "UNMODELLED_RATIO",
    "CrossValidation",
    "CrossValidationError",
    "ErrorStatistics",
    "Fold",
    "ModelErrors",
    "Validation",
    "check_heldout",
    "check_heldout_header",
    "cross_validate",
    "cross_validation_dict",
    "cross_validation_table",
    "error_statistics",
    "fold_assignment",
    "model_errors",
    "predictable_rows",
    "register_nominal",
    "validate_result",
    "validation_dict",
    "validation_report",
    "validation_table",
]
