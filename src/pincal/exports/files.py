"""The export files, written beside ``calibrated.urdf``.

``dh_standard.csv`` and ``dh_modified.csv``: comment lines (``#``), then one
CSV table, SI units (m, rad), numbers as ``util.numbers.format_number``
writes them (the shortest text that round-trips; ``-10``, not
``-9.99999999999999``; below 1e-15 ``0``)::

    joint,kind,d,theta,a,alpha,beta,x,y,z,roll,pitch,yaw        (dh_standard.csv)
    joint,kind,alpha,a,beta,theta,d,x,y,z,roll,pitch,yaw        (dh_modified.csv)

- the rows in pincal's signs (α in (0, π)), or in those of the DH table the
  robot was built from (``--dh``; ``dh_tables``): a comment line says which;
- one ``base`` row first: ``joint`` names the root link, ``x..yaw`` give
  the first DH frame (standard: on axis 1, before joint 1 turns; modified:
  frame 0) in it;
- one row per chain joint, base to tip, ``kind`` ``dh`` or ``hayati``,
  the DH columns filled (formulas in ``pincal.exports.dh_tables``);
- ``tool`` rows last: ``joint`` names a link (the tip link, then
  ``measured_point`` if the model has it), ``x..yaw`` its frame in the last
  DH frame (n+1 standard, n modified).

Poses are x y z [m] then roll pitch yaw [rad] as in URDF:
R = Rz(yaw) · Ry(pitch) · Rx(roll). Empty cells are not used by that row.
tip(q) = base · A_1(q_1) · ... · A_n(q_n) · tool.

``ur_kinematics.yaml`` (UR arms only): ur_description's
``default_kinematics.yaml`` layout, ``kinematics: {shoulder: {x, y, z,
roll, pitch, yaw}, ..., wrist_3: {...}, hash: calib_...}``, numbers as floats
(``util.numbers.yaml_number``); comments state the chain, the layout and the
tool transform (``pincal.exports.ur``).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..robot.model import Robot, is_universal_robot
from ..util.numbers import yaml_number
from ..util.output import atomic_file
from ._frames import NOISE, fmt, pose_to_xyzrpy
from .dh_tables import ModifiedDHTable, StandardDHTable, modified_dh_table, standard_dh_table
from .ur import POSE_KEYS, UR_ENTRIES, URKinematics, ur_kinematics

__all__ = [
    "DH_MODIFIED_FILE",
    "DH_STANDARD_FILE",
    "UR_KINEMATICS_FILE",
    "modified_dh_csv",
    "standard_dh_csv",
    "ur_kinematics_yaml",
    "write_exports",
]

DH_STANDARD_FILE = "dh_standard.csv"
DH_MODIFIED_FILE = "dh_modified.csv"
UR_KINEMATICS_FILE = "ur_kinematics.yaml"

_POSE_COLUMNS = ["x", "y", "z", "roll", "pitch", "yaw"]
_LAST_ZERO = ("# the last row's theta is the last joint's zero: a convention (kept nominal relative to the measured"
              " point, whose azimuth on the fixture is not measured) unless the tip frame was identified")
_POSE_NOTE = "# poses: x y z [m], roll pitch yaw [rad] as in URDF: R = Rz(yaw) * Ry(pitch) * Rx(roll)"


def _table(header: list[str], comments: list[str], base_row, joint_rows, tool_rows) -> str:
    out = io.StringIO()
    for line in comments:
        out.write(line + "\n")
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    n_dh = len(header) - 2 - len(_POSE_COLUMNS)
    blank_dh, blank_pose = [""] * n_dh, [""] * len(_POSE_COLUMNS)
    name, pose = base_row
    writer.writerow([name, "base", *blank_dh, *(fmt(v) for v in pose_to_xyzrpy(pose))])
    for name, kind, values in joint_rows:
        writer.writerow([name, kind, *(fmt(v) for v in values), *blank_pose])
    for name, pose in tool_rows:
        writer.writerow([name, "tool", *blank_dh, *(fmt(v) for v in pose_to_xyzrpy(pose))])
    return out.getvalue()


def _signs(signs: str) -> str:
    """The comment line that says whose signs and zeros a table's rows follow."""
    if signs:
        return f"# signs and zeros: those of the DH table {signs} the robot was built from"
    return "# signs: pincal's (alpha in (0, pi): x_{i+1} along z_i x z_{i+1})"


def standard_dh_csv(table: StandardDHTable, source: str = "") -> str:
    """Text of ``dh_standard.csv`` (layout in the module docstring)."""
    comments = [
        f"# pincal standard DH table{' of ' + source if source else ''}; units m, rad",
        _signs(table.signs),
        "# dh rows:     frame i+1 = frame i * Rz(theta + q_i) * Tz(d) * Tx(a) * Rx(alpha)",
        "# hayati rows: frame i+1 = frame i * Rz(theta + q_i) * Tx(a) * Rx(alpha) * Ry(beta)  (d = 0)",
        f"# base row: the first DH frame (on axis 1) in the root link {table.root};"
        " tool rows: that link's frame in the last DH frame",
        _POSE_NOTE,
        "# tip(q) = base * A_1(q_1) * ... * A_n(q_n) * tool",
        _LAST_ZERO,
    ]
    rows = [
        (table.joints[i], table.kind[i],
         (table.d[i], table.theta[i], table.a[i], table.alpha[i], table.beta[i]))
        for i in range(len(table.joints))
    ]
    return _table(
        ["joint", "kind", "d", "theta", "a", "alpha", "beta", *_POSE_COLUMNS], comments,
        (table.root, table.base), rows, list(zip(table.tool_names, table.tools)),
    )


def modified_dh_csv(table: ModifiedDHTable, source: str = "") -> str:
    """Text of ``dh_modified.csv`` (layout in the module docstring)."""
    comments = [
        f"# pincal modified (Craig) DH table{' of ' + source if source else ''}; units m, rad",
        _signs(table.signs),
        "# dh rows:     frame i = frame i-1 * Rx(alpha) * Tx(a) * Rz(theta + q_i) * Tz(d)",
        "# hayati rows: frame i = frame i-1 * Rx(alpha) * Tx(a) * Ry(beta) * Rz(theta + q_i) * Tz(d)"
        "  (near-parallel axes i-1, i)",
        f"# base row: frame 0 in the root link {table.root}; tool rows: that link's frame in frame n",
        _POSE_NOTE,
        "# tip(q) = base * T_1(q_1) * ... * T_n(q_n) * tool",
        _LAST_ZERO,
    ]
    rows = [
        (table.joints[i], table.kind[i],
         (table.alpha[i], table.a[i], table.beta[i], table.theta[i], table.d[i]))
        for i in range(len(table.joints))
    ]
    return _table(
        ["joint", "kind", "alpha", "a", "beta", "theta", "d", *_POSE_COLUMNS], comments,
        (table.root, table.base), rows, list(zip(table.tool_names, table.tools)),
    )


def ur_kinematics_yaml(kin: URKinematics, source: str = "") -> str:
    """Text of ``ur_kinematics.yaml`` (ur_description's default_kinematics.yaml layout)."""
    tool = " ".join(yaml_number(v, zero_below=NOISE) for v in pose_to_xyzrpy(kin.tool))
    lines = [
        f"# ur_description kinematics{' of ' + source if source else ''}, from pincal; units m, rad",
        "# base_link * Rz(pi) * shoulder * Rz(q1) * upper_arm * Rz(q2) * forearm * Rz(q3)",
        "#   * wrist_1 * Rz(q4) * wrist_2 * Rz(q5) * wrist_3 * Rz(q6) = wrist_3_link",
        "# layout: the factory's (the UR's DH table: each entry x, y, z, a twist as roll, small tilts and",
        "#   turns); a calibration reads as small changes of the stock default_kinematics.yaml",
        f"# base_link is the calibrated model's {kin.reference}; wrist_3_link is its {kin.tool_name}",
        f"# tool: the calibrated {kin.tool_name} in ur_description's wrist_3_link,"
        f" x y z roll pitch yaw = {tool}",
        "kinematics:",
    ]
    for entry, values in zip(UR_ENTRIES, kin.texts):
        body = ", ".join(f"{key}: {text}" for key, text in zip(POSE_KEYS, values))
        lines.append(f"  {entry}: {{{body}}}")
    lines.append(f"  hash: {kin.hash}")
    return "\n".join(lines) + "\n"


def _write(path: Path, text: str) -> Path:
    with atomic_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def write_exports(robot: Robot, directory: str | Path) -> list[Path]:
    """Write the exports that apply to ``robot`` into ``directory`` (created if needed).

    Always ``dh_standard.csv`` and ``dh_modified.csv``; ``ur_kinematics.yaml``
    for a UR arm. Each file is written atomically.

    Returns:
        The paths written, in that order.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    source = f"{robot.name} ({robot.urdf_path.name})"
    standard = standard_dh_table(robot)
    written = [
        _write(directory / DH_STANDARD_FILE, standard_dh_csv(standard, source)),
        _write(directory / DH_MODIFIED_FILE, modified_dh_csv(modified_dh_table(standard), source)),
    ]
    if is_universal_robot(robot.joint_names):
        written.append(_write(directory / UR_KINEMATICS_FILE, ur_kinematics_yaml(ur_kinematics(robot), source)))
    return written
