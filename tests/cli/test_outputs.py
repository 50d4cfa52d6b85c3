"""Every command's outputs, in process through ``main(argv)``: claimed before anything is loaded,
never taking the place of an input, the current folder or a folder pincal did not write, and
every refusal one line.

The cases of the issue that found them: ``--out . --force`` emptied the current folder,
``--out sub --force`` deleted the input ``sub/meas.csv``, ``--out meas.csv --force`` replaced the
input by a folder, ``--out .. --force`` failed with EBUSY and left an empty ``....old.*``.
"""

from __future__ import annotations

import hashlib
import os
import re
import signal
import subprocess
import sys

import pytest

from helpers.filesystems import read_only_folder
from pincal.cli import main

MISSING = "no_such_robot.urdf"  # loading it would fail: a refusal naming the output came first

#: command, its output option and kind, and the rest of its arguments (the robot never loaded).
COMMANDS = {
    "identify --out": (["identify", "meas.csv", "--urdf", MISSING], "--out", "folder"),
    "simulate --out": (["simulate", "--urdf", MISSING], "--out", "file"),
    "simulate --truth": (["simulate", "--urdf", MISSING, "--out", "new.csv"], "--truth", "folder"),
    "join --out": (["join", "joints.csv", "points.txt", "--urdf", MISSING], "--out", "file"),
    "plan --write-joints": (["plan", "--urdf", MISSING], "--write-joints", "file"),
    "plan --program-out": (["plan", "--urdf", MISSING, "--program", "urscript"], "--program-out", "file"),
    "demo --out": (["demo"], "--out", "folder"),
    "view --html": (["view", MISSING, "calibrated.urdf"], "--html", "file"),
    "compensate --out": (["compensate", MISSING, "targets.csv"], "--out", "file"),
}


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("case", sorted(COMMANDS))
def test_every_command_refuses_an_existing_output_before_loading_anything(case, tmp_path, capsys, monkeypatch):
    args, option, kind = COMMANDS[case]
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "existing"
    out.mkdir() if kind == "folder" else out.write_text("mine\n")
    if kind == "folder":
        (out / "notes.txt").write_text("mine\n")
    assert main([*args, option, str(out)]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"pincal {args[0]}: error: {out}: ") and MISSING not in line
    assert ("not a pincal result" if kind == "folder" else "exists; pass --force to replace it") in line
    assert main([*args, option, str(out), "--force"]) == 2
    line = _one_line(capsys)
    if kind == "folder":  # --force replaces a pincal result only
        assert line.startswith(f"pincal {args[0]}: error: {out}: ") and "not a pincal result" in line
    else:  # a file may be replaced: the command goes on, and fails on its robot with nothing written
        assert MISSING in line
    assert (out / "notes.txt" if kind == "folder" else out).read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing"]


@pytest.mark.parametrize("case", sorted(COMMANDS))
def test_every_command_refuses_a_dangling_link_at_its_output(case, tmp_path, capsys, monkeypatch):
    args, option, _ = COMMANDS[case]
    monkeypatch.chdir(tmp_path)
    os.symlink(tmp_path / "nowhere", tmp_path / "link")
    assert main([*args, option, str(tmp_path / "link"), "--force"]) == 2
    line = _one_line(capsys)
    assert "symbolic link" in line and "does not exist" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link"] and not (tmp_path / "nowhere").exists()


@pytest.fixture
def campaign_folder(kr5_files, tmp_path, monkeypatch):
    """The current folder, holding ``meas.csv`` (a KR5 campaign) and the user's ``notes.txt``."""
    meas, _ = kr5_files
    (tmp_path / "meas.csv").write_bytes(meas.read_bytes())
    (tmp_path / "notes.txt").write_text("calibration campaign, hall 3\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _files(folder) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("out, lost", [(".", "is the current folder"), ("..", "holds the current folder"),
                                       ("meas.csv", "is the input meas.csv")])
def test_the_current_folder_its_parent_and_the_input_are_never_replaced(campaign_folder, out, lost, capsys):
    before = _files(campaign_folder.parent)
    assert main(["identify", "meas.csv", "--robot", "kr5", "--out", out, "--force", "--no-refine"]) == 2
    line = _one_line(capsys)
    assert lost in line or "holds the input" in line, line
    assert _files(campaign_folder.parent) == before
    assert not [p for p in campaign_folder.parent.iterdir() if ".old" in p.name or ".pincal" in p.name]


def test_a_folder_holding_the_input_is_never_replaced(campaign_folder, capsys):
    sub = campaign_folder / "sub"
    sub.mkdir()
    (sub / "meas.csv").write_bytes((campaign_folder / "meas.csv").read_bytes())
    assert main(["identify", "sub/meas.csv", "--robot", "kr5", "--out", "sub", "--force", "--no-refine"]) == 2
    assert "holds the input sub/meas.csv" in _one_line(capsys)
    assert sorted(p.name for p in sub.iterdir()) == ["meas.csv"]


def test_a_replaced_result_still_names_an_existing_measurement_file(campaign_folder, capsys):
    """``--force`` over a previous result: the calibrated URDF's SHA-256 is that of the file, still there."""
    command = ["identify", "meas.csv", "--robot", "kr5", "--out", "result", "--no-refine"]
    assert main(command) == 0 and main([*command, "--force"]) == 0
    urdf = (campaign_folder / "result" / "calibrated.urdf").read_text()
    digest = hashlib.sha256((campaign_folder / "meas.csv").read_bytes()).hexdigest()
    assert re.search(rf"meas\.csv, SHA-256\s+{digest}", urdf)
    assert sorted(p.name for p in campaign_folder.iterdir()) == ["meas.csv", "notes.txt", "result"]
    (campaign_folder / "result" / "notes.txt").write_text("added since\n")
    capsys.readouterr()
    assert main([*command, "--force"]) == 2
    assert "holds notes.txt, which pincal did not write" in _one_line(capsys)


def test_a_read_only_location_is_refused_before_the_robot_is_loaded(kr5_files, tmp_path, capsys, monkeypatch):
    meas, _ = kr5_files

    def never(args):
        raise AssertionError("the robot was loaded before the output was checked")

    monkeypatch.setattr("pincal.cli.identify.load_nominal", never)
    with read_only_folder(tmp_path / "ro") as ro:
        for out in (ro / "result", ro / "deeper" / "result"):
            assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out)]) == 2
            line = _one_line(capsys)
            assert line.startswith(f"pincal identify: error: {out}: cannot write in "), line
            assert line.endswith(("Read-only file system", "Permission denied")), line
        assert list(ro.iterdir()) == []


HOLD_LOCK = """
import sys, time
from pincal.util.locks import acquire_lock
acquire_lock(sys.argv[1], "pincal identify")
print("held", flush=True)
time.sleep(600)
"""


def test_a_second_run_is_refused_at_once_naming_the_first_and_a_dead_one_blocks_nothing(kr5_files, tmp_path,
                                                                                          capsys):
    """Another run holding the output (here a process holding its lock, as a run does from its start)."""
    meas, _ = kr5_files
    out = tmp_path / "out"
    other = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(tmp_path / ".out.pincal-lock")],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline().strip() == "held"
        assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine"]) == 2
        line = _one_line(capsys)
        assert f"another pincal run (pid {other.pid}, pincal identify) is writing it" in line
        assert not out.exists()
    finally:
        other.send_signal(signal.SIGKILL)
        other.wait()
        other.stdout.close()
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # its lock file taken over, then removed


def test_outputs_given_twice_or_one_inside_the_other_are_refused(tmp_path, capsys):
    for truth in (tmp_path / "t", tmp_path):
        assert main(["simulate", "--robot", "kr5", "--out", str(tmp_path / "t" / "m.csv"),
                     "--truth", str(truth)]) == 2
        assert "overlap" in _one_line(capsys)
    assert list(tmp_path.iterdir()) == []


def test_simulate_writes_both_outputs_or_neither(tmp_path, capsys, monkeypatch):
    """A failure after the truth was written (the measurement file's writer) leaves neither."""

    def fail(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / ".m.csv.pincal-1.tmp"))

    monkeypatch.setattr("pincal.measurements.write_measurements", fail)
    assert main(["simulate", "--robot", "kr5", "--points", "8", "--out", str(tmp_path / "m.csv"),
                 "--truth", str(tmp_path / "truth")]) == 2
    assert _one_line(capsys) == f"pincal simulate: error: {tmp_path / 'm.csv'}: No space left on device"
    assert list(tmp_path.iterdir()) == []
