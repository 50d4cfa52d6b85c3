"""Locks and work folders held by a live process: another process is refused while it lives, and
nothing of it blocks or stays once it is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from pincal.util.locks import (
    LockBusy,
    acquire_lock,
    make_work_folder,
    release_lock,
    remove_stale_work_folders,
    remove_work_folder,
)

HOLD_LOCK = """
import sys, time
from pincal.util.locks import acquire_lock
acquire_lock(sys.argv[1], "pincal test")
print("held", flush=True)
time.sleep(600)
"""

HOLD_FOLDER = """
import sys, tempfile, time
tempfile.tempdir = sys.argv[1]
from pincal.util.locks import make_work_folder
print(make_work_folder("work"), flush=True)
time.sleep(600)
"""


def _holder(code: str, *args: str) -> tuple[subprocess.Popen, str]:
    """A process running ``code``, and the first line it printed (once it holds what it takes)."""
    proc = subprocess.Popen([sys.executable, "-c", code, *args], stdout=subprocess.PIPE, text=True)
    return proc, proc.stdout.readline().strip()


def _kill(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    proc.stdout.close()


def test_a_live_holder_is_named_and_a_killed_one_blocks_nothing(tmp_path):
    path = tmp_path / ".out.pincal-lock"
    proc, line = _holder(HOLD_LOCK, str(path))
    try:
        assert line == "held"
        with pytest.raises(LockBusy) as err:
            acquire_lock(path, "pincal identify")
        assert err.value.holder == f"pid {proc.pid}, pincal test"
    finally:
        _kill(proc)
    assert path.exists()  # left by the killed holder ...
    lock = acquire_lock(path, "pincal identify")  # ... and taken over at once
    assert path.read_text() == f"pid {os.getpid()}, pincal identify\n"
    release_lock(lock)
    assert not path.exists()


def test_a_released_lock_is_taken_again_on_a_new_file(tmp_path):
    path = tmp_path / ".out.pincal-lock"
    first = acquire_lock(path, "one")
    release_lock(first)
    second = acquire_lock(path, "two")
    assert os.path.samestat(os.fstat(second.fd), os.stat(path))
    release_lock(second)


def test_work_folders_of_killed_processes_are_removed_and_live_ones_kept(tmp_path):
    dead, folder = _holder(HOLD_FOLDER, str(tmp_path))
    (tmp_path / os.path.basename(folder) / "nominal.urdf").write_text("<robot/>")
    _kill(dead)
    alive, kept = _holder(HOLD_FOLDER, str(tmp_path))
    other = tmp_path / "pincal-unrelated"  # not named like a work folder: never touched
    other.mkdir()
    try:
        removed = remove_stale_work_folders(tmp_path)
        assert [str(p) for p in removed] == [folder]
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted([os.path.basename(kept), "pincal-unrelated"])
    finally:
        _kill(alive)
    assert [str(p) for p in remove_stale_work_folders(tmp_path)] == [kept]


def test_this_process_s_own_work_folder_is_kept_then_removed(tmp_path, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    folder = make_work_folder("work")
    assert folder.parent == tmp_path and folder.name.startswith(f"pincal-work-{os.getpid()}-")
    assert remove_stale_work_folders(tmp_path) == [] and folder.is_dir()
    remove_work_folder(folder)
    assert not folder.exists()
