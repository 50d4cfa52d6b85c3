"""The nominal robot: a Pinocchio model loaded by name, URDF, xacro or DH table, and its revolute chain."""

from .chain import chain_to, default_tip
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
from .load import ARM_LOADERS, UR_E_SERIES, load_robot, parse_urdf_xml, robot_names
from .model import UR_JOINTS, Robot, is_universal_robot, nominal_axes
from .packages import (
    PackageNotFoundError,
    absolute_mesh_uris,
    find_package,
    mesh_package_dirs,
    resolve_package_uri,
    ros_package_path,
)
from .xacro import (
    XACRO_HINT,
    XACRO_REFUSED,
    check_not_xacro,
    check_xacro_allowed,
    expand_xacro,
    expanded_urdf_file,
    parse_xacro_args,
)

__all__ = [
    "UR_JOINTS",
    "is_universal_robot",
    "absolute_mesh_uris",
    "ARM_LOADERS",
    "BASE_LINK",
    "chain_to",
    "check_not_xacro",
    "check_xacro_allowed",
    "CONVENTIONS",
    "DEFAULT_LIMIT",
    "default_tip",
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
    "parse_xacro_args",
    "parse_urdf_xml",
    "read_dh_table",
    "resolve_package_uri",
    "Robot",
    "robot_names",
    "ros_package_path",
    "table_urdf",
    "TIP_LINK",
    "UR_E_SERIES",
    "write_table_urdf",
    "XACRO_HINT",
    "XACRO_REFUSED",
]
