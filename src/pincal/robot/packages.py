"""ROS-style packages: find ``pkg`` for ``$(find pkg)`` and ``package://pkg/...`` URIs.

A package is found in the given folders (``--package-dir``) first, then in
the colon-separated folders of the ``ROS_PACKAGE_PATH`` environment
variable. For each folder ``D``, in order, package ``pkg`` is:

1. ``D`` itself if ``D`` is named ``pkg`` (the package folder given directly);
2. ``D/pkg`` if it is a folder (``D`` holds packages, e.g. a workspace ``src``);
3. the first folder named ``pkg`` holding a ``package.xml`` at most two
   levels below ``D`` (``src/universal_robot/ur_description``), folders
   searched in sorted order.

The package is known by its folder name (ROS's convention); the ``<name>``
inside ``package.xml`` is not read, and the search does not crawl deeper
than two levels, so a large tree costs little. A package name is one folder
name (not ``.`` or ``..``), and a ``package://pkg/rel`` URI names a file
inside the package folder: a ``rel`` that leaves it (``../../x``, an
absolute path) is refused, so that a URDF cannot make the viewer read files
outside its packages. The check is on the path as written, not on where
symbolic links inside the package lead (a ``colcon --symlink-install``
workspace links its package files into the sources).
"""

from __future__ import annotations

import copy
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from lxml import etree

from ..errors import PackageNotFoundError, RobotModelError

__all__ = [
    "PackageNotFoundError",
    "absolute_mesh_uris",
    "find_package",
    "mesh_package_dirs",
    "resolve_package_uri",
    "ros_package_path",
]

_PACKAGE_SCHEME = "package://"
_FILE_SCHEME = "file://"


def ros_package_path() -> tuple[str, ...]:
    """The folders of ``ROS_PACKAGE_PATH`` (``os.pathsep``-separated), empty entries dropped."""
    return tuple(p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p)


def _search_dirs(package_dirs: Iterable[str | Path]) -> list[Path]:
    """The given folders, then ``ROS_PACKAGE_PATH``'s, absolute, without repeats, in order."""
    seen: dict[str, Path] = {}
    for d in (*package_dirs, *ros_package_path()):
        folder = Path(d).absolute()
        seen.setdefault(str(folder), folder)
    return list(seen.values())


def _nested(folder: Path, name: str, depth: int) -> Path | None:
    """A folder ``name`` with a ``package.xml`` at most ``depth`` levels below ``folder``."""
    if depth == 0:
        return None
    try:
        children = sorted(c for c in folder.iterdir() if c.is_dir() and not c.name.startswith("."))
    except OSError:
        return None
    for child in children:
        if child.name == name and (child / "package.xml").is_file():
            return child
    for child in children:
        found = _nested(child, name, depth - 1)
        if found is not None:
            return found
    return None


def _candidates(name: str, package_dirs: Iterable[str | Path]) -> Iterator[Path]:
    """Every folder that is package ``name``, in search order (see the module docstring)."""
    dirs = _search_dirs(package_dirs)
    for d in dirs:
        if d.name == name and d.is_dir():
            yield d
        if (d / name).is_dir():
            yield d / name
    for d in dirs:
        found = _nested(d, name, 2)
        if found is not None:
            yield found


def _check_name(name: str, source: str | Path | None) -> None:
    """Refuse a package name that is not one folder name (empty, ``.``, ``..``, a separator)."""
    if name in ("", ".", "..") or "/" in name or "\\" in name:
        raise RobotModelError(source if source is not None else name,
                              f"{name!r} is not a package name (one folder name, not . or ..)")


def find_package(name: str, package_dirs: Sequence[str | Path] = (), source: str | Path | None = None) -> Path:
    """The folder of package ``name`` (see the module docstring for the search order).

    Args:
        name: Package name, e.g. ``"ur_description"``.
        package_dirs: Folders searched before ``ROS_PACKAGE_PATH``'s.
        source: The file that asks for the package (named in the error).

    Raises:
        PackageNotFoundError: in none of the folders.
        RobotModelError: ``name`` is not a folder name (``..``, ``a/b``).
    """
    _check_name(name, source)
    for folder in _candidates(name, package_dirs):
        return folder
    raise PackageNotFoundError(name, tuple(str(d) for d in _search_dirs(package_dirs)), source)


def resolve_package_uri(uri: str, package_dirs: Sequence[str | Path] = ()) -> Path:
    """The file a mesh URI names: ``package://pkg/rel``, ``file:///abs`` or a plain path.

    ``package://pkg/rel`` is ``rel`` in the first folder of package ``pkg``
    (:func:`find_package`'s search: ``package_dirs``, then ``ROS_PACKAGE_PATH``)
    that has it, ``rel`` staying inside the package folder; a plain path is
    returned as is.

    Raises:
        PackageNotFoundError: the package is in no folder.
        RobotModelError: ``rel`` leaves the package folder, ``pkg`` is not a
            folder name, or no folder of the package has the file.
    """
    if uri.startswith(_FILE_SCHEME):
        return Path(uri[len(_FILE_SCHEME):])
    if not uri.startswith(_PACKAGE_SCHEME):
        return Path(uri)
    name, _, rel = uri[len(_PACKAGE_SCHEME):].partition("/")
    _check_name(name, uri)
    inside = os.path.normpath(rel) if rel else ""
    if rel.startswith("/") or inside == ".." or inside.startswith("../"):
        raise RobotModelError(uri, f"the path {rel!r} leaves the package folder of {name!r}: refused")
    roots = list(dict.fromkeys(_candidates(name, package_dirs)))
    if not roots:
        raise PackageNotFoundError(name, tuple(str(d) for d in _search_dirs(package_dirs)), uri)
    for root in roots:
        if (root / rel).exists():
            return root / rel
    where = ", ".join(str(r) for r in roots)
    raise RobotModelError(uri, f"package {name!r} (at {where}) has no file {rel!r}")


def mesh_package_dirs(package_dirs: Sequence[str | Path]) -> tuple[str, ...]:
    """Folders for Pinocchio's ``package://`` lookup (it tries ``D/pkg/rel`` for each ``D``).

    The given folders, then ``ROS_PACKAGE_PATH``'s; after each folder that is
    itself a package (holds a ``package.xml``), its parent, so that Pinocchio
    finds the package given directly.
    """
    out: list[str] = []
    for d in _search_dirs(package_dirs):
        for entry in (d, d.parent) if (d / "package.xml").is_file() else (d,):
            if str(entry) not in out:
                out.append(str(entry))
    return tuple(out)


def absolute_mesh_uris(tree: etree._ElementTree, package_dirs: Sequence[str | Path]) -> etree._ElementTree:
    """A copy of a URDF tree whose ``package://`` mesh filenames are absolute paths.

    Raises:
        PackageNotFoundError, RobotModelError: a mesh does not resolve
            (see :func:`resolve_package_uri`).
    """
    out = copy.deepcopy(tree)
    for mesh in out.getroot().iter("mesh"):
        uri = mesh.get("filename", "")
        if uri.startswith(_PACKAGE_SCHEME):
            mesh.set("filename", str(resolve_package_uri(uri, package_dirs).resolve()))
    return out
