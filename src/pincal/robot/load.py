"""Load a nominal robot: ``kr5``, an arm by name, a URDF path or a xacro path.

Names are pincal's own table (:data:`ARM_LOADERS`) of serial arms with a
revolute chain, matched case-insensitively; each maps to an
example-robot-data loader class checked against its URDF file by the tests
(the upstream ``ROBOTS`` table is not used: in 5.0.0 it maps ``ur3`` to the
UR5). Humanoids, quadrupeds and mobile bases are refused by name, since
their "longest revolute chain" would be a leg; their URDFs still load by path.

The UR e-series (``ur3e``, ``ur5e``, ``ur10e``, ``ur16e``, ...) and UR20/UR30 are
not in example-robot-data 5.0.0: their names are refused with the way to give
their URDF (:data:`UR_E_SERIES`).

A path ending in ``.xacro`` is a program (xacro evaluates Python): it is
expanded, in-process by the ``xacro`` package (:mod:`pincal.robot.xacro`), only
with ``allow_xacro=True`` (``--allow-xacro``), its ``$(arg name)`` from
``xacro_args`` and ``$(find pkg)`` from the package folders (``package_dirs``
then ``ROS_PACKAGE_PATH``, see :mod:`pincal.robot.packages`).
The expanded URDF is written to a per-process temporary folder (removed at
exit), so that ``Robot.urdf_path`` is a plain URDF file for the URDF writer
and the viewer while ``Robot.source_path`` keeps the xacro file. A ``.urdf``
that still holds xacro is refused with a hint.

The calibrated chain is the revolute joints from the root to the tip link;
other branches (fingers, sensors) stay in the model but out of the chain.
Without a tip, the chain is the longest run of revolute joints from the root,
if it is the only one: where the revolute joints branch (a humanoid's legs
and arms, two revolute fingers) the user names the tip. Refused, each with
what to do: a floating root joint (a free-flying base), a chain joint that is
not revolute, and a chain joint that mimics another (``<mimic>``: it cannot
turn alone, so no sweep of it or its master is a circle).
URDF files are parsed by lxml with entity expansion and network access off
before Pinocchio sees them.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin
from lxml import etree

from ..errors import RobotModelError
from .chain import chain_to, default_tip
from .model import Robot
from .packages import mesh_package_dirs, resolve_package_uri
from .xacro import XACRO_HINT, check_not_xacro, check_xacro_allowed, expand_xacro, expanded_urdf_file

__all__ = [
    "ARM_LOADERS", "UR_E_SERIES", "expand_xacro", "load_robot", "parse_urdf_xml", "resolve_package_uri",
    "robot_names",
]

#: The deepest joint tree loaded (joints from the root to the farthest link). Pinocchio's URDF
#: parser recurses once per level and overflows the stack between 3000 and 4000 levels (8 MiB,
#: the usual stack); no arm comes near 1000.
MAX_TREE_DEPTH = 1000

#: URDFs shipped with pincal (a link to the repository's top-level ``urdf/``).
_PINCAL_URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"


def _rtb_data_kuka_dir() -> str | None:
    """Folder holding the ``kuka_kr5`` mesh package of the installed rtb-data."""
    try:
        import rtbdata
    except ImportError:
        return None
    folder = Path(rtbdata.__file__).resolve().parent / "xacro" / "kuka_description"
    return str(folder) if (folder / "kuka_kr5").is_dir() else None


#: pincal's robot names: arm name -> (example-robot-data loader class, default tip link
#: or ``None`` for the end of the longest revolute chain). Serial arms only; grippers'
#: joints are left out of the chain by the default tip. ``kr5`` is pincal's own URDF.
ARM_LOADERS: dict[str, tuple[str, str | None]] = {
    "panda": ("PandaLoader", None),
    "panda_collision": ("PandaLoaderCollision", None),
    "so100": ("SO100Loader", "gripper"),
    "so101": ("SO101Loader", "gripper_link"),
    "ur3": ("UR3Loader", None),
    "ur3_gripper": ("UR3GripperLoader", None),
    "ur3_limited": ("UR3LimitedLoader", None),
    "ur5": ("UR5Loader", None),
    "ur5_gripper": ("UR5GripperLoader", None),
    "ur5_limited": ("UR5LimitedLoader", None),
    "ur10": ("UR10Loader", None),
    "ur10_limited": ("UR10LimitedLoader", None),
    "xarm7": ("xArm7Loader", None),
    "z1": ("Z1Loader", "link06"),
}


#: Universal Robots arms example-robot-data 5.0.0 does not ship (no loader, no URDF file):
#: refused by name with the way to give their URDF.
UR_E_SERIES = ("ur3e", "ur5e", "ur7e", "ur10e", "ur12e", "ur15", "ur16e", "ur20", "ur30")


def robot_names() -> list[str]:
    """Names ``load_robot`` accepts besides paths (lower case; matched case-insensitively)."""
    return sorted({"kr5", *ARM_LOADERS})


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


@dataclass(frozen=True)
class _Source:
    """Where a robot comes from: its URDF, package folders, default tip, xacro file if any."""

    name: str
    urdf: Path
    package_dirs: tuple[str, ...]
    tip: str | None = None
    xacro: Path | None = None
    xacro_args: tuple[tuple[str, str], ...] = ()


def _looks_like_path(text: str) -> bool:
    """A URDF/xacro suffix, a folder in it, or an existing file: a path, not a name."""
    suffix = Path(text).suffix.lower()
    return suffix in (".urdf", ".xml", ".xacro") or "/" in text or Path(text).is_file()


def _resolve_source(source: str | Path, package_dirs: tuple[str, ...], allow_xacro: bool = False,
                    xacro_args: tuple[tuple[str, str], ...] = ()) -> _Source:
    """Name, URDF path, package dirs and default tip of a robot name or a path (a xacro file
    expanded if ``allow_xacro``, with ``xacro_args``)."""
    text = str(source)
    if isinstance(source, Path) or _looks_like_path(text):
        path = Path(text)
        # package:// URIs resolve from the given folders, the file's parents and the usual places.
        dirs = [*package_dirs, *(str(p) for p in path.resolve().parents[:4])]
        kuka = _rtb_data_kuka_dir()
        if kuka:
            dirs.append(kuka)
        dirs.append(_example_robot_data_share())
        if path.suffix.lower() == ".xacro":
            if not path.is_file():
                raise RobotModelError(path, "no such xacro file")
            check_xacro_allowed(path, allow_xacro)
            stem = path.name[: -len(".xacro")]
            stem = stem[: -len(".urdf")] if stem.lower().endswith(".urdf") else stem
            urdf = expanded_urdf_file(stem, expand_xacro(path, package_dirs, xacro_args))
            return _Source(stem, urdf, mesh_package_dirs(dirs), xacro=path, xacro_args=tuple(xacro_args))
        if xacro_args:
            raise RobotModelError(path, "xacro arguments are given, but this is not a .xacro file")
        return _Source(path.stem, path, mesh_package_dirs(dirs))
    if xacro_args:
        raise RobotModelError(text, "xacro arguments are given, but this is a robot name, not a .xacro file")
    key = text.lower()
    if key == "kr5":
        kuka = _rtb_data_kuka_dir()
        dirs = [*package_dirs, *([kuka] if kuka else [])]
        return _Source("kr5", _PINCAL_URDF_DIR / "kr5_arc.urdf", mesh_package_dirs(dirs))
    if key not in ARM_LOADERS:
        raise RobotModelError(text, _unknown_name_reason(key))
    import example_robot_data.robots_loader as erd

    loader_name, tip = ARM_LOADERS[key]
    loader = getattr(erd, loader_name)
    share = _example_robot_data_share()
    robots_dir = Path(share) / "example-robot-data" / "robots"
    urdf = robots_dir / loader.path / loader.urdf_subpath / loader.urdf_filename
    return _Source(key, urdf, mesh_package_dirs([*package_dirs, share]), tip=tip)


def _unknown_name_reason(key: str) -> str:
    """Why a name is refused, with the closest arm names (difflib), or how to give a UR e-series' URDF."""
    if key in UR_E_SERIES:
        return (
            "example-robot-data 5.0.0 has no model of this Universal Robots arm (only ur3, ur5, ur10); "
            "give its URDF: --urdf ur.urdf (e.g. expanded from Universal Robots' ur_description: "
            "xacro urdf/ur.urdf.xacro ur_type:=" + key + " name:=ur > ur.urdf), or that xacro file itself: "
            "--urdf ur_description/urdf/ur.urdf.xacro --allow-xacro --xacro-arg ur_type:=" + key
            + " --xacro-arg name:=ur --package-dir DIR"
        )
    names = robot_names()
    close = difflib.get_close_matches(key, names, n=3, cutoff=0.5)
    hint = f"did you mean {', '.join(close)}?" if close else f"the arms are {', '.join(names)}."
    from example_robot_data.robots_loader import ROBOTS

    if key in {k.lower() for k in ROBOTS}:
        return (
            "not among the arms pincal loads by name (example-robot-data has it, but humanoids, "
            f"legged and mobile robots are left out); {hint} Or give its URDF (--urdf) and the chain's --tip"
        )
    return f"unknown robot; {hint} Or give a URDF path (--urdf)"


def _example_robot_data_share() -> str:
    from example_robot_data.robots_loader import getModelPath

    robots = Path(getModelPath("ur_description/urdf/ur5_robot.urdf")).resolve()
    return str(robots.parent.parent)


def load_robot(
    source: str | Path,
    tip: str | None = None,
    package_dirs: tuple[str | Path, ...] | list[str | Path] = (),
    *,
    allow_xacro: bool = False,
    xacro_args: tuple[tuple[str, str], ...] = (),
) -> Robot:
    """Load a nominal robot and find its calibrated chain.

    Args:
        source: ``"kr5"``, an arm name of :func:`robot_names` (any case:
            ``"UR5"``, ``"panda"``...), a URDF path, or a xacro path (ending
            in ``.xacro``; expanded by :func:`expand_xacro` if ``allow_xacro``).
        tip: Tip link of the chain; default: the arm's table entry, else the
            child link of the last joint of the only longest revolute chain
            from the root (``chain.default_tip``).
        package_dirs: Folders where ``$(find pkg)`` and ``package://pkg``
            resolve, searched before ``ROS_PACKAGE_PATH``'s.
        allow_xacro: Run xacro on a ``.xacro`` source (it evaluates Python and
            reads files); ``False`` refuses one.
        xacro_args: ``(name, value)`` pairs for the xacro file's ``$(arg name)``
            (``xacro.parse_xacro_args`` reads ``name:=value``).

    Raises:
        RobotModelError: unknown name (with the closest names, or how to give a
            UR e-series' URDF), unreadable URDF, xacro not allowed or failing,
            URDF holding xacro macros, floating root, branching chains without
            a tip, unsupported or mimic joint in the chain, tip link not in the model.
        PackageNotFoundError: a ``$(find pkg)`` names a package in no folder.
    """
    resolved = _resolve_source(source, tuple(str(d) for d in package_dirs), allow_xacro, tuple(xacro_args))
    name, urdf, package_dirs = resolved.name, resolved.urdf, resolved.package_dirs
    tip = tip if tip is not None else resolved.tip
    tree, model = _build_model(resolved, urdf)
    tip = default_tip(model, tree, urdf) if tip is None else tip
    chain = chain_to(model, tree, urdf, tip)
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
        source_path=resolved.xacro if resolved.xacro is not None else Path(urdf),
        xacro_args=resolved.xacro_args,
    )


def _build_model(resolved: _Source, urdf: Path) -> tuple[etree._ElementTree, pin.Model]:
    """The URDF, parsed safely, and Pinocchio's model of it."""
    try:
        tree = parse_urdf_xml(urdf)
    except RobotModelError as exc:
        if resolved.xacro is None and "Namespace prefix xacro" in exc.reason:
            raise RobotModelError(urdf, f"{exc.reason}: {XACRO_HINT}") from None
        raise
    if resolved.xacro is None:
        check_not_xacro(tree, urdf)
    _check_tree_depth(tree, urdf)
    xml = etree.tostring(tree, encoding="unicode")
    try:
        return tree, pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(urdf, f"Pinocchio cannot build the model: {exc}") from None


def _check_tree_depth(tree: etree._ElementTree, urdf: Path) -> None:
    """Refuse a joint tree deeper than ``MAX_TREE_DEPTH`` (or with a loop) before Pinocchio sees it."""
    parent = {}
    for joint in tree.getroot().findall("joint"):
        p, c = joint.find("parent"), joint.find("child")
        if p is not None and c is not None:
            parent[c.get("link")] = p.get("link")
    depth: dict[str, int] = {}
    for link in parent:
        path = []
        while link in parent and link not in depth:
            path.append(link)
            link = parent[link]
            if len(path) > len(parent):
                raise RobotModelError(urdf, f"the joints form a loop through link {link!r}: not a tree")
        known = depth.get(link, 0)
        for k, name in enumerate(reversed(path), start=1):
            depth[name] = known + k
    deepest = max(depth.values(), default=0)
    if deepest > MAX_TREE_DEPTH:
        raise RobotModelError(urdf, f"its joint tree is {deepest} joints deep; pincal loads trees up to "
                              f"{MAX_TREE_DEPTH} deep (Pinocchio's URDF parser recurses once per level)")

