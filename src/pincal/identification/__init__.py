"""Circle point analysis: each sweep's circles, axes at zero readings, the Calibration value,
outliers, checks, the tip frame; the start of a campaign of poses alone (the nominal model,
registered) and the joints parked for a campaign."""

from .calibration import Calibration, RefinementResult, calibration_from_axes
from .circle_point import device_from_root, identify, zero_configuration_axes
from .conditioning import (
    MIN_ARC_DEG,
    MIN_POINT_RADIUS,
    MIN_SCALE_ERROR,
    SCALE_SIGMAS,
    WELL_DETERMINED_POINTS,
    check_conditioning,
)
from .model_check import ANGLE_CLASS_DEG, MAX_ANGLE_DEG, MAX_LENGTH_FRACTION, check_model
from .outliers import THRESHOLD, find_outliers, find_pose_outliers
from .parked import ParkedJoint, find_parked
from .pose_start import start_from_poses
from .sweep_circles import STREAM_BIN, SweepFit, fit_sweeps, orient_points_only, thin_streams
from .tip_frame import (
    MIN_SPREAD,
    OFF_AXIS_WARNING,
    Fixture,
    TipFrameFit,
    TipUrdfEdit,
    fit_tip_frame,
    nominal_tip_note,
    read_fixture,
    tip_note,
    tip_urdf_edit,
)

__all__ = [
    "ANGLE_CLASS_DEG",
    "Calibration",
    "calibration_from_axes",
    "check_conditioning",
    "check_model",
    "device_from_root",
    "find_outliers",
    "find_parked",
    "find_pose_outliers",
    "fit_sweeps",
    "fit_tip_frame",
    "Fixture",
    "identify",
    "MAX_ANGLE_DEG",
    "MAX_LENGTH_FRACTION",
    "MIN_ARC_DEG",
    "MIN_POINT_RADIUS",
    "MIN_SCALE_ERROR",
    "MIN_SPREAD",
    "nominal_tip_note",
    "OFF_AXIS_WARNING",
    "orient_points_only",
    "ParkedJoint",
    "read_fixture",
    "RefinementResult",
    "SCALE_SIGMAS",
    "start_from_poses",
    "STREAM_BIN",
    "SweepFit",
    "thin_streams",
    "THRESHOLD",
    "tip_note",
    "tip_urdf_edit",
    "TipFrameFit",
    "TipUrdfEdit",
    "WELL_DETERMINED_POINTS",
    "zero_configuration_axes",
]
