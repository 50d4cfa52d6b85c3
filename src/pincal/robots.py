"""Load a nominal robot: ``kr5``, an example-robot-data arm by name, or a URDF path.

The calibrated chain is the revolute joints from the root to the tip link;
other branches (fingers, sensors) stay in the model but out of the chain.
URDF files are parsed by lxml with entity expansion and network access off
before Pinocchio sees them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from .errors import RobotModelError
from .kinematics import REVOLUTE_AXES as _REVOLUTE_AXES
from .kinematics import SerialChain

__all__ = ["Robot", "load_robot", "parse_urdf_xml", "robot_names"]

#: URDFs shipped with pincal (a link to the repository's top-level ``urdf/``).
_PINCAL_URDF_DIR = Path(__file__).resolve().parent / "urdf"



def _rtb_data_kuka_dir() -> str | None:
    """Folder holding the ``kuka_kr5`` mesh package of the installed rtb-data."""
    try:
        import rtbdata
    except ImportError:
        return None
    folder = Path(rtbdata.__file__).resolve().parent / "xacro" / "kuka_description"
    return str(folder) if (folder / "kuka_kr5").is_dir() else None


def robot_names() -> list[str]:
    """Names ``load_robot`` accepts besides URDF paths."""
    from example_robot_data.robots_loader import ROBOTS

    return sorted({"kr5", *ROBOTS})


@dataclass(frozen=True, eq=False)
class Robot:
    """A nominal robot and its calibrated chain.

    Attributes:
        name: Robot name or URDF file stem.
        urdf_path: The URDF the model was built from.
        package_dirs: Folders where ``package://`` mesh URIs resolve.
        model: The Pinocchio model (all joints, chain or not).
        joint_names: Chain joint names, base to tip, as in the URDF.
        joint_ids: Pinocchio joint ids of the chain, base to tip.
        tip_frame: Name of the tip link (a Pinocchio body frame).
        lower: (n,) joint lower limits [rad].
        upper: (n,) joint upper limits [rad].
    """

    name: str
    urdf_path: Path
    package_dirs: tuple[str, ...]
    model: pin.Model
    joint_names: tuple[str, ...]
    joint_ids: tuple[int, ...]
    tip_frame: str
    lower: np.ndarray
    upper: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.joint_ids)

    @property
    def q_indices(self) -> np.ndarray:
        """(n,) index of each chain joint in the model's configuration vector."""
        return np.array([self.model.joints[j].idx_q for j in self.joint_ids])

    @property
    def reach(self) -> float:
        """Upper bound of the tip's distance from the root [m]: the chain's
        link lengths added up, tip offset included."""
        lengths = np.linalg.norm(self.chain().placements[:, :3, 3], axis=1).sum()
        return float(lengths + np.linalg.norm(self.tip_placement().translation))

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Model configuration (nq,) with the chain at ``q`` (n,) [rad], the rest neutral."""
        full = pin.neutral(self.model)
        full[self.q_indices] = q
        return full

    def chain(self) -> SerialChain:
        """The chain as a vectorised kinematic model (root frame = model world)."""
        return SerialChain.from_model(self.model, self.joint_ids)

    def tip_placement(self) -> pin.SE3:
        """Placement of the tip frame in the last chain joint frame."""
        frame = self.model.frames[self.model.getFrameId(self.tip_frame)]
        return frame.placement

    def with_model(self, model: pin.Model) -> "Robot":
        """A copy of this robot on another model of the same structure."""
        return Robot(
            self.name, self.urdf_path, self.package_dirs, model, self.joint_names,
            self.joint_ids, self.tip_frame, self.lower.copy(), self.upper.copy(),
        )


def parse_urdf_xml(path: str | Path) -> etree._ElementTree:
    """Parse a URDF safely: no entity expansion, no network, no DTD loading.

    Raises:
        RobotModelError: missing file or malformed XML.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotModelError(path, "no such URDF file")
    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False,
        dtd_validation=False, huge_tree=False, remove_blank_text=False,
    )
    try:
        tree = etree.parse(str(path), parser)
    except etree.XMLSyntaxError as exc:
        raise RobotModelError(path, f"malformed XML: {exc}") from None
    except OSError as exc:
        raise RobotModelError(path, f"cannot read: {exc}") from None
    if tree.docinfo.internalDTD is not None and tree.docinfo.internalDTD.entities():
        raise RobotModelError(path, "XML entity declarations are not allowed in a URDF")
    root = tree.getroot()
    if root.tag != "robot":
        raise RobotModelError(path, f"root element is <{root.tag}>, expected <robot>")
    return tree


def _resolve_source(source: str | Path) -> tuple[str, Path, tuple[str, ...]]:
    """(name, URDF path, package dirs) of a robot name or URDF path."""
    text = str(source)
    if text == "kr5":
        dirs = _rtb_data_kuka_dir()
        return "kr5", _PINCAL_URDF_DIR / "kr5_arc.urdf", (dirs,) if dirs else ()
    path = Path(text)
    if path.suffix.lower() in (".urdf", ".xml") or path.exists():
        # package:// URIs resolve from the URDF's parents and the usual places.
        dirs = [str(p) for p in path.resolve().parents][:4]
        kuka = _rtb_data_kuka_dir()
        if kuka:
            dirs.append(kuka)
        dirs.append(_example_robot_data_share())
        return path.stem, path, tuple(dirs)
    from example_robot_data.robots_loader import ROBOTS

    if text not in ROBOTS:
        raise RobotModelError(
            text, f"unknown robot; use a URDF path or one of: {', '.join(robot_names())}"
        )
    loader = ROBOTS[text]
    robots_dir = Path(_example_robot_data_share()) / "example-robot-data" / "robots"
    urdf = robots_dir / loader.path / loader.urdf_subpath / loader.urdf_filename
    return text, urdf, (_example_robot_data_share(),)


def _example_robot_data_share() -> str:
    from example_robot_data.robots_loader import getModelPath

    robots = Path(getModelPath("ur_description/urdf/ur5_robot.urdf")).resolve()
    return str(robots.parent.parent)


def _default_tip(model: pin.Model) -> int:
    """Joint id ending the longest chain of revolute joints from the root."""
    best, best_depth = 0, 0
    for jid in range(1, model.njoints):
        depth, j = 0, jid
        while j > 0 and model.joints[j].shortname() in _REVOLUTE_AXES:
            depth += 1
            j = model.parents[j]
        if j == 0 and depth > best_depth:
            best, best_depth = jid, depth
    return best


def load_robot(source: str | Path, tip: str | None = None) -> Robot:
    """Load a nominal robot and find its calibrated chain.

    Args:
        source: ``"kr5"``, an example-robot-data name (``"ur5"``, ``"panda"``...)
            or a URDF path.
        tip: Tip link of the chain; default: the child link of the last joint
            of the longest revolute chain from the root.

    Raises:
        RobotModelError: unknown name, unreadable URDF, unsupported joint in
            the chain, tip link not in the model.
    """
    name, urdf, package_dirs = _resolve_source(source)
    tree = parse_urdf_xml(urdf)
    xml = etree.tostring(tree, encoding="unicode")
    try:
        model = pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(urdf, f"Pinocchio cannot build the model: {exc}") from None
    if tip is None:
        last = _default_tip(model)
        if last == 0:
            raise RobotModelError(urdf, "no revolute joint attached to the root")
        tip = _child_link(tree, model.names[last], urdf)
    if not model.existFrame(tip):
        raise RobotModelError(urdf, f"tip link {tip!r} is not in the model")
    frame = model.frames[model.getFrameId(tip)]
    chain = []
    jid = frame.parentJoint
    while jid > 0:
        chain.append(jid)
        jid = model.parents[jid]
    chain.reverse()
    if not chain:
        raise RobotModelError(urdf, f"tip link {tip!r} is fixed to the root: no joint to calibrate")
    kinds = _joint_types(tree)
    for jid in chain:
        jname = model.names[jid]
        kind = kinds.get(jname, "?")
        if kind != "revolute" or model.joints[jid].shortname() not in _REVOLUTE_AXES:
            raise RobotModelError(
                urdf,
                f"joint {jname!r} on the chain to {tip!r} is {kind}; pincal calibrates "
                "chains of revolute joints with limits (type=\"revolute\") only",
            )
    idx = [model.joints[j].idx_q for j in chain]
    return Robot(
        name=name,
        urdf_path=Path(urdf),
        package_dirs=package_dirs,
        model=model,
        joint_names=tuple(model.names[j] for j in chain),
        joint_ids=tuple(chain),
        tip_frame=tip,
        lower=model.lowerPositionLimit[idx].copy(),
        upper=model.upperPositionLimit[idx].copy(),
    )


def _joint_types(tree: etree._ElementTree) -> dict[str, str]:
    """Type of each top-level URDF joint (``<transmission><joint>`` excluded)."""
    return {j.get("name"): j.get("type", "?") for j in tree.getroot().findall("joint")}


def _child_link(tree: etree._ElementTree, joint: str, urdf: Path) -> str:
    for j in tree.getroot().findall("joint"):
        if j.get("name") == joint:
            child = j.find("child")
            if child is not None and child.get("link"):
                return child.get("link")
    raise RobotModelError(urdf, f"joint {joint!r} has no child link")


def joint_axis_local(model: pin.Model, joint_id: int) -> np.ndarray:
    """(3,) unit axis of a revolute chain joint in its own frame."""
    return np.array(_REVOLUTE_AXES[model.joints[joint_id].shortname()])
