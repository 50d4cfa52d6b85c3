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
The values are judged in their units (``dh_units``): a link over 10 m or an
angle over a full turn is refused, with the ``# units:`` line to add
(``# units: length=mm angle=deg`` for a table in millimetres and degrees).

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
frame n. A comment (``table_comment``) carries the table's rows in SI: the
calibrated URDF, a minimal diff of this one, keeps it, and pincal's DH tables
of the robot (``dh.csv``, the printed table, ``dh_standard.csv``) read it
back (``embedded_table``) to follow the table's own signs and zeros.
Classic: link i's frame is ``frame_{i-1} · Rz(θ_i + q_i)``, the joint frame
on axis i; modified: link i's frame is frame i.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DHTableError
from ..geometry.spatial import rot_x, rot_z, translation
from ..util.numbers import format_number
from ..util.output import atomic_file
from ..util.units import ANGLE_UNITS, LENGTH_UNITS, parse_number, parse_units
from .dh_shapes import link_element, origin_element
from .dh_units import LENGTH_COLUMNS, check_table_units
from .load import load_robot
from .model import Robot

__all__ = ["BASE_LINK", "CONVENTIONS", "DEFAULT_LIMIT", "DHTable", "TABLE_COMMENT", "TIP_LINK", "dh_frames",
           "embedded_table", "load_robot_from_dh", "read_dh_table", "table_comment", "table_urdf",
           "write_table_urdf"]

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
#: First words of the comment that carries a table in its URDF (``table_comment``).
TABLE_COMMENT = "pincal DH table"
_EMBEDDED = re.compile(re.escape(TABLE_COMMENT) + r" (\S+) \((classic|modified); m, rad\):[^\n]*\n[^\n]*\n(.*?)-->",
                       re.S)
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


def _parse_units(path: Path, line_no: int, text: str) -> tuple[str, str]:
    """(length unit, angle unit) of a ``# units:`` line."""
    try:
        return parse_units(text.split(":", 1)[1])
    except ValueError as exc:
        raise DHTableError(path, line_no, f"units: {exc}") from None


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
    units, units_line, header, header_line, rows = _table_lines(path, lines, convention)
    with_limits = header[-2:] == list(_LIMITS)
    names: list[str] = []
    first_line: dict[str, int] = {}
    reserved = {BASE_LINK, TIP_LINK, *(f"link_{i + 1}" for i in range(len(rows))), f"link_{len(rows)}-{TIP_LINK}"}
    raw = []
    for line_no, fields in rows:
        _check_joint_name(path, line_no, fields[0], reserved, first_line)
        first_line[fields[0]] = line_no
        names.append(fields[0])
        raw.append((line_no, {c: _number(path, line_no, c, t) for c, t in zip(header[1:], fields[1:])}))
    check_table_units(path, raw, units, units_line)
    scales = {c: LENGTH_UNITS[units[0]] if c in LENGTH_COLUMNS else ANGLE_UNITS[units[1]] for c in header[1:]}
    values = {c: [row[c] * scales[c] for _, row in raw] for c in header[1:]}
    for k, (line_no, fields) in enumerate(rows):
        if with_limits and not values["lower"][k] < values["upper"][k]:
            raise DHTableError(path, line_no,
                               f"joint {names[k]!r}: lower limit {fields[-2]} is not below upper {fields[-1]}")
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
    """((length, angle) units, the units line or None, header fields, header line, [(line, fields), ...]
    rows) of a DH table's text: the units line, comments and blank lines read, the header checked."""
    units = ("m", "rad")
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
                units = _parse_units(path, line_no, comment)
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
    return units, units_line, header, header_line, rows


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
        f"<!--{table_comment(table)}-->",
        f'<robot name="{name}">',
        link_element(BASE_LINK, [(np.array([0.0, 0.0, -radius]), np.zeros(3), 3 * radius)]),
    ]
    links = [BASE_LINK] + [f"link_{i + 1}" for i in range(n)]
    for i in range(n):
        parts.append(link_element(links[i + 1], link_segments[i]))
        parts.append(
            f'  <joint name="{table.joint_names[i]}" type="revolute">\n'
            f'    <parent link="{links[i]}"/>\n    <child link="{links[i + 1]}"/>\n'
            f"    {origin_element(joint_origins[i])}\n"
            '    <axis xyz="0 0 1"/>\n'
            f'    <limit lower="{format_number(table.lower[i])}" upper="{format_number(table.upper[i])}" '
            'effort="0" velocity="1"/>\n'
            "  </joint>"
        )
    parts.append(link_element(TIP_LINK, []))
    parts.append(
        f'  <joint name="{links[-1]}-{TIP_LINK}" type="fixed">\n'
        f'    <parent link="{links[-1]}"/>\n    <child link="{TIP_LINK}"/>\n'
        f"    {origin_element(flange)}\n  </joint>"
    )
    parts.append("</robot>\n")
    return "\n".join(parts)


def table_comment(table: DHTable) -> str:
    """The text of the comment that carries the table's rows (SI, as its file signs them) in the URDF it
    builds, and so in a calibrated URDF (a minimal diff of it): ``embedded_table`` reads it back."""
    columns = CONVENTIONS[table.convention]
    name = re.sub(r"[^A-Za-z0-9_.+=@,;-]|--", "_", table.source.name)
    lines = [f" {TABLE_COMMENT} {name} ({table.convention}; m, rad): the rows this URDF was built from,",
             "     whose signs and zeros pincal's DH tables of this robot follow", ",".join(columns)]
    for i, joint in enumerate(table.joint_names):
        values = (format_number(getattr(table, c)[i]) for c in columns[1:])
        lines.append(",".join([joint.replace("--", "-"), *values]))
    return "\n".join(lines) + "\n"


def embedded_table(urdf: str | Path) -> DHTable | None:
    """The DH table a URDF was built from (``table_comment``; ``source`` its file name, no limits), or
    None if it holds none (any other URDF)."""
    try:
        text = Path(urdf).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    found = _EMBEDDED.search(text)
    if found is None:
        return None
    source, convention, body = found.group(1), found.group(2), found.group(3).split("\n")
    rows = [line.strip().split(",") for line in body[1:] if line.strip()]
    try:
        values = np.array([[float(v) for v in row[1:]] for row in rows])
    except ValueError:
        return None
    columns = CONVENTIONS[convention]
    if body[0].strip() != ",".join(columns) or values.shape != (len(rows), len(columns) - 1):
        return None
    n, col = len(rows), {c: values[:, k] for k, c in enumerate(columns[1:])}
    return DHTable(source=Path(source), convention=convention, joint_names=tuple(r[0] for r in rows),
                   d=col["d"], theta=col["theta"], a=col["a"], alpha=col["alpha"],
                   lower=np.full(n, -DEFAULT_LIMIT), upper=np.full(n, DEFAULT_LIMIT), limits_given=False)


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
    return dataclasses.replace(robot, name=table.source.stem, placeholder_inertials=True)
