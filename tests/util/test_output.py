"""Output directories: complete or absent, with the permissions an ordinary mkdir gives."""

from __future__ import annotations

import os
import stat
from contextlib import contextmanager
from pathlib import Path

import pytest

from helpers.filesystems import leftovers
from pincal.errors import OutputExistsError, OutputRefusedError
from pincal.util.marker import MARKER
from pincal.util.output import (
    FILE,
    FOLDER,
    Output,
    atomic_file,
    claim_outputs,
    commit_outputs,
    current_umask,
    staged_directory,
)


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


# ---------------------------------------------------------------- claims: what an output may not be


def _refused(outputs, **kwargs) -> str:
    with pytest.raises(OutputRefusedError) as err:
        with claim_outputs(outputs, **kwargs):
            pass
    return str(err.value)


def test_an_output_that_is_or_holds_an_input_is_refused(tmp_path):
    meas = tmp_path / "sub" / "meas.csv"
    meas.parent.mkdir()
    meas.write_text("x")
    assert "is the input" in _refused([Output(meas, FILE, "--out")], force=True, inputs=[meas])
    assert "holds the input" in _refused([Output(tmp_path / "sub", FOLDER, "--out")], force=True, inputs=[meas])
    assert "holds the input" in _refused([Output(tmp_path, FOLDER, "--out")], force=True, inputs=[meas])
    os.link(meas, tmp_path / "hard.csv")
    assert "same file" in _refused([Output(tmp_path / "hard.csv", FILE)], force=True, inputs=[meas])
    os.symlink(meas, tmp_path / "soft.csv")  # an input named through a link: its target is what would be lost
    assert "is the input" in _refused([Output(meas, FILE)], force=True, inputs=[tmp_path / "soft.csv"])
    assert meas.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["hard.csv", "soft.csv", "sub"]


def test_the_current_folder_its_parents_home_and_root_are_refused(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert "is the current folder" in _refused([Output(Path("."), FOLDER, "--out")], force=True)
    assert "holds the current folder" in _refused([Output(Path(".."), FOLDER, "--out")], force=True)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    assert "is your home folder" in _refused([Output(tmp_path / "home", FOLDER, "--out")], force=True)
    assert "is the filesystem root" in _refused([Output(Path("/"), FOLDER, "--out")], force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home", "work"]


def test_links_at_the_output_are_refused_dangling_or_not(tmp_path):
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    (tmp_path / "real").mkdir()
    os.symlink(tmp_path / "real", tmp_path / "link")
    assert "does not exist" in _refused([Output(tmp_path / "dangling", FOLDER, "--out")])
    message = _refused([Output(tmp_path / "link", FOLDER, "--out")], force=True)
    assert "symbolic link" in message and "does not exist" not in message
    assert os.readlink(tmp_path / "dangling") == str(tmp_path / "nowhere")


def test_a_file_where_a_folder_goes_and_the_reverse_are_refused(tmp_path):
    (tmp_path / "f").write_text("mine")
    (tmp_path / "d").mkdir()
    assert "is a file" in _refused([Output(tmp_path / "f", FOLDER, "--out")], force=True)
    assert "is a folder" in _refused([Output(tmp_path / "d", FILE, "--out")], force=True)
    assert "overlap" in _refused([Output(tmp_path / "t", FOLDER, "--truth"), Output(tmp_path / "t" / "m.csv", FILE)])


def test_parents_made_for_an_output_go_again_when_nothing_is_written(tmp_path):
    out = tmp_path / "a" / "b" / "out"
    with claim_outputs([Output(out, FOLDER)]):
        assert out.parent.is_dir() and leftovers(out.parent, "out") == [".out.pincal-lock"]
    assert list(tmp_path.iterdir()) == []
    with claim_outputs([Output(out, FOLDER)]):
        with staged_directory(out) as d:
            (d / "x.txt").write_text("x")
        commit_outputs()
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "x.txt"] and leftovers(out.parent, "out") == []


def test_nothing_moves_into_place_before_the_commit(tmp_path):
    out, meas = tmp_path / "out", tmp_path / "m.csv"
    with claim_outputs([Output(out, FOLDER), Output(meas, FILE)]):
        with staged_directory(out) as d:
            (d / "x.txt").write_text("x")
        with atomic_file(meas) as tmp:
            tmp.write_text("rows")
        assert not out.exists() and not meas.exists()  # staged, not yet in place
    assert list(tmp_path.iterdir()) == []  # left without a commit: nothing


def test_an_output_created_meanwhile_is_not_replaced(tmp_path):
    out, meas = tmp_path / "out", tmp_path / "m.csv"
    for path, kind in ((out, FOLDER), (meas, FILE)):
        with pytest.raises(OutputExistsError) as err:
            with claim_outputs([Output(path, kind, "--out")]):
                with atomic_file(path) if kind == FILE else staged_directory(path) as tmp:
                    (tmp / "x.txt" if kind == FOLDER else tmp).write_text("pincal's")
                if kind == FOLDER:
                    path.mkdir()  # someone else's, empty, while pincal ran
                else:
                    path.write_text("someone else's")
                commit_outputs()
        assert "was created while pincal ran" in str(err.value)
    assert list(out.iterdir()) == [] and meas.read_text() == "someone else's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "out"]


def test_a_file_added_to_the_replaced_result_meanwhile_stops_the_replacement(tmp_path):
    out = tmp_path / "out"
    with staged_directory(out) as d:
        (d / "dh.csv").write_text("previous")
    with pytest.raises(OutputRefusedError) as err:
        with claim_outputs([Output(out, FOLDER, "--out")], force=True):
            with staged_directory(out) as d:
                (d / "dh.csv").write_text("new")
            (out / "notes.txt").write_text("added while pincal ran")
            commit_outputs()
    assert "notes.txt" in str(err.value)
    assert (out / "dh.csv").read_text() == "previous" and (out / "notes.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_second_claim_of_one_output_is_refused(tmp_path):
    out = tmp_path / "out"
    with claim_outputs([Output(out, FOLDER)]):
        assert "already being written by this process" in _refused([Output(out, FOLDER)])
    with claim_outputs([Output(out, FOLDER)]):  # released: free again
        pass


def test_an_os_error_of_a_write_names_the_output(tmp_path):
    with pytest.raises(OSError) as err:
        with atomic_file(tmp_path / "f.txt"):
            raise OSError(28, "No space left on device")
    assert err.value.filename == str(tmp_path / "f.txt") and list(tmp_path.iterdir()) == []
