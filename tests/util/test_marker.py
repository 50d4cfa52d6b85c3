"""The result marker: every file listed with its size and SHA-256, and a folder found replaceable
only when it holds exactly what the marker lists."""

from __future__ import annotations

import hashlib
import json
import os

from pincal.util.marker import MARKER, check_result, read_marker, write_marker


def _result(folder):
    folder.mkdir()
    (folder / "dh.csv").write_text("row,kind\n")
    (folder / "plots").mkdir()
    (folder / "plots" / "a.png").write_bytes(bytes(range(256)) * 10)
    write_marker(folder, "pincal test")
    return folder


def test_the_marker_lists_every_file_with_its_size_and_digest(tmp_path):
    folder = _result(tmp_path / "r")
    data = json.loads((folder / MARKER).read_text())
    expected = {rel: {"bytes": (folder / rel).stat().st_size,
                      "sha256": hashlib.sha256((folder / rel).read_bytes()).hexdigest()}
                for rel in ("dh.csv", "plots/a.png")}
    assert data["files"] == expected and data["command"] == "pincal test" and data["pid"] == os.getpid()
    assert read_marker(folder) == data
    check = check_result(folder)
    assert check.replaceable and check.reason == "" and check.pid == os.getpid()


def test_a_file_added_or_changed_since_is_named(tmp_path):
    folder = _result(tmp_path / "r")
    (folder / "notes.txt").write_text("mine")
    (folder / "dh.csv").write_text("row,kind\nedited\n")
    check = check_result(folder)
    assert not check.replaceable
    assert check.foreign == ("notes.txt",) and check.changed == ("dh.csv",)
    assert "notes.txt" in check.reason and "dh.csv" in check.reason


def test_the_same_size_with_other_bytes_is_a_change(tmp_path):
    folder = _result(tmp_path / "r")
    (folder / "dh.csv").write_text("row,kinD\n")
    assert check_result(folder).changed == ("dh.csv",)


def test_links_and_empty_folders_are_not_pincal_s(tmp_path):
    folder = _result(tmp_path / "r")
    (folder / "empty").mkdir()
    os.symlink(tmp_path, folder / "link")
    assert set(check_result(folder).foreign) == {"empty/", "link"}


def test_a_folder_without_a_readable_marker_is_not_a_result(tmp_path):
    folder = _result(tmp_path / "r")
    (folder / MARKER).write_text("{not json")
    check = check_result(folder)
    assert not check.marked and not check.replaceable and "not a pincal result" in check.reason
    (folder / MARKER).write_text(json.dumps({"format": "something else", "files": {}}))
    assert read_marker(folder) is None
    (folder / MARKER).unlink()
    assert set(check_result(folder).foreign) == {"dh.csv", "plots/a.png"}


def test_files_the_marker_lists_but_missing_lose_nothing(tmp_path):
    folder = _result(tmp_path / "r")
    (folder / "dh.csv").unlink()
    assert check_result(folder).replaceable
