"""Compensated targets and programs: the calibration reaches a controller that cannot take a new model.

Each target of a program is replaced by the one that, executed by the controller's nominal
kinematics, puts the real arm where the program meant: ``compensate(result, targets)``.
Modules: ``model`` (readings -> model angles -> Pinocchio, the joint map seam), ``ik`` (damped
least squares from a seed), ``targets`` (targets with their text spans), one module a format
(``csvfile``, ``urscript``, ``krl`` with ``kuka``'s conventions), ``programs`` (read and write
by format), ``table`` (the result), ``compensator`` (the steps: ``compensate``).
"""

from .compensator import LIMIT_MARGIN, SINGULARITY_MARGIN, compensate, controller_arms
from .ik import IKSolution, singularity_distance, solve_ik
from .model import Arm, LinearJointMap, TCPFrameError
from .programs import output_paths, program_texts, provenance, read_targets
from .table import Compensation
from .targets import Target, TargetFileError, TargetProgram, TargetRefusedError

__all__ = [
    "Arm",
    "compensate",
    "Compensation",
    "controller_arms",
    "IKSolution",
    "LIMIT_MARGIN",
    "LinearJointMap",
    "output_paths",
    "program_texts",
    "provenance",
    "read_targets",
    "singularity_distance",
    "SINGULARITY_MARGIN",
    "solve_ik",
    "Target",
    "TargetFileError",
    "TargetProgram",
    "TargetRefusedError",
    "TCPFrameError",
]
