"""The joint refinement of the whole model and its uncertainty.

Modules: ``model`` (the robot as zero-reading axes, with its Jacobian),
``normal_equations`` (every row reduced to ``JᵀJ``, ``Jᵀr``), ``linalg``
(Jacobi scaling, pivoted QR), ``solver`` (identifiability,
Levenberg–Marquardt), ``uncertainty`` (covariance -> parameter std and
predicted errors), ``result`` (the step and its result).
"""

from .model import AxisModel, parameter_names
from .result import Refinement, refine
from .solver import FixedParameter, ModelFit, fit_model
from .uncertainty import ErrorPrediction, SweepImpact, Uncertainty

__all__ = [
    "AxisModel",
    "ErrorPrediction",
    "FixedParameter",
    "ModelFit",
    "Refinement",
    "SweepImpact",
    "Uncertainty",
    "fit_model",
    "parameter_names",
    "refine",
]
