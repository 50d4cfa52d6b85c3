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
    FixtureFileError,
    IdentificationError,
    MeasurementFileError,
    MeasurementUnitsError,
    OutputExistsError,
    PincalError,
    PincalWarning,
    RobotModelError,
)
from .calibration import Calibration
from .identify import identify
from .lines import Line, Plane
from .measurements import Measurements, read_measurements, write_measurements
from .pipeline import calibrate, write_outputs
from .refine import Refinement, plan_calibration, refine
from .robots import Robot, load_robot
from .simulation import CampaignPlan, perturb_robot, simulate
from .tip_frame import fit_tip_frame, read_fixture
from .urdf import write_calibrated_urdf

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
