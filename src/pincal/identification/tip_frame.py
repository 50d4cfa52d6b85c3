"""The tip link frame, identified from three or more targets of a known fixture.

The calibration identifies each target's point in the last chain joint frame
(``Calibration.points_in_last``), but not the tip link frame (a flange or
TCP frame such as UR's ``tool0``): without more, the written URDF leaves it
at its nominal place relative to the measured point, so it is only as good
as the fixture drawing. A fixture file gives the targets' designed positions
in the tip link frame::

    # units: length=mm
    target,x,y,z
    smr1,50,30,80
    smr2,-40,35,80
    smr3,0,-45,95

Comment lines start with ``#``; blank lines are skipped; one optional
``# units: length=m|mm`` line before the header (an ``angle=`` key is
accepted, as in a measurement file, and unused; default ``m``). With three or
more targets named in both the fixture and the measurements, not collinear,
the rigid transform from the designed positions (tip frame) to the identified
ones (last chain joint frame) is the tip frame's placement in the last chain
joint frame (Kabsch: SVD, proper rotation), and its residuals say how well
the fixture drawing and the measurements agree.

Written into the URDF (``tip_urdf_edit``):

- the tip link hangs from the last chain link by fixed joints (UR's
  ``tool0``, a DH table's ``flange``): the ``<origin>`` of the fixed joint
  whose child is the tip link is set so that the tip link sits at the
  identified placement (links below it follow it; nothing else moves);
- the tip link is the last chain joint's child (the KR5's ``link_6``): its
  frame is the joint frame, whose origin lies on the joint axis and whose
  axis is the URDF's ``<axis>``. The last joint's ``<origin>`` takes the part
  of the identified placement a joint frame can take, a screw along the
  axis: the rotation about the axis nearest the identified rotation and the
  offset along the axis. The rest (``dropped_tilt``, ``dropped_offset``),
  the tip frame's tilt from the axis and its distance from it, is reported,
  not written: it is the fit's error (a joint frame's z is its axis), and
  writing it would need a tilted ``<axis>``, which Pinocchio builds as an
  unaligned revolute joint that pincal does not read back. The measured
  point frames on that link are re-expressed in the new joint frame, so the
  chain's points do not move. A fit more than ``OFF_AXIS_WARNING`` off the
  axis is warned about (``PincalWarning``): the designed positions are then
  likely not in that link's frame.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import CampaignError, FixtureFileError, PincalWarning, RobotModelError
from ..geometry.spatial import kabsch
from ..robot.load import parse_urdf_xml
from ..robot.model import Robot
from ..util.units import LENGTH_UNITS, parse_number, parse_units

__all__ = [
    "MIN_SPREAD", "OFF_AXIS_WARNING", "Fixture", "TipFrameFit", "TipUrdfEdit", "fit_tip_frame", "nominal_tip_note",
    "read_fixture", "tip_note", "tip_urdf_edit",
]

#: Least RMS distance of the fixture's targets from their best line [m]; below, collinear.
MIN_SPREAD = 1e-3
#: A tip frame that is the last joint's frame, fitted this far off the joint axis
#: (tilt [rad], offset [m]), is warned about: the fixture's frame is not that joint frame.
OFF_AXIS_WARNING = (math.radians(0.05), 5e-5)
_NAME = re.compile(r"[A-Za-z0-9_-]+\Z")
_UNITS = re.compile(r"#[ \t]*units[ \t]*:(.*)\Z")
_HEADER = ("target", "x", "y", "z")


@dataclass(frozen=True)
class Fixture:
    """Designed target positions in the tip link frame.

    Attributes:
        names: (T,) target names, in file order.
        points: (T, 3) each target's position in the tip link frame [m].
        lines: (T,) 1-based file line of each target.
        source: The file read, or ``"<memory>"``.
    """

    names: tuple[str, ...]
    points: np.ndarray
    lines: tuple[int, ...]
    source: str = "<memory>"


def _number(cell: str, path, line: int, what: str) -> float:
    try:
        return parse_number(cell)
    except ValueError as exc:
        raise FixtureFileError(path, line, f"{what}: {exc}") from None


def _units(text: str, path, line: int) -> float:
    """Length scale [m per unit] of a ``# units:`` line's value ``text`` (an angle unit is unused)."""
    try:
        return LENGTH_UNITS[parse_units(text)[0]]
    except ValueError as exc:
        raise FixtureFileError(path, line, f"'# units:' line: {exc}") from None


def read_fixture(path: str | Path) -> Fixture:
    """Read a fixture file (module docstring): target names and their positions in the tip frame.

    Raises:
        FixtureFileError: the file cannot be read or breaks the format (file, line, cause).
    """
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise FixtureFileError(path, None, f"cannot read the fixture file: {reason}") from None
    scale, units_line, header = 1.0, None, None
    names, points, lines = [], [], []
    for number, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            match = _UNITS.match(stripped)
            if match is None:
                continue
            if header is not None:
                raise FixtureFileError(path, number, "the '# units:' line must come before the header")
            if units_line is not None:
                raise FixtureFileError(path, number, f"a second '# units:' line (the first is on line {units_line})")
            scale, units_line = _units(match.group(1), path, number), number
            continue
        cells = [c.strip() for c in raw.split(",")]
        if header is None:
            if tuple(c.lower() for c in cells) != _HEADER:
                raise FixtureFileError(path, number, f"expected the header 'target,x,y,z', got {stripped!r}")
            header = number
            continue
        if len(cells) != 4:
            raise FixtureFileError(path, number, f"expected 4 cells (target,x,y,z), got {len(cells)}")
        name = cells[0]
        if not _NAME.match(name):
            raise FixtureFileError(path, number, f"target name {name!r}: use letters, digits, '_' and '-'")
        if name in names:
            raise FixtureFileError(path, number,
                                   f"target {name!r} given twice (first on line {lines[names.index(name)]})")
        names.append(name)
        points.append([_number(c, path, number, f"{k} of {name!r}") for k, c in zip("xyz", cells[1:])])
        lines.append(number)
    if header is None:
        raise FixtureFileError(path, None, "no header 'target,x,y,z'")
    if not names:
        raise FixtureFileError(path, None, "no target rows after the header")
    return Fixture(tuple(names), np.array(points, dtype=float) * scale, tuple(lines), str(path))


@dataclass(frozen=True, eq=False)
class TipFrameFit:
    """The tip link frame identified from a fixture's targets.

    Attributes:
        tip_frame: Name of the tip link.
        tip_in_last: (4, 4) placement of the tip frame in the last chain joint frame [m].
        nominal_in_last: (4, 4) where the tip frame stays without the fixture:
            the nominal placement, relative to the calibrated last joint frame [m].
        names: (K,) the targets used (named in both the fixture and the measurements).
        designed: (K, 3) their positions in the tip frame (the fixture file) [m].
        identified: (K, 3) their identified points in the last chain joint frame [m].
        fixture: The fixture file read, or ``"<memory>"``.
    """

    tip_frame: str
    tip_in_last: np.ndarray
    nominal_in_last: np.ndarray
    names: tuple[str, ...]
    designed: np.ndarray
    identified: np.ndarray
    fixture: str = "<memory>"

    @property
    def residuals(self) -> np.ndarray:
        """(K, 3) identified point minus designed point placed by the fit [m, last joint frame]."""
        fitted = self.designed @ self.tip_in_last[:3, :3].T + self.tip_in_last[:3, 3]
        return self.identified - fitted

    @property
    def target_errors(self) -> np.ndarray:
        """(K,) distance of each identified target from its fitted designed position [m]."""
        return np.linalg.norm(self.residuals, axis=1)

    @property
    def rms(self) -> float:
        """RMS of ``target_errors`` [m]: how well the fixture drawing fits the measurements."""
        return float(np.sqrt(np.mean(self.target_errors ** 2)))

    @property
    def shift(self) -> tuple[float, float]:
        """(translation [m], rotation [rad]) of the identified tip frame from the nominal one."""
        delta = np.linalg.inv(self.nominal_in_last) @ self.tip_in_last
        return float(np.linalg.norm(delta[:3, 3])), float(np.linalg.norm(pin.log3(delta[:3, :3])))


def _kabsch(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(4, 4) the proper rigid transform taking ``source`` (K, 3) nearest to ``target`` (K, 3)."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    rotation = kabsch(source - cs, target - ct)
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, ct - rotation @ cs
    return out


def _check_spread(identified: np.ndarray, names: tuple[str, ...], source: str) -> None:
    """Refuse identified target points (K, 3) [m] that lie on a line: the measurements determine each
    of them (and the whole calibration), but not the last link's rotation about that line.

    Raises:
        CampaignError: naming the measurement file, the targets and their distance from the line.
    """
    spread = np.linalg.svd(identified - identified.mean(axis=0), compute_uv=False)
    rms_off_line = float(np.sqrt(np.sum(spread[1:] ** 2) / len(identified)))
    if rms_off_line < MIN_SPREAD:
        raise CampaignError(source, f"the measured targets {', '.join(names)} lie on a line of the last link "
                            f"({rms_off_line * 1e3:.3g} mm RMS from it, less than {MIN_SPREAD * 1e3:g} mm): the "
                            "calibration is determined, but not the tip frame's rotation about that line "
                            "(run without --fixture, or measure a target off the line)")


def fit_tip_frame(cal, fixture: Fixture) -> TipFrameFit:
    """Identify the tip link frame of ``cal`` (a ``Calibration``) from ``fixture``.

    Raises:
        FixtureFileError: a fixture target is not a measured target (its line),
            fewer than 3 targets match by name, or they are collinear
            (within ``MIN_SPREAD`` of a line).
        CampaignError: the identified targets are collinear: the measurements do not
            fix the tip frame's rotation about their line.

    Warns:
        PincalWarning: the tip link is the last joint's child and the fit puts its
            frame off the joint axis by more than ``OFF_AXIS_WARNING``.
    """
    measured = tuple(cal.measurements.targets)
    for name, line in zip(fixture.names, fixture.lines):
        if name not in measured:
            known = ", ".join(measured) if measured else "none: the measurement file has no target column"
            raise FixtureFileError(fixture.source, line, f"target {name!r} is not measured (measured targets: {known})")
    if len(fixture.names) < 3:
        raise FixtureFileError(fixture.source, None, f"{len(fixture.names)} target(s) match the measurements by name: "
                               "the tip frame needs 3 or more, not collinear")
    designed = fixture.points
    spread = np.linalg.svd(designed - designed.mean(axis=0), compute_uv=False)
    rms_off_line = float(np.sqrt(np.sum(spread[1:] ** 2) / len(designed)))
    if rms_off_line < MIN_SPREAD:
        raise FixtureFileError(fixture.source, None, f"the targets {', '.join(fixture.names)} are collinear "
                               f"({rms_off_line * 1e3:.3g} mm RMS from a line, less than {MIN_SPREAD * 1e3:g} mm): "
                               "they cannot fix the tip frame's rotation about that line")
    identified = np.array([cal.points_in_last[measured.index(name)] for name in fixture.names])
    _check_spread(identified, fixture.names, cal.measurements.source)
    fit = TipFrameFit(
        tip_frame=cal.robot.tip_frame, tip_in_last=_kabsch(designed, identified),
        nominal_in_last=cal.robot.tip_placement().homogeneous, names=fixture.names,
        designed=designed.copy(), identified=identified, fixture=fixture.source,
    )
    edit = tip_urdf_edit(cal.robot, cal.chain.placements[-1], {}, fit.tip_in_last)
    if edit.dropped_tilt > OFF_AXIS_WARNING[0] or edit.dropped_offset > OFF_AXIS_WARNING[1]:
        warnings.warn(PincalWarning(
            f"{fixture.source}: the tip link {fit.tip_frame} is the last joint's frame, but the fixture places it "
            f"{math.degrees(edit.dropped_tilt):.3f} deg tilted from the joint axis and "
            f"{edit.dropped_offset * 1e3:.3f} mm "
            "off it: are the designed positions in that link's frame? Only a screw along the axis is written"),
            stacklevel=2)
    return fit


@dataclass(frozen=True, eq=False)
class TipUrdfEdit:
    """What writing an identified tip frame changes in the URDF.

    Attributes:
        chain_last: (4, 4) new placement of the last chain joint in its parent
            joint frame, or ``None`` (unchanged) [m].
        points: Target name (``None``: the unnamed point) -> (3,) point in the
            (possibly new) last chain joint frame [m].
        fixed_joint: Name of the fixed joint whose origin changes, or ``None``.
        fixed_origin: (4, 4) its new origin, or ``None`` [m].
        dropped_tilt: Angle between the identified tip frame's rotation and the
            one written [rad] (a joint frame: the tilt from the axis; else 0).
        dropped_offset: Distance between the identified tip origin and the one
            written [m] (a joint frame: its distance from the axis; else 0).
    """

    chain_last: np.ndarray | None
    points: dict
    fixed_joint: str | None
    fixed_origin: np.ndarray | None
    dropped_tilt: float = 0.0
    dropped_offset: float = 0.0


def _about_axis(rotation: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(3, 3) the rotation about unit ``axis`` nearest (Frobenius) to ``rotation``."""
    cross = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    angle = math.atan2(float(np.sum(cross * rotation)), float(np.trace(rotation) - axis @ rotation @ axis))
    return pin.exp3(axis * angle)


def tip_urdf_edit(robot: Robot, last_placement: np.ndarray, points: dict, tip_in_last: np.ndarray) -> TipUrdfEdit:
    """The URDF edit that puts ``robot``'s tip link at ``tip_in_last`` (module docstring).

    Args:
        robot: The nominal robot.
        last_placement: (4, 4) the last chain joint's placement in its parent joint frame [m].
        points: Target name -> (3,) point in the last chain joint frame [m].
        tip_in_last: (4, 4) the tip frame's placement in the last chain joint frame [m].
    """
    tip_in_last = np.asarray(tip_in_last, dtype=float)
    model = robot.model
    last_child = model.names[robot.joint_ids[-1]]
    tree = parse_urdf_xml(robot.urdf_path)
    joints = {j.get("name"): j for j in tree.getroot().findall("joint")}
    child = joints[last_child].find("child")
    if child is not None and child.get("link") == robot.tip_frame:
        axis = robot.chain().axes[-1]
        screw = np.eye(4)
        screw[:3, :3] = _about_axis(tip_in_last[:3, :3], axis)
        screw[:3, 3] = axis * (axis @ tip_in_last[:3, 3])
        inverse = np.linalg.inv(screw)
        moved = {k: inverse[:3, :3] @ np.asarray(p, dtype=float) + inverse[:3, 3] for k, p in points.items()}
        tilt = float(np.linalg.norm(pin.log3(screw[:3, :3].T @ tip_in_last[:3, :3])))
        offset = float(np.linalg.norm(tip_in_last[:3, 3] - screw[:3, 3]))
        return TipUrdfEdit(np.asarray(last_placement) @ screw, moved, None, None, tilt, offset)
    fixed = [j for j in joints.values()
             if j.find("child") is not None and j.find("child").get("link") == robot.tip_frame]
    if not fixed or fixed[0].find("parent") is None:
        raise RobotModelError(robot.urdf_path, f"the tip link {robot.tip_frame!r} is the child of no top-level joint")
    parent = fixed[0].find("parent").get("link")
    parent_in_last = model.frames[model.getFrameId(parent, pin.FrameType.BODY)].placement.homogeneous
    return TipUrdfEdit(None, dict(points), fixed[0].get("name"), np.linalg.inv(parent_in_last) @ tip_in_last)


def nominal_tip_note(robot: Robot, points_in_last: np.ndarray, option: str = "--fixture") -> str:
    """Why the tip frame is only as good as the fixture drawing, with the calibration's numbers.

    Args:
        robot: The nominal robot.
        points_in_last: (T, 3) or (3,) the measured points in the last chain joint frame [m].
        option: How to give a fixture file, as the sentence's last words.
    """
    points = np.atleast_2d(np.asarray(points_in_last, dtype=float))
    distance = float(np.min(np.linalg.norm(points - robot.tip_placement().translation, axis=1)))
    which = "point" if len(points) == 1 else "points (the nearest)"
    lever = distance * math.radians(0.1)
    return (f"The tip link {robot.tip_frame} is not measured: its frame stays nominal relative to the measured "
            f"{which}, {distance * 1e3:.1f} mm from its origin, so it is only as good as the fixture drawing "
            f"(a fixture 0.1 mm and 0.1 deg off its drawing puts the tip frame up to "
            f"{(1e-4 + lever) * 1e3:.2f} mm and 0.1 deg off). To identify it, measure 3 or more "
            f"targets on the fixture and give their designed positions ({option}).")


def tip_note(fit: TipFrameFit, edit: TipUrdfEdit | None = None) -> str:
    """One or two sentences on an identified tip frame: targets, fit residuals, shift, what was not written."""
    moved, turned = fit.shift
    per = ", ".join(f"{n} {e * 1e3:.4f}" for n, e in zip(fit.names, fit.target_errors))
    text = (f"The tip frame {fit.tip_frame} is identified from {len(fit.names)} targets of the fixture "
            f"{Path(fit.fixture).name}: fit RMS {fit.rms * 1e3:.4f} mm ({per} mm); it moved "
            f"{moved * 1e3:.3f} mm and {math.degrees(turned):.4f} deg from its nominal place.")
    if edit is not None and edit.fixed_joint is not None:
        text += f" Written as the <origin> of the fixed joint {edit.fixed_joint}."
    elif edit is not None:
        text += (f" It is the last joint's frame: written as a screw along the joint axis, leaving out "
                 f"a tilt of {math.degrees(edit.dropped_tilt):.4f} deg and an offset of "
                 f"{edit.dropped_offset * 1e3:.4f} mm off the axis.")
    return text
