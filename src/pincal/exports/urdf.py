"""Write a robot's URDF back with corrected chain geometry, as a minimal diff.

The written file is the nominal file's text with three kinds of edit, every
other byte kept (XML declaration, comments, indentation, attribute order and
quotes, line endings, final newline), so that a review in version control
shows only what the calibration changed:

- the ``xyz`` / ``rpy`` values of each chain joint's ``<origin>`` (a joint
  without one gets one, as its first child);
- one fixed joint and link per measured point, before ``</robot>``:
  ``measured_point`` / ``measured_point_joint`` for the calibration's point,
  ``measured_point_<target>`` / ``measured_point_<target>_joint`` for named
  targets;
- with an identified tip frame (``pincal.tip_frame``), the ``<origin>`` of
  the fixed joint that carries the tip link, or for a tip link that is the
  last chain joint's child, that joint's origin (a screw along its axis);
- one provenance comment at the top (after the XML declaration): pincal version, measurement
  file and its SHA-256, UTC date, what stayed nominal, and any joint errors the geometry needs.

Joint zero offsets are part of the origins (a rotation about the joint axis), never
``<calibration>`` tags; numbers as every export writes them, a rotation near the file's in its
rpy branch (``_rpy_near``). The file is edited as text (``pincal.xmltext``) and the same edits
are made to the lxml tree; the written bytes are parsed again and must give that tree, or nothing is written.

Pinocchio merges fixed joints into its joint placements: the placement of
chain joint i in joint i-1's frame is ``F_i · origin_i``, ``F_i`` the
placement of joint i's parent link in joint i-1's frame (fixed joints
between them, unchanged). So ``origin_i = F_i⁻¹ · M_i`` for the corrected
placement ``M_i``.

(One module, past 400 lines: planning the edits, making them on the text and
on the tree, and checking one against the other are one transaction; split,
each half would have to trust the other's invariants without seeing them.)
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import RobotModelError
from ..geometry.kinematics import SerialChain
from ..identification.tip_frame import TipFrameFit, nominal_tip_note, tip_note, tip_urdf_edit
from ..robot.load import parse_urdf_xml
from ..robot.model import Robot
from ..util.output import atomic_file
from ._frames import fmt
from .joint_errors_file import joint_errors_notes
from .provenance import PROVENANCE_MARKER, comment_safe, urdf_provenance
from .xmltext import XMLTextError, apply_edits, line_prefix, match_elements, same_document, scan, whole_lines

__all__ = [
    "MEASURED_POINT", "chain_urdf", "write_calibrated_urdf", "write_chain_urdf", "write_urdf",
]

#: Name of the frame (link and fixed joint) of the measured point.
MEASURED_POINT = "measured_point"

#: Written values within this of the file's [m, rad] keep the file's text.
_SAME = 1e-12
NOMINAL_BRANCH = np.deg2rad(1.0)  #: A rotation within this of the file's [rad] keeps the file's rpy branch.
_TARGET_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\Z")
_DECLARATION = re.compile(r"<\?xml\s")


@dataclass(frozen=True)
class _Frame:
    """A measured point as a fixed frame: link, joint, parent link, xyz text."""

    link: str
    joint: str
    parent: str
    xyz: str


@dataclass(frozen=True)
class _Edits:
    """What changes: per chain joint the origin values to write (``None``:
    leave that attribute as written), whether its ``<origin>`` is new; the
    measured frames; the top-level names to drop (an older run's frames)."""

    origins: dict[str, tuple[str | None, str | None, bool]]
    frames: tuple[_Frame, ...]
    remove: frozenset[str]


def _fmt(values: np.ndarray) -> str:
    """The values as exports write them (``_frames.fmt``: round decimals kept, below 1e-15 ``0``)."""
    return " ".join(fmt(v) for v in values)


def _wrap(angles: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * np.asarray(angles, dtype=float)))


def _rpy_near(rotation: np.ndarray, old: np.ndarray | None) -> np.ndarray:
    """(3,) roll, pitch, yaw of ``rotation`` [rad]. Within ``NOMINAL_BRANCH`` of the file's
    rotation (``old``, its rpy): the triple nearest the file's numbers, of the two a rotation has
    (pitch within π/2 or past it), each angle taken within π of the file's (``3.1426``, not
    ``-3.1406``, beside ``3.14159``); else Pinocchio's. At pitch ±π/2 roll and yaw turn about one
    axis: a tilt about the third (the child's z under ``rpy="0 1.5708 0"``) has no small change."""
    rpy = pin.rpy.matrixToRpy(rotation)
    if old is None or np.linalg.norm(pin.log3(pin.rpy.rpyToMatrix(*old).T @ rotation)) > NOMINAL_BRANCH:
        return rpy
    roll, pitch, yaw = rpy
    candidates = [old + _wrap(c - old) for c in (rpy, np.array([roll + np.pi, np.pi - pitch, yaw + np.pi]))]
    return min(candidates, key=lambda c: np.abs(c - old).sum())


def _floats(text: str | None) -> np.ndarray | None:
    """(3,) values of an ``xyz``/``rpy`` attribute (absent: zeros), ``None`` if unreadable."""
    if text is None:
        return np.zeros(3)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        return None
    return values if values.shape == (3,) and np.all(np.isfinite(values)) else None


def _origin_values(origin: etree._Element | None, placement: np.ndarray) -> tuple[str | None, str | None, bool]:
    """(xyz, rpy, new) to write for an origin of (4, 4) ``placement``; a
    value that the file already says (within ``_SAME``) stays as written."""
    xyz = placement[:3, 3]
    if origin is None:
        same = np.allclose(placement, np.eye(4), rtol=0, atol=_SAME)
        return (None, None, False) if same else (_fmt(xyz), _fmt(_rpy_near(placement[:3, :3], None)), True)
    old_xyz, old_rpy = _floats(origin.get("xyz")), _floats(origin.get("rpy"))
    rpy = _rpy_near(placement[:3, :3], old_rpy)
    keep_xyz = old_xyz is not None and np.allclose(old_xyz, xyz, rtol=0, atol=_SAME)
    keep_rpy = old_rpy is not None and np.allclose(
        pin.rpy.rpyToMatrix(*old_rpy), placement[:3, :3], rtol=0, atol=_SAME)
    return (None if keep_xyz else _fmt(xyz)), (None if keep_rpy else _fmt(rpy)), False


def _top_level(tree: etree._ElementTree, tag: str) -> dict[str, etree._Element]:
    return {e.get("name"): e for e in tree.getroot().findall(tag)}


def _frame_names(target: str | None) -> tuple[str, str]:
    link = MEASURED_POINT if target is None else f"{MEASURED_POINT}_{target}"
    return link, f"{link}_joint"


def _targets(point_in_last, targets) -> dict[str | None, np.ndarray]:
    """Target name (``None``: the unnamed point) → (3,) point [m]."""
    if targets is None:
        return {} if point_in_last is None else {None: np.asarray(point_in_last, dtype=float)}
    out = {}
    for name, point in targets.items():
        if not isinstance(name, str) or not _TARGET_NAME.match(name):
            raise ValueError(f"target name {name!r}: use letters, digits, '_', '.', '-' (not first)")
        point = np.asarray(point, dtype=float)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ValueError(f"target {name!r}: expected a finite (3,) point [m], got shape {point.shape}")
        out[name] = point
    return out


def _plan(robot: Robot, chain: SerialChain, tree: etree._ElementTree, points: dict,
          tip_in_last: np.ndarray | None = None) -> _Edits:
    urdf, joints, links = robot.urdf_path, _top_level(tree, "joint"), _top_level(tree, "link")
    model = robot.model
    origins = {}
    if tip_in_last is not None:
        tip = tip_urdf_edit(robot, chain.placements[-1], points, tip_in_last)
        if tip.chain_last is not None:
            chain = SerialChain(np.concatenate([chain.placements[:-1], tip.chain_last[None]]), chain.axes)
        else:
            origins[tip.fixed_joint] = _origin_values(joints[tip.fixed_joint].find("origin"), tip.fixed_origin)
        points = tip.points
    for name, placement in zip(robot.joint_names, chain.placements):
        if name not in joints or joints[name].find("parent") is None:
            raise RobotModelError(urdf, f"chain joint {name!r} is not a top-level <joint> with a <parent>")
        parent = joints[name].find("parent").get("link")
        fixed = model.frames[model.getFrameId(parent, pin.FrameType.BODY)].placement.homogeneous
        origins[name] = _origin_values(joints[name].find("origin"), np.linalg.inv(fixed) @ placement)
    child = joints[robot.joint_names[-1]].find("child")
    if child is None or not child.get("link"):
        raise RobotModelError(urdf, f"joint {robot.joint_names[-1]!r} has no child link")
    frames = tuple(_Frame(*_frame_names(t), child.get("link"), _fmt(p)) for t, p in points.items())
    remove = set()
    frame_joints = {f.joint for f in frames}
    for f in frames:
        if f.link in links:
            users = [j.get("name") for j in tree.getroot().findall("joint")
                     if any(c.get("link") == f.link for c in j if c.tag in ("parent", "child"))]
            if not set(users) <= frame_joints:
                raise RobotModelError(urdf, f"link name {f.link!r} is taken (used by joint {users[0]!r})")
            remove.add(f.link)
        if f.joint in joints:
            old = joints[f.joint]
            if old.get("type") != "fixed" or old.find("child") is None or old.find("child").get("link") != f.link:
                raise RobotModelError(urdf, f"joint name {f.joint!r} is taken by another joint")
            remove.add(f.joint)
    return _Edits(origins, frames, frozenset(remove))


def _is_old_provenance(node) -> bool:
    return isinstance(node, etree._Comment) and (node.text or "").strip().startswith(PROVENANCE_MARKER)


def _edit_tree(tree: etree._ElementTree, edits: _Edits, comment: str | None) -> etree._ElementTree:
    """The intended tree: ``tree`` (modified in place) with ``edits`` made by lxml."""
    root = tree.getroot()
    joints = _top_level(tree, "joint")
    for name, (xyz, rpy, new) in edits.origins.items():
        origin = joints[name].find("origin")
        if new:
            origin = etree.Element("origin")
            joints[name].insert(0, origin)
        for key, value in (("xyz", xyz), ("rpy", rpy)):
            if value is not None:
                origin.set(key, value)
    for el in list(root):
        if el.tag in ("link", "joint") and el.get("name") in edits.remove:
            root.remove(el)
    for f in edits.frames:
        etree.SubElement(root, "link", name=f.link)
        joint = etree.SubElement(root, "joint", name=f.joint, type="fixed")
        etree.SubElement(joint, "parent", link=f.parent)
        etree.SubElement(joint, "child", link=f.link)
        etree.SubElement(joint, "origin", xyz=f.xyz, rpy="0 0 0")
    if comment is not None:
        for node in list(root.itersiblings(preceding=True)):
            if _is_old_provenance(node):
                root.append(node)  # a document-level node leaves only by moving
                root.remove(node)
        before = list(root.itersiblings(preceding=True))  # nearest first
        (before[-1] if before else root).addprevious(etree.Comment(comment))
    return tree


def _tag(name: str, attrs: list[tuple[str, str]], quote: str, close: str = "/>") -> str:
    return f"<{name}" + "".join(f" {k}={quote}{v}{quote}" for k, v in attrs) + close


def _edit_text(text: str, tree: etree._ElementTree, edits: _Edits, comment: str | None) -> str:
    """``text`` (which parses to ``tree``) with ``edits`` made in place."""
    spans, comments = scan(text)
    where = match_elements(text, tree, spans)
    nl = "\r\n" if "\r\n" in text else "\n"
    quotes = [a.quote for s in spans for a in s.attributes]
    quote = "'" if quotes.count("'") > quotes.count('"') else '"'
    root = tree.getroot()
    joints = _top_level(tree, "joint")
    ops: list[tuple[int, int, str]] = []  # (start, end, replacement), end exclusive
    for name, (xyz, rpy, new) in edits.origins.items():
        values = [(k, v) for k, v in (("xyz", xyz), ("rpy", rpy)) if v is not None]
        if not values:
            continue
        if new:
            at = where[joints[name]].start_tag_end
            gap = text[at:text.find("<", at)]
            lead = nl + gap.rsplit("\n", 1)[1] if "\n" in gap else ""
            ops.append((at, at, lead + _tag("origin", values, quote)))
            continue
        span = where[joints[name].find("origin")]
        for key, value in values:
            attr = span.attribute(key)
            if attr is not None:
                ops.append((attr.value_start, attr.value_end, value))
            else:
                q = span.attributes[-1].quote if span.attributes else quote
                ops.append((span.attrs_end, span.attrs_end, f" {key}={q}{value}{q}"))
    for el in root:
        if el.tag in ("link", "joint") and el.get("name") in edits.remove:
            ops.append((*whole_lines(text, where[el].start, where[el].end), ""))
    if edits.frames:
        ops.append(_frames_insertion(text, where, root, edits.frames, nl, quote))
    if comment is not None:
        root_start = where[root].start
        for c in comments:
            if c.depth < 0 and c.end <= root_start and c.text.strip().startswith(PROVENANCE_MARKER):
                ops.append((*whole_lines(text, c.start, c.end), ""))
        at = 1 if text.startswith("\ufeff") else 0
        if _DECLARATION.match(text, at):
            at = text.index("?>", at) + 2
            ops.append((at, at, f"{nl}<!--{comment.replace(chr(10), nl)}-->"))
        else:
            ops.append((at, at, f"<!--{comment.replace(chr(10), nl)}-->{nl}"))
    return apply_edits(text, ops)


def _frames_insertion(text, where, root, frames, nl, quote) -> tuple[int, int, str]:
    """The measured frames' block, indented like the file, before ``</robot>``."""
    top = [e for e in root if isinstance(e.tag, str)]
    indent = line_prefix(text, where[top[-1]].start) if top else ""
    indent = indent if not indent.strip() else "  "
    inner = indent + "  "
    for joint in reversed(root.findall("joint")):
        children = [c for c in joint if isinstance(c.tag, str)]
        prefix = line_prefix(text, where[children[0]].start) if children else "x"
        if not prefix.strip() and len(prefix) > len(indent):
            inner = prefix
            break
    lines = []
    for f in frames:
        lines += [
            indent + _tag("link", [("name", f.link)], quote),
            indent + _tag("joint", [("name", f.joint), ("type", "fixed")], quote, ">"),
            inner + _tag("parent", [("link", f.parent)], quote),
            inner + _tag("child", [("link", f.link)], quote),
            inner + _tag("origin", [("xyz", f.xyz), ("rpy", "0 0 0")], quote),
            indent + "</joint>",
        ]
    close = text.rindex("</", 0, where[root].end)
    prefix = line_prefix(text, close)
    if not prefix.strip():
        at = close - len(prefix)
        return at, at, "".join(line + nl for line in lines)
    return close, close, nl + nl.join(lines) + nl


def chain_urdf(
    robot: Robot,
    chain: SerialChain,
    point_in_last: np.ndarray | None = None,
    *,
    targets: Mapping[str, np.ndarray] | None = None,
    tip_in_last: np.ndarray | None = None,
) -> etree._ElementTree:
    """The robot's URDF tree with the chain joint origins of ``chain``.

    Args:
        robot: The nominal robot (its URDF is re-read; it is not modified).
        chain: Corrected chain, root frame = the URDF's root link.
        point_in_last: (3,) measured point in the last chain joint frame [m],
            written as the fixed frame ``measured_point``; ``None`` for none.
        targets: Instead of ``point_in_last``: target name → (3,) point in
            the last chain joint frame [m], frames ``measured_point_<name>``.
        tip_in_last: (4, 4) identified placement of the tip link frame in the
            last chain joint frame [m] (``tip_frame.fit_tip_frame``); ``None``:
            the tip frame stays nominal relative to the last joint frame.
    """
    tree = parse_urdf_xml(robot.urdf_path)
    return _edit_tree(tree, _plan(robot, chain, tree, _targets(point_in_last, targets), tip_in_last), None)


def write_chain_urdf(
    robot: Robot,
    chain: SerialChain,
    path: str | Path,
    *,
    point_in_last: np.ndarray | None = None,
    targets: Mapping[str, np.ndarray] | None = None,
    tip_in_last: np.ndarray | None = None,
    comment: str | None = None,
) -> None:
    """Write the robot's URDF file with ``chain``'s joint origins, as a minimal text diff.

    The file's text is edited in place (see the module docstring); the
    written bytes are parsed again and must equal ``chain_urdf``'s tree (plus
    ``comment``), else nothing is written. Atomic: a temporary file, renamed.

    Args:
        robot, chain, point_in_last, targets, tip_in_last: As in ``chain_urdf``.
        path: Output file.
        comment: Text of a comment put first (after the XML declaration),
            replacing an older pincal provenance comment; ``None`` for none.

    Raises:
        RobotModelError: the URDF cannot be read, decoded or edited safely.
    """
    urdf = robot.urdf_path
    tree = parse_urdf_xml(urdf)
    encoding = tree.docinfo.encoding or "UTF-8"
    try:
        text = urdf.read_bytes().decode(encoding)
    except (LookupError, UnicodeDecodeError) as exc:
        raise RobotModelError(urdf, f"cannot decode the file as {encoding}: {exc}") from None
    if comment is not None:
        comment = comment_safe(comment).encode(encoding, "replace").decode(encoding)
    edits = _plan(robot, chain, tree, _targets(point_in_last, targets), tip_in_last)
    try:
        new_text = _edit_text(text, tree, edits, comment)
    except XMLTextError as exc:
        raise RobotModelError(urdf, f"cannot edit the URDF text in place: {exc}") from None
    intended = _edit_tree(tree, edits, comment)
    with atomic_file(path) as tmp:
        tmp.write_bytes(new_text.encode(encoding))
        diff = same_document(parse_urdf_xml(tmp), intended)
        if diff is not None:
            raise RobotModelError(urdf, f"the edited text does not give the intended tree ({diff}); nothing written")


def write_urdf(tree: etree._ElementTree, path: str | Path) -> None:
    """Write ``tree`` to ``path`` atomically, re-serialised by lxml (not a minimal diff)."""
    with atomic_file(path) as tmp:
        tree.write(str(tmp), encoding="utf-8", xml_declaration=True)


def write_calibrated_urdf(
    cal,
    path: str | Path,
    *,
    source: str | Path | None = None,
    targets: Mapping[str, np.ndarray] | None = None,
    when: datetime | None = None,
    tip: TipFrameFit | None = None,
) -> None:
    """Write the calibrated URDF of a ``Calibration`` (root = identified base frame).

    A minimal diff of the nominal URDF (module docstring) with a provenance comment.

    Args:
        cal: The calibration.
        path: Output file.
        source: The measurement file, hashed into the comment; default: the
            file ``cal.measurements`` were read from, if it still exists.
        targets: Target name → (3,) point in the last chain joint frame [m],
            written as ``measured_point_<name>``; default: every target of
            ``cal`` (one frame per named target; a file without target names:
            ``cal.point_in_last`` as ``measured_point``).
        when: Date of the calibration (naive: local time); default: now.
        tip: The identified tip frame (``tip_frame.fit_tip_frame``), written
            into the URDF; ``None``: it stays nominal (the comment says so).

    Raises:
        RobotModelError: the nominal URDF cannot be edited safely.
        MeasurementFileError: ``source`` cannot be read.
        ValueError: a target name or point is malformed.
    """
    digest = None
    if source is None and cal.measurements.source != "<memory>" and Path(cal.measurements.source).is_file():
        source, digest = cal.measurements.source, cal.measurements.sha256  # hashed when it was read
    if targets is None and cal.measurements.targets:
        targets = dict(zip(cal.measurements.targets, cal.points_in_last))
    points = _targets(cal.point_in_last, targets)
    notes = {
        "none": ("Base: the measurements hold no base information: the base tilt, the height of frame 1 "
                 "on axis 1 and the heading about it are the nominal robot's.",),
        "device": ("Base: the root frame is the measuring device's frame (registered to the robot base "
                   "before measuring).",),
    }.get(cal.measurements.base_frame, ()) + joint_errors_notes(cal.joint_errors)
    if tip is None:
        note = nominal_tip_note(cal.robot, np.array(list(points.values())), "a fixture file to pincal identify")
    else:
        note = tip_note(tip, tip_urdf_edit(cal.robot, cal.chain.placements[-1], points, tip.tip_in_last))
    comment = urdf_provenance(cal.robot, [_frame_names(t)[0] for t in points], source, when=when, tip=note,
                              notes=notes, digest=digest)
    write_chain_urdf(cal.robot, cal.chain, path, point_in_last=cal.point_in_last, targets=targets,
                     tip_in_last=None if tip is None else tip.tip_in_last, comment=comment)
