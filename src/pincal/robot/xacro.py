"""xacro input: expand a ``.xacro`` file in-process, and spot xacro left in a ``.urdf``.

The ``xacro`` package (PyPI, 2.1) does the expansion; its ``$(find pkg)``,
which looks in the ROS 2 ament index (``substitution_args._eval_find``), is
pointed at :func:`pincal.packages.find_package` for the call (``--package-dir`` folders,
then ``ROS_PACKAGE_PATH``). xacro keeps its state in module globals, so
expansions are serialised by a lock.

The expanded URDF goes to a file in one temporary folder per process,
named by the text's hash and removed at exit (``util.locks`` work folder: a
later run removes it if its process was killed): ``Robot.urdf_path`` stays a
plain URDF file that the URDF writer and the viewer read again.
"""

from __future__ import annotations

import atexit
import hashlib
import io
import threading
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from lxml import etree

from ..errors import RobotModelError
from ..util.locks import make_work_folder, remove_work_folder
from .packages import find_package

__all__ = ["XACRO_HINT", "check_not_xacro", "expand_xacro", "expanded_urdf_file"]

_XACRO_NS = "http://www.ros.org/wiki/xacro"
#: The hint given for a ``.urdf`` that holds xacro.
XACRO_HINT = "it holds xacro macros: give pincal the file with a .xacro suffix to expand it"


_XACRO_LOCK = threading.Lock()  # xacro keeps its state in module globals; also guards the folder
_EXPANDED_DIR: list[Path] = []


def expanded_urdf_file(stem: str, xml: str) -> Path:
    """A file ``STEM-HASH.urdf`` holding ``xml``, in this process's temporary folder (removed at exit)."""
    digest = hashlib.sha256(xml.encode()).hexdigest()[:16]
    with _XACRO_LOCK:
        if not _EXPANDED_DIR:
            folder = make_work_folder("xacro")
            atexit.register(remove_work_folder, folder)
            _EXPANDED_DIR.append(folder)
        path = _EXPANDED_DIR[0] / f"{stem}-{digest}.urdf"
        if not path.is_file():  # written whole, then renamed: never seen half-written
            tmp = path.with_suffix(".part")
            tmp.write_text(xml, encoding="utf-8")
            tmp.replace(path)
    return path


def _own_error(exc: BaseException | None) -> RobotModelError | None:
    """A pincal error wrapped (``exc``, ``__cause__``, ``__context__``) in a xacro exception."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, RobotModelError):
            return exc
        exc = getattr(exc, "exc", None) or exc.__cause__ or exc.__context__
    return None


def expand_xacro(path: str | Path, package_dirs: tuple[str, ...] | list[str] = ()) -> str:
    """The URDF text of a xacro file, expanded in-process by the ``xacro`` package.

    ``$(find pkg)`` resolves by ``packages.find_package``
    (``package_dirs``, then ``ROS_PACKAGE_PATH``); xacro's own lookup (the
    ROS 2 ament index) is not used. xacro's messages are swallowed.

    Raises:
        PackageNotFoundError: a ``$(find pkg)`` names a package in no folder.
        RobotModelError: no such file, or xacro fails (the cause in one line).
    """
    path = Path(path)
    if not path.is_file():
        raise RobotModelError(path, "no such xacro file")
    try:
        import xacro
        import xacro.substitution_args as subst
    except ImportError:
        raise RobotModelError(path, "expanding xacro needs the xacro package: pip install 'xacro>=2.1,<3'") from None

    def find(pkg: str) -> str:
        return str(find_package(pkg, package_dirs, source=path))

    with _XACRO_LOCK:
        saved = subst._eval_find, subst._eval_dict.get("find")
        subst._eval_find = subst._eval_dict["find"] = find
        try:
            with redirect_stderr(io.StringIO()), redirect_stdout(io.StringIO()):
                doc = xacro.process_file(str(path.absolute()), verbosity=0)
            return doc.toprettyxml(indent="  ")
        except Exception as exc:  # xacro raises XacroException, expat, OSError, NameError...
            own = _own_error(exc)
            if own is not None:
                raise own from None
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise RobotModelError(path, f"xacro cannot expand it: {reason}") from None
        finally:
            subst._eval_find, subst._eval_dict["find"] = saved


def check_not_xacro(tree: etree._ElementTree, urdf: Path) -> None:
    """Refuse a plain URDF that still holds xacro: a ``<xacro:...>`` element or a
    ``${...}`` / ``$(...)`` attribute (a declared but unused ``xmlns:xacro`` is fine).

    Raises:
        RobotModelError: with the line and :data:`XACRO_HINT`.
    """
    root = tree.getroot()
    for el in root.iter():
        if isinstance(el.tag, str) and el.tag.startswith("{" + _XACRO_NS + "}"):
            raise RobotModelError(urdf, f"<xacro:{etree.QName(el).localname}> at line {el.sourceline}: {XACRO_HINT}")
        for value in el.attrib.values():
            if "${" in value or "$(" in value:
                raise RobotModelError(urdf, f"xacro expression {value!r} at line {el.sourceline}: {XACRO_HINT}")

