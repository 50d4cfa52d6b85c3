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
import sys
import types
from typing import TYPE_CHECKING

__version__ = "0.1.0"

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
    "Calibration": ".calibration",
    "identify": ".identify",
    "Line": ".lines",
    "Plane": ".lines",
    "Measurements": ".measurements",
    "read_measurements": ".measurements",
    "write_measurements": ".measurements",
    "calibrate": ".pipeline",
    "write_outputs": ".pipeline",
    "Refinement": ".refine",
    "plan_calibration": ".refine",
    "refine": ".refine",
    "Robot": ".robots",
    "load_robot": ".robots",
    "CampaignPlan": ".simulation",
    "perturb_robot": ".simulation",
    "simulate": ".simulation",
    "fit_tip_frame": ".tip_frame",
    "read_fixture": ".tip_frame",
    "write_calibrated_urdf": ".urdf",
}

__all__ = [
    "Calibration",
    "CampaignPlan",
    "DHTableError",
    "DegenerateSweepError",
    "FixtureFileError",
    "IdentificationError",
    "Line",
    "MeasurementFileError",
    "MeasurementUnitsError",
    "Measurements",
    "OutputExistsError",
    "PincalError",
    "PincalWarning",
    "Plane",
    "Refinement",
    "Robot",
    "RobotModelError",
    "__version__",
    "calibrate",
    "fit_tip_frame",
    "identify",
    "load_robot",
    "perturb_robot",
    "plan_calibration",
    "read_fixture",
    "read_measurements",
    "refine",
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


class _Package(types.ModuleType):
    """This package's module type: ``pincal.identify`` and ``pincal.refine`` stay the functions.

    Two public functions share their name with the module that defines them.
    Importing that module (``import pincal.refine``) makes the import system
    set the package's attribute to the module; the eager package re-bound it to
    the function at once, and so does this (the module is loaded by then).
    """

    def __setattr__(self, name: str, value) -> None:
        if name in _LAZY and isinstance(value, types.ModuleType) and value.__name__ == f"{__name__}.{name}":
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


if TYPE_CHECKING:  # for type checkers and IDEs: the names as plain imports
    from .calibration import Calibration
    from .errors import (DHTableError, DegenerateSweepError, FixtureFileError, IdentificationError,
                         MeasurementFileError, MeasurementUnitsError, OutputExistsError, PincalError, PincalWarning,
                         RobotModelError)
    from .identify import identify
    from .lines import Line, Plane
    from .measurements import Measurements, read_measurements, write_measurements
    from .pipeline import calibrate, write_outputs
    from .refine import Refinement, plan_calibration, refine
    from .robots import Robot, load_robot
    from .simulation import CampaignPlan, perturb_robot, simulate
    from .tip_frame import fit_tip_frame, read_fixture
    from .urdf import write_calibrated_urdf
