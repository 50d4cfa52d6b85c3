"""The joint refinement of the whole model, its uncertainty, and planning before measuring.

Modules: ``model`` (the robot as zero-reading axes, with its Jacobian),
``normal_equations`` (every row reduced to ``JᵀJ``, ``Jᵀr``), ``solver``
(identifiability, Levenberg–Marquardt), ``uncertainty`` (covariance ->
parameter std and predicted errors), ``refinement`` (the step and its
result), ``plan`` (the same information, before anyone measures).
"""

from .model import AxisModel, parameter_names
from .refinement import Refinement, refine
from .solver import FixedParameter, ModelFit, fit_model
from .uncertainty import ErrorPrediction, SweepImpact, Uncertainty

__all__ = [
    "AxisModel",
    "ErrorPrediction",
    "FixedParameter",
    "ModelFit",
    "PlanResult",
    "Refinement",
    "SweepImpact",
    "Uncertainty",
    "fit_model",
    "parameter_names",
    "plan_calibration",
    "predict_campaign",
    "refine",
]

#: Loaded on first use (PEP 562): planning draws on the simulation, which ``identify`` does not need.
_PLAN_NAMES = ("PlanResult", "plan_calibration", "predict_campaign")


def __getattr__(name: str):
    if name in _PLAN_NAMES:
        from . import plan

        return getattr(plan, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
