"""xacro input: expand a ``.xacro`` file in-process when the user allows it, and spot xacro left in a ``.urdf``.

A xacro file is a program: xacro evaluates the Python in its ``${...}``
expressions and reads any file it names (``xacro.load_yaml``,
``<xacro:include>``). So it is run only when the user says so
(``--allow-xacro``, ``allow_xacro=True``: :func:`check_xacro_allowed`); its
``$(arg name)`` values come from ``--xacro-arg name:=value``
(:func:`parse_xacro_args`).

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

__all__ = [
    "XACRO_HINT", "XACRO_REFUSED", "check_not_xacro", "check_xacro_allowed", "expand_xacro", "expanded_urdf_file",
    "parse_xacro_args",
]

_XACRO_NS = "http://www.ros.org/wiki/xacro"
#: The hint given for a ``.urdf`` that holds xacro.
XACRO_HINT = "it holds xacro macros: give pincal the file with a .xacro suffix, and --allow-xacro, to expand it"
#: Why a xacro file is not expanded unasked, and what to add.
XACRO_REFUSED = ("a xacro file is a program (xacro evaluates the Python in its ${...} and reads any file it names): "
                 "pincal runs it only when asked; add --allow-xacro (allow_xacro=True in Python)")


def check_xacro_allowed(path: str | Path, allow: bool) -> None:
    """Refuse to expand the xacro file ``path`` unless ``allow``.

    Raises:
        RobotModelError: not allowed, with :data:`XACRO_REFUSED`.
    """
    if not allow:
        raise RobotModelError(path, XACRO_REFUSED)


def parse_xacro_args(texts) -> tuple[tuple[str, str], ...]:
    """``("name:=value", ...)`` as ``((name, value), ...)``, in order; a repeated name is an error.

    Raises:
        ValueError: an item without ``:=``, an empty name, a name given twice.
    """
    out: dict[str, str] = {}
    for text in texts:
        name, sep, value = str(text).partition(":=")
        name = name.strip()
        if not sep or not name or any(c.isspace() for c in name):
            raise ValueError(f"expected name:=value, got {text!r}")
        if name in out:
            raise ValueError(f"{name!r} given twice ({name}:={out[name]} and {text})")
        out[name] = value
    return tuple(out.items())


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


def expand_xacro(
    path: str | Path, package_dirs: tuple[str, ...] | list[str] = (), args: tuple[tuple[str, str], ...] = ()
) -> str:
    """The URDF text of a xacro file, expanded in-process by the ``xacro`` package.

    This runs the file (see the module docstring): callers ask the user first
    (:func:`check_xacro_allowed`). ``$(arg name)`` takes the values of ``args``
    (``(name, value)`` pairs, :func:`parse_xacro_args`); ``$(find pkg)``
    resolves by ``packages.find_package`` (``package_dirs``, then
    ``ROS_PACKAGE_PATH``); xacro's own lookup (the ROS 2 ament index) is not
    used. xacro's messages are swallowed.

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
                doc = xacro.process_file(str(path.absolute()), mappings=dict(args), verbosity=0)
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

