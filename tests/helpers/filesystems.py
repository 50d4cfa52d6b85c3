"""Filesystems that fail as real ones do, for the fault tests, and what pincal leaves beside an output.

The tests run as root, and root ignores permission bits: a folder is made really unwritable by
mounting a read-only tmpfs on it (root), else by ``chattr +i``, else by its mode (other users); a
full filesystem is a small tmpfs (root), else the process's file size limit (RLIMIT_FSIZE) stands
in for it. Each
helper checks that writing really fails before a test relies on it.
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest


def _mount(folder: Path, options: str) -> bool:
    """Mount a tmpfs with ``options`` at ``folder``; False where this process may not mount."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True)
    return done.returncode == 0


def _unmount(folder: Path) -> None:
    if subprocess.run(["umount", str(folder)], capture_output=True).returncode != 0:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


def _writable(folder: Path) -> bool:
    probe = folder / ".probe"
    try:
        probe.write_text("x")
    except OSError:
        return False
    probe.unlink()
    return True


@contextmanager
def small_filesystem(folder: Path, size: int) -> Iterator[bool]:
    """A tmpfs of ``size`` bytes mounted on the new folder ``folder``; yields False (and mounts
    nothing) where this process cannot mount: the caller then limits the file size instead."""
    folder.mkdir()
    mounted = _mount(folder, f"size={size},mode=0755")
    try:
        yield mounted
    finally:
        if mounted:
            _unmount(folder)


def _immutable(folder: Path, on: bool) -> bool:
    """``chattr +i`` (or ``-i``) on ``folder``: unwritable for root too, where the filesystem has it."""
    if shutil.which("chattr") is None:
        return False
    return subprocess.run(["chattr", "+i" if on else "-i", str(folder)], capture_output=True).returncode == 0


@contextmanager
def read_only_folder(folder: Path) -> Iterator[Path]:
    """The new folder ``folder``, in which nobody (root included) can create anything: a read-only
    tmpfs mounted on it, else the immutable attribute, else (not root) its mode."""
    folder.mkdir()
    how = "mount" if _mount(folder, "ro,size=64k") else "chattr" if _immutable(folder, True) else "mode"
    if how == "mode":
        folder.chmod(0o555)
    try:
        if _writable(folder):
            pytest.fail(f"cannot make {folder} read-only here (a tmpfs mount or chattr +i as root, a mode otherwise)")
        yield folder
    finally:
        if how == "mount":
            _unmount(folder)
        elif how == "chattr":
            _immutable(folder, False)
        else:
            folder.chmod(0o755)


def file_size_limit(size: int):
    """A ``preexec_fn`` giving a subprocess the file size limit ``size`` [bytes] (``ulimit -f``)."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    return limit


def pincal_env(tmpdir: Path) -> dict[str, str]:
    """The environment of a pincal subprocess whose ``$TMPDIR`` is ``tmpdir``."""
    return dict(os.environ, TMPDIR=str(tmpdir))


def pincal_command(*args: str, code: str | None = None) -> list[str]:
    """``python -m pincal.cli ARGS``; with ``code``, that Python first (patches for a fault), then ``main``."""
    if code is None:
        return [sys.executable, "-m", "pincal.cli", *args]
    return [sys.executable, "-c", f"{code}\nimport sys\nfrom pincal.cli import main\nsys.exit(main({list(args)!r}))"]


def leftovers(folder: Path, name: str) -> list[str]:
    """The hidden names pincal may leave beside the output ``name`` in ``folder`` (staging, lock)."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(f".{name}.pincal"))


def work_folders(tmpdir: Path) -> list[str]:
    """pincal's work folders in ``tmpdir``."""
    return sorted(p.name for p in tmpdir.iterdir() if p.name.startswith("pincal-"))


def wait_for(path: Path, timeout: float = 60.0) -> None:
    """Wait until ``path`` exists (a subprocess reached a point)."""
    end = time.monotonic() + timeout
    while not os.path.lexists(path):
        if time.monotonic() > end:
            raise TimeoutError(f"{path} did not appear in {timeout} s")
        time.sleep(0.005)
