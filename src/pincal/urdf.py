"""Write a robot's URDF back with corrected chain geometry.

Only the ``<origin>`` of each chain joint changes, plus a fixed joint and
link ``measured_point`` on the last chain link; visuals, collisions,
inertials, limits, transmissions, gazebo blocks, comments and mesh URIs stay
byte for byte as parsed. Joint zero offsets are part of the origins (a
rotation about the joint axis), never ``<calibration>`` tags.

Pinocchio merges fixed joints into its joint placements: the placement of
chain joint i in joint i-1's frame is ``F_i · origin_i``, ``F_i`` the
placement of joint i's parent link in joint i-1's frame (fixed joints
between them, unchanged). So ``origin_i = F_i⁻¹ · M_i`` for the corrected
placement ``M_i``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from .kinematics import SerialChain
from .output import atomic_file
from .robots import Robot, parse_urdf_xml

__all__ = ["MEASURED_POINT", "chain_urdf", "write_calibrated_urdf", "write_urdf"]

#: Name of the frame (link and fixed joint) of the measured point.
MEASURED_POINT = "measured_point"


def _fmt(values: np.ndarray) -> str:
    return " ".join(repr(float(v)) if v != 0 else "0" for v in values)


def _set_origin(joint: etree._Element, placement: np.ndarray) -> None:
    origin = joint.find("origin")
    if origin is None:
        origin = etree.Element("origin")
        joint.insert(0, origin)
    origin.set("xyz", _fmt(placement[:3, 3]))
    origin.set("rpy", _fmt(pin.rpy.matrixToRpy(placement[:3, :3])))


def _top_level_joints(tree: etree._ElementTree) -> dict[str, etree._Element]:
    return {j.get("name"): j for j in tree.getroot().findall("joint")}


def _parent_link_placement(robot: Robot, joint_name: str, tree: etree._ElementTree) -> np.ndarray:
    """(4, 4) placement of a chain joint's parent link in the previous chain joint's frame."""
    parent = _top_level_joints(tree)[joint_name].find("parent").get("link")
    model = robot.model
    return model.frames[model.getFrameId(parent, pin.FrameType.BODY)].placement.homogeneous


def chain_urdf(
    robot: Robot, chain: SerialChain, point_in_last: np.ndarray | None = None
) -> etree._ElementTree:
    """The robot's URDF tree with the chain joint origins of ``chain``.

    Args:
        robot: The nominal robot (its URDF is re-read; it is not modified).
        chain: Corrected chain, root frame = the URDF's root link.
        point_in_last: (3,) measured point in the last chain joint frame [m],
            written as the fixed frame ``measured_point``; ``None`` for none.
    """
    tree = parse_urdf_xml(robot.urdf_path)
    joints = _top_level_joints(tree)
    for name, placement in zip(robot.joint_names, chain.placements):
        fixed = _parent_link_placement(robot, name, tree)
        _set_origin(joints[name], np.linalg.inv(fixed) @ placement)
    if point_in_last is not None:
        _add_measured_point(tree, joints[robot.joint_names[-1]].find("child").get("link"), point_in_last)
    return tree


def _add_measured_point(tree: etree._ElementTree, parent_link: str, point: np.ndarray) -> None:
    root = tree.getroot()
    for old in root.findall("joint") + root.findall("link"):
        if old.get("name") in (MEASURED_POINT, f"{MEASURED_POINT}_joint"):
            root.remove(old)
    tail = root[-1].tail if len(root) else "\n"
    link = etree.SubElement(root, "link", name=MEASURED_POINT)
    joint = etree.SubElement(root, "joint", name=f"{MEASURED_POINT}_joint", type="fixed")
    etree.SubElement(joint, "parent", link=parent_link)
    etree.SubElement(joint, "child", link=MEASURED_POINT)
    etree.SubElement(joint, "origin", xyz=_fmt(np.asarray(point, dtype=float)), rpy="0 0 0")
    link.tail = joint.tail = tail
    # Readable layout for the two new elements.
    joint.text = "\n    "
    for child in joint:
        child.tail = "\n    "
    joint[-1].tail = "\n  "


def write_urdf(tree: etree._ElementTree, path: str | Path) -> None:
    """Write ``tree`` to ``path`` atomically (temporary file, then rename)."""
    with atomic_file(path) as tmp:
        tree.write(str(tmp), encoding="utf-8", xml_declaration=True)


def write_calibrated_urdf(cal, path: str | Path) -> None:
    """Write the calibrated URDF of a ``Calibration`` (root = identified base frame)."""
    write_urdf(chain_urdf(cal.robot, cal.chain, cal.point_in_last), path)
