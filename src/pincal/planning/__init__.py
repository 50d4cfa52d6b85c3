"""Before measuring: the accuracy a campaign will reach, configurations safe to drive, programs that drive them."""

from .campaign import (
    ANGLE_UNITS,
    Campaign,
    DroppedConfiguration,
    ShiftedConfiguration,
    plan_campaign,
    write_joints,
)
from .collision import CollisionChecker, UnsafeConfigurationError, build_collision_checker, interpolate
from .lock import LockChoice, NoFreeLockError, plan_default_campaign
from .plan import PlanResult, plan_calibration, predict_campaign
from .pose_table import pose_predictions, pose_table
from .poses import PoseSelection, select_poses
from .urscript import urscript_program, write_urscript

__all__ = [
    "ANGLE_UNITS",
    "build_collision_checker",
    "Campaign",
    "CollisionChecker",
    "DroppedConfiguration",
    "interpolate",
    "LockChoice",
    "NoFreeLockError",
    "plan_calibration",
    "plan_campaign",
    "plan_default_campaign",
    "PlanResult",
    "pose_predictions",
    "PoseSelection",
    "pose_table",
    "predict_campaign",
    "select_poses",
    "ShiftedConfiguration",
    "UnsafeConfigurationError",
    "urscript_program",
    "write_joints",
    "write_urscript",
]
