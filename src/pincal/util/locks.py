"""Ownership by a live process: lock files beside outputs, and work folders in ``$TMPDIR``.

A lock is an exclusive ``fcntl.flock`` on a file, held from the start of a command to its end;
the kernel releases it when its process dies, however it dies, so the lock of a killed run
never blocks the next one. The file holds its owner's pid and command, so that a run refused
by a live lock can name the other run. It is removed when its owner releases it; a file left
by a killed run is taken over, and removed, by the next run.

A work folder (``$TMPDIR/pincal-<tag>-<pid>-XXXXXXXX``) is held the same way: its owner keeps
a ``flock`` on the folder itself for as long as it lives. :func:`remove_stale_work_folders`
removes the ones whose owner is gone (the lock can be taken, and their pid is not running),
whatever killed it.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "LockBusy",
    "LockFile",
    "acquire_lock",
    "make_work_folder",
    "release_lock",
    "remove_stale_work_folders",
    "remove_work_folder",
]

#: Name of a work folder: ``pincal-<tag>-<pid>-<random>``.
_WORK_FOLDER = re.compile(r"^pincal-[a-z]+-(\d+)-[A-Za-z0-9_]+$")

#: This process's work folders, with the descriptor holding each one's lock.
_WORK_FOLDERS: dict[Path, int] = {}


class LockBusy(Exception):
    """The lock is held by a live process; ``holder`` is what its file says (``"pid 12, pincal identify"``)."""

    def __init__(self, path: Path, holder: str):
        self.path, self.holder = path, holder
        super().__init__(f"{path}: held by {holder or 'another process'}")


@dataclass(frozen=True)
class LockFile:
    """A held lock: its file and the open descriptor holding the ``flock``."""

    path: Path
    fd: int


def acquire_lock(path: str | Path, owner: str) -> LockFile:
    """Take the exclusive lock ``path`` (created if needed), without waiting; write ``owner`` in it.

    Raises:
        LockBusy: a live process holds it.
        OSError: the file cannot be created (a read-only or full filesystem, permissions).
    """
    path = Path(path)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
            os.close(fd)
            raise LockBusy(path, holder) from None
        except BaseException:
            os.close(fd)
            raise
        # The owner before us may have removed the file between our open and our flock: then the
        # lock we hold is on a file nobody else will open. Start again on the file the path names.
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        text, size = f"pid {os.getpid()}, {owner}\n".encode(), os.fstat(fd).st_size
        os.pwrite(fd, text, 0)
        if size > len(text):  # a longer text of a dead owner (never truncated to 0: ext4 then flushes at close)
            os.ftruncate(fd, len(text))
    except BaseException:
        release_lock(LockFile(path, fd))
        raise
    return LockFile(path, fd)


def release_lock(lock: LockFile) -> None:
    """Remove the lock's file and release it (in that order: a waiting run then starts on a new file)."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(lock.path)
    os.close(lock.fd)


def _pid_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def make_work_folder(tag: str = "work") -> Path:
    """A new private folder ``$TMPDIR/pincal-<tag>-<pid>-XXXXXXXX``, held by this process until
    :func:`remove_work_folder` (or its death, after which :func:`remove_stale_work_folders` removes it)."""
    folder = Path(tempfile.mkdtemp(prefix=f"pincal-{tag}-{os.getpid()}-"))
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a new folder: nobody else holds it
    _WORK_FOLDERS[folder] = fd
    return folder


def remove_work_folder(folder: str | Path) -> None:
    """Remove a work folder of this process, and release it."""
    folder = Path(folder)
    shutil.rmtree(folder, ignore_errors=True)
    fd = _WORK_FOLDERS.pop(folder, None)
    if fd is not None:
        os.close(fd)


def remove_stale_work_folders(directory: str | Path | None = None) -> list[Path]:
    """Remove the work folders in ``directory`` (default ``$TMPDIR``) whose owner is no longer
    running; returns them. A folder whose lock a live process holds is left, as is anything not
    named like a work folder."""
    directory = Path(tempfile.gettempdir() if directory is None else directory)
    removed = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        match = _WORK_FOLDER.match(name)
        folder = directory / name
        if match is None or folder in _WORK_FOLDERS or _pid_running(int(match.group(1))):
            continue
        try:
            fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # held: its owner runs in another pid namespace
            os.close(fd)
            continue
        shutil.rmtree(folder, ignore_errors=True)
        os.close(fd)
        removed.append(folder)
    return removed

