"""A robot known only by its DH table: read the table, build a URDF, load it.

The table is a CSV file::

    # any comment
    # units: length=mm angle=deg
    joint,d,theta,a,alpha,lower,upper
    j1,290,0,0,-90,-180,180
    ...

Comment lines start with ``#`` and may appear anywhere; blank lines are
skipped. One optional comment line ``# units: length=L angle=A`` before the
header gives the units of the values (``L``: ``m`` or ``mm``, ``A``: ``rad``
or ``deg``; default ``m`` and ``rad``); an unknown key or value is refused.
The joint limits ``lower,upper`` are both given or both absent, in the angle
unit; absent, every joint gets ±π. Inside pincal everything is SI (m, rad).

Conventions (``q_i`` the reading of joint i, ``n`` rows, DH frame 0 is the
URDF's base link ``base_link``):

``classic`` (Denavit–Hartenberg, the default), columns ``joint,d,theta,a,alpha``::

    frame_i = frame_{i-1} · Rz(θ_i + q_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)

Joint i turns about ``z_{i-1}``, the z axis of frame i-1; its reading adds
to θ_i (θ_i is the zero offset of joint i). Frame n is the flange.

``modified`` (Craig), columns ``joint,alpha,a,theta,d``; row i holds
``α_{i-1}, a_{i-1}, θ_i, d_i``::

    frame_i = frame_{i-1} · Rx(α_{i-1}) · Tx(a_{i-1}) · Rz(θ_i + q_i) · Tz(d_i)

Joint i turns about ``z_i``; its reading adds to θ_i. Frame n is the flange
(the modified table has no row past joint n; a classic last row's a_n, α_n
place the flange). In both, ``d`` is the paper's ``b`` (``pincal.dh``).

The URDF (``table_urdf``) has one revolute joint a row (axis z, the row's
limits), one link a joint with a primitive visual and collision (a cylinder
along the joint axis, cylinders along the link's offsets, sized from the
robot's reach) and a small inertial, and a fixed tip link ``flange`` at
frame n. Classic: link i's frame is ``frame_{i-1} · Rz(θ_i + q_i)``, the
joint frame on axis i; modified: link i's frame is frame i.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import DHTableError
from ..geometry.spatial import rot_x, rot_z, translation
from ..util.output import atomic_file
from ..util.units import ANGLE_UNITS, LENGTH_UNITS, parse_number, parse_units
from .load import load_robot
from .model import Robot

__all__ = ["BASE_LINK", "CONVENTIONS", "DEFAULT_LIMIT", "DHTable", "TIP_LINK", "dh_frames",
           "load_robot_from_dh", "read_dh_table", "table_urdf", "write_table_urdf"]

#: The two DH conventions and their columns, in file order.
CONVENTIONS = {
    "classic": ("joint", "d", "theta", "a", "alpha"),
    "modified": ("joint", "alpha", "a", "theta", "d"),
}
#: Joint limit when the table gives none: ±π [rad].
DEFAULT_LIMIT = math.pi
#: Name of the tip link (DH frame n).
TIP_LINK = "flange"
#: Name of the base link (DH frame 0).
BASE_LINK = "base_link"

_LIMITS = ("lower", "upper")
_JOINT_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")


@dataclass(frozen=True, eq=False)
class DHTable:
    """A DH table in SI units.

    Attributes:
        source: The file it was read from.
        convention: ``"classic"`` or ``"modified"`` (see the module docstring).
        joint_names: (n,) joint names, base to tip.
        d: (n,) d_i [m].
        theta: (n,) θ_i, the joint zero offsets [rad].
        a: (n,) classic: a_i; modified: a_{i-1} (the row's own value) [m].
        alpha: (n,) classic: α_i; modified: α_{i-1} [rad].
        lower: (n,) joint lower limits [rad].
        upper: (n,) joint upper limits [rad].
        limits_given: Whether the file gave the limits (else ±π).
    """

    source: Path
    convention: str
    joint_names: tuple[str, ...]
    d: np.ndarray
    theta: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    limits_given: bool

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def reach(self) -> float:
        """Sum of the link offsets |a| + |d| [m]: an upper bound of the flange's distance from frame 0."""
        return float(np.abs(self.a).sum() + np.abs(self.d).sum())


def _split(text: str) -> list[str]:
    return [field.strip() for field in text.split(",")]


def _parse_units(path: Path, line_no: int, text: str) -> tuple[float, float]:
    """(length scale [m/unit], angle scale [rad/unit]) of a ``# units:`` line."""
    try:
        length, angle = parse_units(text.split(":", 1)[1])
    except ValueError as exc:
        raise DHTableError(path, line_no, f"units: {exc}") from None
    return LENGTH_UNITS[length], ANGLE_UNITS[angle]


def _check_header(path: Path, line_no: int, fields: list[str], convention: str) -> bool:
    """Whether the header has the limit columns; raises DHTableError if it is not the convention's."""
    expected = list(CONVENTIONS[convention])
    if fields == expected:
        return False
    if fields == expected + list(_LIMITS):
        return True
    hint = ""
    other = "modified" if convention == "classic" else "classic"
    if fields[: len(expected)] == list(CONVENTIONS[other]):
        hint = f"; this is the {other} convention's header: pass --dh-convention {other}"
    elif fields[: len(expected)] == expected and fields[len(expected):] in (["lower"], ["upper"]):
        hint = "; give both lower and upper limits, or neither"
    raise DHTableError(
        path, line_no,
        f"header {','.join(fields)!r}: expected {','.join(expected)!r} "
        f"optionally followed by ',lower,upper' ({convention} DH){hint}",
    )


def _number(path: Path, line_no: int, column: str, text: str) -> float:
    try:
        return parse_number(text)
    except ValueError as exc:
        raise DHTableError(path, line_no, f"column {column!r}: {exc}") from None


def read_dh_table(path: str | Path, convention: str = "classic") -> DHTable:
    """Read a DH table file (format and conventions: the module docstring).

    Raises:
        DHTableError: unreadable file, bad units line, header, value, joint
            name or limits, no rows; with the file, line and cause.
    """
    path = Path(path)
    if convention not in CONVENTIONS:
        raise DHTableError(path, None, f"unknown DH convention {convention!r}; use classic or modified")
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise DHTableError(path, None, "no such DH table file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DHTableError(path, None, f"cannot read: {exc}") from None
    (length, angle), header, header_line, rows = _table_lines(path, lines, convention)
    with_limits = header[-2:] == list(_LIMITS)
    columns = CONVENTIONS[convention][1:]
    names: list[str] = []
    values = {c: [] for c in (*columns, *_LIMITS)}
    first_line: dict[str, int] = {}
    reserved = {BASE_LINK, TIP_LINK, *(f"link_{i + 1}" for i in range(len(rows))), f"link_{len(rows)}-{TIP_LINK}"}
    for line_no, fields in rows:
        name = fields[0]
        _check_joint_name(path, line_no, name, reserved, first_line)
        first_line[name] = line_no
        names.append(name)
        for column, text in zip(header[1:], fields[1:]):
            scale = length if column in ("d", "a") else angle
            values[column].append(_number(path, line_no, column, text) * scale)
        if with_limits:
            lo, hi = values["lower"][-1], values["upper"][-1]
            if not lo < hi:
                raise DHTableError(path, line_no,
                                   f"joint {name!r}: lower limit {fields[-2]} is not below upper {fields[-1]}")
    n = len(names)
    lower = np.array(values["lower"]) if with_limits else np.full(n, -DEFAULT_LIMIT)
    upper = np.array(values["upper"]) if with_limits else np.full(n, DEFAULT_LIMIT)
    return DHTable(
        source=path, convention=convention, joint_names=tuple(names),
        d=np.array(values["d"]), theta=np.array(values["theta"]),
        a=np.array(values["a"]), alpha=np.array(values["alpha"]),
        lower=lower, upper=upper, limits_given=with_limits,
    )


def _table_lines(path: Path, lines: list[str], convention: str):
    """((length, angle) scales to SI, header fields, header line, [(line, fields), ...] rows) of a
    DH table's text: the units line, comments and blank lines read, the header checked."""
    length, angle = LENGTH_UNITS["m"], ANGLE_UNITS["rad"]
    units_line = None
    header: list[str] | None = None
    header_line = None
    rows: list[tuple[int, list[str]]] = []
    for line_no, raw in enumerate(lines, start=1):
        text = raw.strip()
        if not text:
            continue
        if text.startswith("#"):
            comment = text[1:].strip()
            if re.match(r"units\s*:", comment, flags=re.IGNORECASE):
                if header is not None:
                    raise DHTableError(path, line_no, "the units line must come before the header")
                if units_line is not None:
                    raise DHTableError(path, line_no, f"second units line (first at line {units_line})")
                units_line = line_no
                length, angle = _parse_units(path, line_no, comment)
            continue
        fields = _split(text)
        if header is None:
            _check_header(path, line_no, fields, convention)
            header, header_line = fields, line_no
            continue
        if len(fields) != len(header):
            raise DHTableError(path, line_no, f"{len(fields)} fields, the header has {len(header)}")
        rows.append((line_no, fields))
    if header is None:
        raise DHTableError(path, None, "no header line: the table is empty")
    if not rows:
        raise DHTableError(path, header_line, "no joint rows after the header")
    return (length, angle), header, header_line, rows


def _check_joint_name(path: Path, line_no: int, name: str, reserved: set[str], first_line: dict[str, int]) -> None:
    if not _JOINT_NAME.match(name):
        raise DHTableError(
            path, line_no, f"joint name {name!r}: use letters, digits, '_', '.', '-', not starting with a digit"
        )
    if name in reserved:
        raise DHTableError(path, line_no, f"joint name {name!r} is taken by a link or joint of the built URDF")
    if name in first_line:
        raise DHTableError(path, line_no, f"joint {name!r} already named at line {first_line[name]}")


def dh_frames(table: DHTable, q: np.ndarray) -> np.ndarray:
    """(n + 1, 4, 4) DH frames 0..n in frame 0 at readings ``q`` (n,) [rad],
    straight from the table by the convention's product."""
    frames = [np.eye(4)]
    for i in range(table.n_joints):
        theta = table.theta[i] + q[i]
        if table.convention == "classic":
            step = rot_z(theta) @ translation(0, 0, table.d[i]) @ translation(table.a[i], 0, 0) @ rot_x(table.alpha[i])
        else:
            step = rot_x(table.alpha[i]) @ translation(table.a[i], 0, 0) @ rot_z(theta) @ translation(0, 0, table.d[i])
        frames.append(frames[-1] @ step)
    return np.array(frames)


def _fmt(values) -> str:
    return " ".join(repr(float(v)) if v != 0 else "0" for v in values)


def _origin(placement: np.ndarray) -> str:
    return f'<origin xyz="{_fmt(placement[:3, 3])}" rpy="{_fmt(pin.rpy.matrixToRpy(placement[:3, :3]))}"/>'


def _cylinder(start: np.ndarray, end: np.ndarray, radius: float) -> list[str]:
    """Visual and collision cylinder from ``start`` to ``end`` (3,) in the link frame; none if too short."""
    vector = end - start
    length = float(np.linalg.norm(vector))
    if length < radius:
        return []
    z = vector / length
    placement = np.eye(4)
    placement[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).matrix()
    placement[:3, 3] = (start + end) / 2
    geometry = f'<geometry><cylinder radius="{radius!r}" length="{length!r}"/></geometry>'
    return [f"    <visual>{_origin(placement)}{geometry}</visual>",
            f"    <collision>{_origin(placement)}{geometry}</collision>"]


def _link(name: str, segments: list[tuple[np.ndarray, np.ndarray, float]]) -> str:
    body = [f'  <link name="{name}">',
            '    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>'
            '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>']
    for start, end, radius in segments:
        body += _cylinder(start, end, radius)
    return "\n".join(body + ["  </link>"])


def _table_geometry(table: DHTable, radius: float) -> tuple[list[np.ndarray], list[list], np.ndarray]:
    """(placement (4, 4) of each joint in its parent link's frame, the segments (start, end, radius)
    [m] drawn for each link, the tip link's placement in the last link) of the table's robot."""
    n = table.n_joints
    # Placement of joint i (0-based) in its parent link's frame, and the next joint's
    # origin in link i's frame; the link's offsets drawn as the segments through the elbow.
    joint_origins, link_segments = [], []
    for i in range(n):
        if table.convention == "classic":
            previous = (np.eye(4) if i == 0 else
                        translation(0, 0, table.d[i - 1]) @ translation(table.a[i - 1], 0, 0)
                        @ rot_x(table.alpha[i - 1]))
            joint_origins.append(previous @ rot_z(table.theta[i]))
            elbow = np.array([0.0, 0.0, table.d[i]])
            end = np.array([table.a[i], 0.0, table.d[i]])
        else:
            joint_origins.append(rot_x(table.alpha[i]) @ translation(table.a[i], 0, 0) @ rot_z(table.theta[i])
                                 @ translation(0, 0, table.d[i]))
            if i + 1 < n:
                elbow = np.array([table.a[i + 1], 0.0, 0.0])
                end = elbow + rot_x(table.alpha[i + 1])[:3, :3] @ np.array([0.0, 0.0, table.d[i + 1]])
            else:
                elbow = end = np.zeros(3)
        link_segments.append([
            (np.array([0.0, 0.0, -2 * radius]), np.array([0.0, 0.0, 2 * radius]), 1.3 * radius),
            (np.zeros(3), elbow, radius),
            (elbow, end, radius),
        ])
    if table.convention == "classic":
        flange = translation(0, 0, table.d[-1]) @ translation(table.a[-1], 0, 0) @ rot_x(table.alpha[-1])
    else:
        flange = np.eye(4)
    return joint_origins, link_segments, flange


def table_urdf(table: DHTable, name: str | None = None) -> str:
    """URDF text of the robot the table describes (see the module docstring)."""
    n = table.n_joints
    name = re.sub(r"[^A-Za-z0-9_.\-]", "_", name or table.source.stem)
    radius = float(np.clip(table.reach / 40, 0.005, 0.08))
    joint_origins, link_segments, flange = _table_geometry(table, radius)
    source = table.source.name.replace("--", "-")
    parts = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by pincal from the {table.convention} DH table {source}; base_link is DH frame 0, "
        f"{TIP_LINK} is DH frame {n}. Edit the table, not this file. -->",
        f'<robot name="{name}">',
        _link(BASE_LINK, [(np.array([0.0, 0.0, -radius]), np.zeros(3), 3 * radius)]),
    ]
    links = [BASE_LINK] + [f"link_{i + 1}" for i in range(n)]
    for i in range(n):
        parts.append(_link(links[i + 1], link_segments[i]))
        parts.append(
            f'  <joint name="{table.joint_names[i]}" type="revolute">\n'
            f'    <parent link="{links[i]}"/>\n    <child link="{links[i + 1]}"/>\n'
            f"    {_origin(joint_origins[i])}\n"
            '    <axis xyz="0 0 1"/>\n'
            f'    <limit lower="{float(table.lower[i])!r}" upper="{float(table.upper[i])!r}" '
            'effort="0" velocity="1"/>\n'
            "  </joint>"
        )
    parts.append(_link(TIP_LINK, []))
    parts.append(
        f'  <joint name="{links[-1]}-{TIP_LINK}" type="fixed">\n'
        f'    <parent link="{links[-1]}"/>\n    <child link="{TIP_LINK}"/>\n'
        f"    {_origin(flange)}\n  </joint>"
    )
    parts.append("</robot>\n")
    return "\n".join(parts)


def write_table_urdf(table: DHTable, out_urdf: str | Path) -> Path:
    """Write ``table_urdf(table)`` to ``out_urdf`` atomically; returns the path."""
    out_urdf = Path(out_urdf)
    with atomic_file(out_urdf) as tmp:
        tmp.write_text(table_urdf(table), encoding="utf-8")
    return out_urdf


def load_robot_from_dh(
    path: str | Path, convention: str = "classic", *, out_urdf: str | Path, tip: str | None = None
) -> Robot:
    """Read the DH table ``path``, write its URDF to ``out_urdf`` and load it.

    Args:
        path: The DH table file.
        convention: ``"classic"`` or ``"modified"``.
        out_urdf: Where the URDF goes (written atomically).
        tip: Tip link of the chain (default ``flange``, DH frame n).

    Raises:
        DHTableError: a bad table (file, line, cause).
        RobotModelError: Pinocchio cannot build the URDF.
    """
    table = read_dh_table(path, convention)
    urdf = write_table_urdf(table, out_urdf)
    robot = load_robot(urdf, tip=TIP_LINK if tip is None else tip)
    return dataclasses.replace(robot, name=table.source.stem)
