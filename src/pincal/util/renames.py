"""Staged outputs moved into place by renames, and what a stopped run left resolved.

Names beside an output ``NAME``, in its folder: ``.NAME.pincal-PID.new`` (a folder being
built), ``.NAME.pincal-PID.tmp`` (a file being written), ``.NAME.pincal-PID.old`` (a folder being
replaced). A new output takes its place by one rename that replaces nothing
(:func:`rename_noreplace`); a folder replaces another by two (:func:`swap`): the old one to
``.old``, the new one to ``NAME``; then the old one is removed, its marker first.

:func:`recover`, under the output's lock, resolves what a stopped run left: ``.new`` and ``.tmp``
are removed (that run did not finish); an ``.old`` result with ``NAME`` absent (stopped between
the two renames) is put back, since the run replacing it did not finish; an ``.old`` whose
removal had begun (no marker), or whose replacement is in place (``NAME``'s marker names the same
process), is removed; an ``.old`` result beside a ``NAME`` that is neither is named for the user
(refused), never guessed.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os
import re
import shutil
from collections.abc import Collection
from pathlib import Path

from ..errors import OutputRefusedError
from .marker import MARKER, check_result, read_marker

__all__ = ["STAGED", "output_path", "recover", "remove", "rename_noreplace", "sibling", "swap"]

#: A staging name: ``.NAME.pincal-PID.new`` (folder), ``.tmp`` (file), ``.old`` (a replaced folder).
STAGED = re.compile(r"^\.(.+)\.pincal-(\d+)\.(new|old|tmp)$")


def sibling(path: Path, what: str) -> Path:
    """This process's staging name ``what`` (``new``, ``tmp``, ``old``) for ``path``."""
    return path.with_name(f".{path.name}.pincal-{os.getpid()}.{what}")


def output_path(path: str | Path) -> str:
    """``path`` with staging names turned back into the output's (``.out.pincal-12.new/dh.csv``
    -> ``out/dh.csv``): what a message shows the user."""
    parts = [(m.group(1) if (m := STAGED.match(part)) else part) for part in Path(path).parts]
    return str(Path(*parts)) if parts else str(path)


def remove(path: Path) -> None:
    """Remove a staging folder or file; a result's marker goes first (a removal under way shows)."""
    if path.is_dir() and not path.is_symlink():
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path / MARKER)
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)


def recover(path: Path, shown: Path, active: Collection[Path] = ()) -> None:
    """Resolve what stopped runs left beside ``path`` (its lock held; module docstring), but the
    ``active`` staging of this process."""
    try:
        names = os.listdir(path.parent)
    except OSError:
        return
    for name in sorted(names):
        match = STAGED.match(name)
        leftover = path.parent / name
        if match is None or match.group(1) != path.name or leftover in active:
            continue
        if match.group(3) == "old":
            _recover_old(path, shown, int(match.group(2)), leftover)
        else:
            remove(leftover)


def _recover_old(path: Path, shown: Path, pid: int, old: Path) -> None:
    """A result a stopped run (``pid``) was replacing: put back, removed, or named (module docstring)."""
    check = check_result(old) if old.is_dir() and not old.is_symlink() else None
    empty = check is not None and not check.marked and not check.foreign
    if check is not None and (check.replaceable or empty) and not os.path.lexists(path):
        os.rename(old, path)  # stopped between the two renames: its result never took the place
        return
    marker = read_marker(path) if path.is_dir() else None
    if check is None or not check.replaceable or (marker is not None and marker.get("pid") == pid):
        remove(old)  # its removal had begun, or the new result is in place
        return
    raise OutputRefusedError(shown, f"a pincal run (pid {pid}) stopped while replacing it left the previous result in "
                             f"{old}, and {path.name} is not the result that run wrote: keep the one you want "
                             "and remove the other")


@functools.cache
def _renameat2():
    """The C library's ``renameat2``, or ``None`` (not glibc 2.28 or later)."""
    import ctypes

    return getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)


def rename_noreplace(source: Path, target: Path) -> None:
    """Rename ``source`` to ``target`` unless ``target`` exists (FileExistsError), atomically where
    the system can (``renameat2``), else by a check and a rename."""
    import ctypes

    renameat2 = _renameat2()
    if renameat2 is not None:
        at_cwd, noreplace = -100, 1
        if renameat2(at_cwd, os.fsencode(source), at_cwd, os.fsencode(target), noreplace) == 0:
            return
        code = ctypes.get_errno()
        if code not in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
            raise OSError(code, os.strerror(code), str(source), None, str(target))
    if os.path.lexists(target):
        raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(target))
    os.rename(source, target)


def swap(path: Path, new: Path) -> None:
    """Replace the folder ``path`` by ``new``: two renames, then the old one removed."""
    old = sibling(path, "old")
    remove(old)
    try:
        os.rename(path, old)
        rename_noreplace(new, path)
    except BaseException:
        if not os.path.lexists(path) and os.path.lexists(old):
            os.rename(old, path)  # the previous result back in its place
        raise
    remove(old)
