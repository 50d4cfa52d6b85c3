"""The nominal robot: a Pinocchio model loaded by name, URDF, xacro or DH table, and its revolute chain."""

from .dh_table import (
    BASE_LINK,
    CONVENTIONS,
    DEFAULT_LIMIT,
    TIP_LINK,
    DHTable,
    dh_frames,
    load_robot_from_dh,
    read_dh_table,
    table_urdf,
    write_table_urdf,
)
from .load import ARM_LOADERS, load_robot, parse_urdf_xml, robot_names
from .model import UR_JOINTS, Robot, is_universal_robot, nominal_axes
from .packages import (
    PackageNotFoundError,
    absolute_mesh_uris,
    find_package,
    mesh_package_dirs,
    resolve_package_uri,
    ros_package_path,
)
from .xacro import XACRO_HINT, check_not_xacro, expand_xacro, expanded_urdf_file

__all__ = [
    "UR_JOINTS",
    "is_universal_robot",
    "absolute_mesh_uris",
    "ARM_LOADERS",
    "BASE_LINK",
    "check_not_xacro",
    "CONVENTIONS",
    "DEFAULT_LIMIT",
    "dh_frames",
    "DHTable",
    "expand_xacro",
    "expanded_urdf_file",
    "find_package",
    "load_robot",
    "load_robot_from_dh",
    "mesh_package_dirs",
    "nominal_axes",
    "PackageNotFoundError",
    "parse_urdf_xml",
    "read_dh_table",
    "resolve_package_uri",
    "Robot",
    "robot_names",
    "ros_package_path",
    "table_urdf",
    "TIP_LINK",
    "write_table_urdf",
    "XACRO_HINT",
]
