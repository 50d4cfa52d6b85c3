"""Output directories: complete or absent, with the permissions an ordinary mkdir gives."""

from __future__ import annotations

import os
import stat
from contextlib import contextmanager

import pytest

from pincal.util.marker import MARKER
from pincal.util.output import atomic_file, current_umask, staged_directory


@contextmanager
def umask(mask: int):
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("mask, directory_mode, file_mode", [(0o022, 0o755, 0o644), (0o077, 0o700, 0o600)])
def test_staged_directory_has_the_umask_permissions(tmp_path, mask, directory_mode, file_mode):
    with umask(mask):
        assert current_umask() == mask
        os.mkdir(tmp_path / "by_mkdir")  # the oracle: what the system itself makes
        with staged_directory(tmp_path / "out") as d:
            (d / "plain.txt").write_text("x")
            with atomic_file(d / "atomic.txt") as tmp:
                tmp.write_text("y")
        assert current_umask() == mask  # left as it was
    assert mode(tmp_path / "out") == directory_mode == mode(tmp_path / "by_mkdir")
    assert mode(tmp_path / "out" / "plain.txt") == file_mode
    assert mode(tmp_path / "out" / "atomic.txt") == file_mode
    assert sorted(p.name for p in tmp_path.iterdir()) == ["by_mkdir", "out"]  # no temporary left


def test_replaced_directory_gets_the_umask_permissions_too(tmp_path):
    with staged_directory(tmp_path / "out") as d:  # a previous result, then made private
        (d / "old.txt").write_text("old")
    os.chmod(tmp_path / "out", 0o700)
    with umask(0o022):
        with staged_directory(tmp_path / "out", force=True) as d:
            (d / "new.txt").write_text("new")
    assert mode(tmp_path / "out") == 0o755
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [MARKER, "new.txt"]


def test_failure_leaves_the_old_directory_and_no_temporary(tmp_path):
    with staged_directory(tmp_path / "out") as d:
        (d / "old.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with staged_directory(tmp_path / "out", force=True) as d:
            (d / "new.txt").write_text("new")
            raise RuntimeError("half-way")
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    assert (tmp_path / "out" / "old.txt").read_text() == "old"
