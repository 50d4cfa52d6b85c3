"""pincal: kinematic calibration of serial revolute robots on Pinocchio.

Circle point analysis with dual-vector line geometry: one sweep per joint,
a circle fitted to each, the circles' axes as Plücker lines, DH frames from
the chain of lines, the whole model refined on every point, and the result
written back as a corrected URDF.

The public names below are imported on first use (PEP 562), so that
``import pincal`` (and the ``pincal`` command, which imports only what its
subcommand needs) does not pay for Pinocchio, lxml or the refinement until
they are wanted; ``from pincal import X`` works as before.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from ._version import __version__

#: Public name -> the module that defines it (relative to this package).
_LAZY = {
    "DHTableError": ".errors",
    "DegenerateSweepError": ".errors",
    "FixtureFileError": ".errors",
    "IdentificationError": ".errors",
    "MeasurementFileError": ".errors",
    "MeasurementUnitsError": ".errors",
    "OutputExistsError": ".errors",
    "PincalError": ".errors",
    "PincalWarning": ".errors",
    "RobotModelError": ".errors",
    "Line": ".geometry.lines",
    "Plane": ".geometry.lines",
    "Robot": ".robot.model",
    "JointErrors": ".robot.joint_errors",
    "JointErrorTerms": ".robot.joint_errors",
    "Payload": ".robot.joint_errors",
    "load_robot": ".robot.load",
    "Measurements": ".measurements",
    "join_files": ".measurements.join",
    "read_measurements": ".measurements",
    "write_measurements": ".measurements",
    "Calibration": ".identification.calibration",
    "identify": ".identification.circle_point",
    "fit_tip_frame": ".identification.tip_frame",
    "read_fixture": ".identification.tip_frame",
    "Refinement": ".refinement.result",
    "refine": ".refinement.result",
    "write_calibrated_urdf": ".exports.urdf",
    "CampaignPlan": ".simulation.simulate",
    "perturb_robot": ".simulation.simulate",
    "simulate": ".simulation.simulate",
    "plan_calibration": ".planning.plan",
    "compensate": ".compensation",
    "show_side_by_side": ".viewer",
    "calibrate": ".pipeline",
    "write_outputs": ".pipeline",
}

__all__ = [
    "__version__",
    "calibrate",
    "Calibration",
    "CampaignPlan",
    "compensate",
    "DegenerateSweepError",
    "DHTableError",
    "fit_tip_frame",
    "FixtureFileError",
    "IdentificationError",
    "identify",
    "join_files",
    "JointErrors",
    "JointErrorTerms",
    "Line",
    "load_robot",
    "MeasurementFileError",
    "Measurements",
    "MeasurementUnitsError",
    "OutputExistsError",
    "perturb_robot",
    "PincalError",
    "PincalWarning",
    "Payload",
    "plan_calibration",
    "Plane",
    "read_fixture",
    "read_measurements",
    "refine",
    "Refinement",
    "Robot",
    "RobotModelError",
    "show_side_by_side",
    "simulate",
    "write_calibrated_urdf",
    "write_measurements",
    "write_outputs",
]


def __getattr__(name: str):
    """A public name, imported from its module on first use (then cached in this module)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # for type checkers and IDEs: the names as plain imports
    from .compensation import compensate
    from .errors import (
        DegenerateSweepError,
        DHTableError,
        FixtureFileError,
        IdentificationError,
        MeasurementFileError,
        MeasurementUnitsError,
        OutputExistsError,
        PincalError,
        PincalWarning,
        RobotModelError,
    )
    from .exports.urdf import write_calibrated_urdf
    from .geometry.lines import Line, Plane
    from .identification.calibration import Calibration
    from .identification.circle_point import identify
    from .identification.tip_frame import fit_tip_frame, read_fixture
    from .measurements import Measurements, read_measurements, write_measurements
    from .measurements.join import join_files
    from .pipeline import calibrate, write_outputs
    from .planning.plan import plan_calibration
    from .refinement.result import Refinement, refine
    from .robot.joint_errors import JointErrors, JointErrorTerms, Payload
    from .robot.load import load_robot
    from .robot.model import Robot
    from .simulation.simulate import CampaignPlan, perturb_robot, simulate
    from .viewer import show_side_by_side
