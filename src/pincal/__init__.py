"""pincal: kinematic calibration of serial revolute robots on Pinocchio.

Circle point analysis with dual-vector line geometry: one sweep per joint,
a circle fitted to each, the circles' axes as Plücker lines, DH frames from
the chain of lines, the whole model refined on every point, and the result
written back as a corrected URDF.
"""

__version__ = "0.1.0"

from .errors import (
    DHTableError,
    DegenerateSweepError,
    IdentificationError,
    MeasurementFileError,
    MeasurementUnitsError,
    OutputExistsError,
    PincalError,
    PincalWarning,
    RobotModelError,
)
from .identify import Calibration, identify
from .lines import Line, Plane
from .measurements import Measurements, read_measurements, write_measurements
from .pipeline import calibrate, write_outputs
from .robots import Robot, load_robot
from .simulate import SweepPlan, perturb_robot, simulate
from .urdf import write_calibrated_urdf

__all__ = [
    "Calibration",
    "DHTableError",
    "DegenerateSweepError",
    "IdentificationError",
    "Line",
    "MeasurementFileError",
    "MeasurementUnitsError",
    "Measurements",
    "OutputExistsError",
    "PincalError",
    "PincalWarning",
    "Plane",
    "Robot",
    "RobotModelError",
    "SweepPlan",
    "__version__",
    "calibrate",
    "identify",
    "load_robot",
    "perturb_robot",
    "read_measurements",
    "simulate",
    "write_calibrated_urdf",
    "write_measurements",
    "write_outputs",
]
