"""Exports of a (calibrated) robot model in the forms robot controllers take.

``write_exports(robot, directory)`` writes ``dh_standard.csv``,
``dh_modified.csv`` and, for UR arms, ``ur_kinematics.yaml``. The tables
are also values (``standard_dh_table``, ``modified_dh_table``,
``ur_kinematics``) with their forward kinematics (``dh_forward``,
``modified_dh_forward``, ``ur_forward``). Conventions: ``dh_tables``
(DH and Hayati rows, base and tool; the signs of the user's own table for a
robot built from one), ``ur`` (ur_description's chain in the factory
layout), ``files`` (file layouts).
"""

from .dh_tables import (
    ModifiedDHTable,
    StandardDHTable,
    dh_forward,
    modified_dh_forward,
    modified_dh_table,
    standard_dh_table,
)
from .files import (
    DH_MODIFIED_FILE,
    DH_STANDARD_FILE,
    UR_KINEMATICS_FILE,
    modified_dh_csv,
    standard_dh_csv,
    ur_kinematics_yaml,
    write_exports,
)
from .joint_errors_file import JOINT_ERRORS_JSON, JointErrorsFileError, read_joint_errors, write_joint_errors
from .result_dir import CalibrationResult, ResultDirectoryError, load_result
from .ur import UR_ENTRIES, URKinematics, ur_forward, ur_kinematics

__all__ = [
    "JOINT_ERRORS_JSON",
    "JointErrorsFileError",
    "read_joint_errors",
    "write_joint_errors",
    "CalibrationResult",
    "ResultDirectoryError",
    "load_result",
    "StandardDHTable",
    "DH_MODIFIED_FILE",
    "DH_STANDARD_FILE",
    "ModifiedDHTable",
    "URKinematics",
    "UR_ENTRIES",
    "UR_KINEMATICS_FILE",
    "dh_forward",
    "modified_dh_csv",
    "modified_dh_forward",
    "modified_dh_table",
    "standard_dh_csv",
    "standard_dh_table",
    "ur_forward",
    "ur_kinematics",
    "ur_kinematics_yaml",
    "write_exports",
]
