"""``pincal identify``, in process through ``main(argv)``: its outputs, and its refusals in one line."""

from __future__ import annotations

import json

import pytest

from helpers import DATA
from pincal.cli import main


def test_identify_writes_outputs(kr5_files, tmp_path, capsys):
    meas, _ = kr5_files
    out = tmp_path / "out"
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine"]) == 0
    written = ["dh.csv", "report.json", "calibrated.urdf", "dh_standard.csv", "dh_modified.csv"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*written, ".pincal-result"])
    assert sorted(json.loads((out / ".pincal-result").read_text())["files"]) == sorted(written)
    report = json.loads((out / "report.json").read_text())
    assert [s["joint"] for s in report["sweeps"]] == [f"joint_a{i}" for i in range(1, 7)]
    for entry in report["sweeps"]:
        (sweep,) = entry["circles"]  # one target
        assert sweep["points"] == 36 and entry["weighting"] == "every row weighs one"
        # ±0.01 mm uniform noise: the residuals are of that size, far below a millimetre.
        assert 1e-6 < sweep["fit_rms_m"] < 3e-5
    dh = (out / "dh.csv").read_text().splitlines()
    assert dh[0].startswith("row,kind,b_nominal,b,theta_nominal,theta")
    assert len(dh) == 1 + 1 + 6
    printed = capsys.readouterr().out
    assert "joint_a1" in printed and "θ °" in printed
    assert f"wrote {out}/: {', '.join(written)}" in printed  # every file, listed


def test_identify_urdf_path_equals_robot_name(kr5_files, tmp_path):
    meas, _ = kr5_files
    from pincal.robot.load import load_robot

    urdf = load_robot("kr5").urdf_path
    assert main(["identify", str(meas), "--urdf", str(urdf), "--out", str(tmp_path / "a"), "--no-refine"]) == 0
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(tmp_path / "b"), "--no-refine"]) == 0
    assert (tmp_path / "a" / "dh.csv").read_text() == (tmp_path / "b" / "dh.csv").read_text()


def test_existing_output_needs_force(kr5_files, tmp_path, capsys):
    meas, _ = kr5_files
    out = tmp_path / "out"
    command = ["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine"]
    assert main(command) == 0
    first = (out / "dh.csv").read_text()
    capsys.readouterr()
    assert main(command) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a pincal result" in err[0] and "--force" in err[0]
    assert main([*command[:-1], "--force"]) == 0  # refined this time: another result
    assert (out / "dh.csv").read_text() != first and (out / "calibrated.urdf").is_file()


def test_force_replaces_no_folder_that_is_not_a_pincal_result(kr5_files, tmp_path, capsys):
    meas, _ = kr5_files
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    for force in ([], ["--force"]):
        assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine", *force]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "not a pincal result" in err[0], err
    assert [p.name for p in out.iterdir()] == ["keep.txt"] and (out / "keep.txt").read_text() == "mine"


def test_failure_leaves_no_output(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("# pincal-measurements v1\nsweep,x,y,z\n")
    out = tmp_path / "out"
    assert main(["identify", str(bad), "--robot", "kr5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.csv"]


@pytest.mark.parametrize("content,cause", [
    (None, "no such URDF"),
    ("<robot name='x'><link name='a'></robot>", "malformed XML"),
    ("<robot name='r'><link name='l0'/><link name='l1'/><joint name='j1' type='prismatic'><parent link='l0'/>"
     "<child link='l1'/><axis xyz='0 0 1'/><limit lower='0' upper='1' effort='1' velocity='1'/></joint></robot>",
     "revolute"),
])
def test_bad_urdf_is_one_line(kr5_files, tmp_path, capsys, content, cause):
    meas, _ = kr5_files
    urdf = tmp_path / "robot.urdf"
    if content is not None:
        urdf.write_text(content)
    out = tmp_path / "out"
    assert main(["identify", str(meas), "--urdf", str(urdf), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and cause in err[0] and str(urdf) in err[0]
    assert not out.exists()


def test_lock_tolerance_option(tmp_path, capsys):
    bad = DATA / "bad" / "locked_joint_varies.csv"
    assert main(["identify", str(bad), "--robot", "kr5", "--out", str(tmp_path / "a"), "--no-refine"]) == 2
    assert "lock tolerance 0.0002 rad" in capsys.readouterr().err
    assert main(["identify", str(bad), "--robot", "kr5", "--out", str(tmp_path / "b"), "--no-refine",
                 "--lock-tolerance", "0.02"]) == 0
