"""Output files and directories that appear complete or not at all.

Files are written into a temporary sibling directory, which is renamed into
place only when everything in it is written; an existing directory is
replaced only with ``force``, and only after the new one is complete. The
directory gets the permissions of an ordinary ``mkdir`` (``0o777`` less the
umask), not the owner-only ones of a temporary directory.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import OutputExistsError

__all__ = ["atomic_file", "check_writable", "current_umask", "staged_directory"]


def current_umask() -> int:
    """The process's file mode creation mask (e.g. ``0o022``).

    POSIX reads it only by setting it: it is set and restored at once, to
    ``0o077`` meanwhile, so a file another thread creates in that instant is
    private, never more open than intended.
    """
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def check_writable(path: str | Path, force: bool) -> Path:
    """``path`` as a Path; raises OutputExistsError if it exists and not ``force``."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(path)
    return path


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` that replaces it on success.

    On any exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextmanager
def staged_directory(path: str | Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary directory that becomes ``path`` on success.

    On any exception the temporary directory is removed and ``path`` is
    left as it was. The directory's mode is ``0o777 & ~umask`` (0755 with the
    usual umask 022), as ``mkdir`` would make it; files written into it keep
    their own modes.
    """
    path = check_writable(path, force).absolute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    os.chmod(tmp, 0o777 & ~current_umask())
    try:
        yield tmp
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old.", dir=path.parent))
            os.replace(path, old / path.name)
            os.replace(tmp, path)
            shutil.rmtree(old)
        else:
            os.replace(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
