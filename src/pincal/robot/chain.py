"""The calibrated chain of a robot model: the revolute joints from the root to the tip link.

- With a tip link (``--tip``, or the arm's table entry), the chain is every
  joint from the root to it; each must be a revolute joint with limits that
  turns on its own (:func:`chain_to`).
- Without one, the chain is the longest run of revolute joints from the
  root, provided it is the only candidate (:func:`default_tip`): where the
  revolute joints branch (a humanoid's legs and arms, a legged robot, two
  revolute fingers) pincal does not guess which chain is meant, the user
  names its tip.

Refused, each with the cause and what to do:

- a **floating** (or planar) joint at the root: a free-flying base, as a
  humanoid's or a mobile robot's description has; pincal calibrates an arm
  fixed to its mounting plane;
- a chain joint that is not ``type="revolute"`` (prismatic, continuous, fixed
  are not in Pinocchio's chain; continuous has no limits);
- a chain joint that **mimics** another (``<mimic joint=...>``): its angle is
  the master's times a factor, so neither turns alone. Circle point analysis
  turns one joint at a time and fits a circle to the measured point; turning
  the master turns two chain axes at once, and no circle fits. So the chain
  is refused rather than calibrated with the two angles tied: if the joint
  really turns on its own and the tag stands for coupled *readings* (FANUC's
  J2/J3), the tag goes and the coupling is declared (``--coupling``).
"""

from __future__ import annotations

from pathlib import Path

import pinocchio as pin
from lxml import etree

from ..errors import RobotModelError
from ..geometry.kinematics import REVOLUTE_AXES

__all__ = ["chain_to", "default_tip"]

#: Pinocchio joints a URDF ``floating`` or ``planar`` joint becomes.
_FLOATING = ("JointModelFreeFlyer", "JointModelPlanar")
#: Chain ends named in a message, at most.
_ENDS_SHOWN = 8


def _urdf_joints(tree: etree._ElementTree) -> dict[str, etree._Element]:
    """The top-level URDF ``<joint>`` elements by name (``<transmission><joint>`` excluded)."""
    return {j.get("name"): j for j in tree.getroot().findall("joint")}


def _child_link(tree: etree._ElementTree, joint: str, urdf: Path) -> str:
    element = _urdf_joints(tree).get(joint)
    child = None if element is None else element.find("child")
    if child is None or not child.get("link"):
        raise RobotModelError(urdf, f"joint {joint!r} has no child link")
    return child.get("link")


def _root_link(tree: etree._ElementTree) -> str:
    """The URDF link that is no joint's child (the first such, in file order)."""
    children = {c.get("link") for j in tree.getroot().findall("joint") for c in j.findall("child")}
    links = [link.get("name") for link in tree.getroot().findall("link")]
    return next((name for name in links if name not in children), links[0] if links else "?")


def _floating_error(model: pin.Model, tree: etree._ElementTree, urdf: Path, jid: int) -> RobotModelError:
    name = model.names[jid]
    kind = _urdf_joints(tree).get(name)
    kind = "floating" if kind is None else kind.get("type", "floating")
    return RobotModelError(
        urdf,
        f"joint {name!r} attaches {_child_link(tree, name, urdf)!r} to the root as a {kind} joint (a free-flying "
        "base, as a humanoid's or a mobile robot's description has); pincal calibrates an arm fixed to its "
        "mounting plane: give the arm's own URDF (or make that joint fixed) and, if the robot has several "
        "chains, the chain's --tip LINK",
    )


def _revolute_children(model: pin.Model) -> dict[int, list[int]]:
    """{joint id (0: the root): its revolute child joints' ids}."""
    out: dict[int, list[int]] = {}
    for jid in range(1, model.njoints):
        if model.joints[jid].shortname() in REVOLUTE_AXES:
            out.setdefault(model.parents[jid], []).append(jid)
    return out


def _chain_ends(kids: dict[int, list[int]], start: int = 0) -> list[tuple[int, int]]:
    """(joint id, depth) of the last joint of every maximal revolute run from ``start``, in order."""
    out, stack = [], [(j, 1) for j in reversed(kids.get(start, []))]
    while stack:
        jid, depth = stack.pop()
        below = kids.get(jid, [])
        if not below:
            out.append((jid, depth))
        stack += [(j, depth + 1) for j in reversed(below)]
    return out


def default_tip(model: pin.Model, tree: etree._ElementTree, urdf: Path) -> str:
    """The tip link of the only longest revolute chain from the root (see the module docstring).

    Raises:
        RobotModelError: a floating root joint, no revolute joint at the root,
            or revolute joints that branch (the message lists the chain ends).
    """
    for jid in range(1, model.njoints):
        if model.parents[jid] == 0 and model.joints[jid].shortname() in _FLOATING:
            raise _floating_error(model, tree, urdf, jid)
    kids = _revolute_children(model)
    ends = _chain_ends(kids)
    if not ends:
        raise RobotModelError(urdf, f"no revolute joint is attached to the root link {_root_link(tree)!r} "
                              "(directly or by fixed joints): give the chain's --tip LINK, or the arm's own URDF")
    last = max(ends, key=lambda end: end[1])[0]
    path = [last]
    while model.parents[path[-1]] > 0:
        path.append(model.parents[path[-1]])
    for node in [0, *reversed(path[1:])]:
        if len(kids.get(node, [])) > 1:
            where = _root_link(tree) if node == 0 else _child_link(tree, model.names[node], urdf)
            names = [_child_link(tree, model.names[j], urdf) for j, _ in ends]
            shown = ", ".join(names[:_ENDS_SHOWN]) + (f" and {len(names) - _ENDS_SHOWN} more"
                                                       if len(names) > _ENDS_SHOWN else "")
            raise RobotModelError(
                urdf,
                f"the revolute joints branch at link {where!r} ({', '.join(model.names[j] for j in kids[node])}): "
                "several chains could be calibrated (a humanoid's or a legged robot's limbs, revolute fingers?) "
                f"and pincal does not guess; choose one with --tip LINK (the chains end at {shown}), "
                "or give the arm's own URDF",
            )
    return _child_link(tree, model.names[last], urdf)


def chain_to(model: pin.Model, tree: etree._ElementTree, urdf: Path, tip: str) -> list[int]:
    """The Pinocchio joint ids from the root to the ``tip`` link, base to tip, each checked.

    Raises:
        RobotModelError: the tip is not a link of the model or is fixed to the
            root; a chain joint is floating, not revolute, or mimics another.
    """
    if not model.existFrame(tip, pin.FrameType.BODY):
        raise RobotModelError(urdf, f"tip link {tip!r} is not in the model")
    frame = model.frames[model.getFrameId(tip, pin.FrameType.BODY)]
    chain = []
    jid = frame.parentJoint
    while jid > 0:
        chain.append(jid)
        jid = model.parents[jid]
    chain.reverse()
    if not chain:
        raise RobotModelError(urdf, f"tip link {tip!r} is fixed to the root: no joint to calibrate")
    joints = _urdf_joints(tree)
    for jid in chain:
        jname = model.names[jid]
        element = joints.get(jname)
        kind = "?" if element is None else element.get("type", "?")
        if model.parents[jid] == 0 and model.joints[jid].shortname() in _FLOATING:
            raise _floating_error(model, tree, urdf, jid)
        if kind != "revolute" or model.joints[jid].shortname() not in REVOLUTE_AXES:
            raise RobotModelError(
                urdf,
                f"joint {jname!r} on the chain to {tip!r} is {kind}; pincal calibrates "
                "chains of revolute joints with limits (type=\"revolute\") only",
            )
        mimic = element.find("mimic")
        if mimic is not None:
            raise RobotModelError(
                urdf,
                f"joint {jname!r} on the chain to {tip!r} mimics {mimic.get('joint')!r} (<mimic> in the URDF): "
                "it turns with that joint, so neither can be swept alone and no sweep is a circle; pincal "
                "calibrates chains whose joints turn on their own. If it does turn on its own and the tag "
                "stands for coupled readings, remove the tag and declare the coupling (--coupling "
                f"'{jname} += K * {mimic.get('joint')}'); else end the chain before it (--tip)",
            )
    return chain
