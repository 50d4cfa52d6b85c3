"""``pincal simulate``, in process through ``main(argv)``: the files it writes, the options of the campaign variants."""

from __future__ import annotations

import json

import pytest

from helpers import _robot
from pincal.cli import main
from pincal.measurements import read_measurements


def test_simulate_writes_measurements_and_truth(kr5_files):
    meas, truth = kr5_files
    lines = meas.read_text().splitlines()
    assert lines[0] == "# pincal-measurements v1"
    header = next(line for line in lines if not line.startswith("#"))
    assert header == "sweep,joint_a1,joint_a2,joint_a3,joint_a4,joint_a5,joint_a6,x,y,z"
    assert sum(line.startswith("joint_a3,") for line in lines) == 36
    assert sum(line.startswith("base,") for line in lines) == 36
    data = json.loads((truth / "perturbation.json").read_text())
    assert set(data["perturbation"]["twists"]) == {f"joint_a{i}" for i in range(1, 7)}
    assert (truth / "truth.urdf").is_file()


def test_cli_options(tmp_path, capsys):
    out = tmp_path / "m.csv"
    assert main(["simulate", "--robot", "kr5", "--out", str(out), "--targets", "3", "--points-only", "joint_a2,5",
                 "--base", "none", "--units", "mm,deg", "--coupling", "joint_a3 += 1 * joint_a2",
                 "--truth", str(tmp_path / "truth")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "joint_a2 is points-only" in err[0]
    assert not out.exists()
    assert main(["simulate", "--robot", "kr5", "--out", str(out), "--targets", "3", "--points-only", "joint_a4,5",
                 "--base", "none", "--units", "mm,deg", "--coupling", "joint_a3 += 1 * joint_a2",
                 "--truth", str(tmp_path / "truth")]) == 0
    meas = read_measurements(out, _robot("kr5"))
    assert meas.targets == ("smr1", "smr2", "smr3") and meas.base_frame == "none" and meas.units == ("mm", "deg")
    assert [meas.points_only(s) for s in range(6)] == [False, False, False, True, True, False]
    truth = json.loads((tmp_path / "truth" / "perturbation.json").read_text())
    assert [t["name"] for t in truth["targets"]] == ["smr1", "smr2", "smr3"]
    urdf = (tmp_path / "truth" / "truth.urdf").read_text()
    assert all(f'<link name="measured_point_smr{k}"/>' in urdf for k in (1, 2, 3))
    capsys.readouterr()
    for bad in (["--no-sweep", "2"], ["--points-only", "9"], ["--units", "cm,deg"]):
        code = main(["simulate", "--robot", "kr5", "--out", str(tmp_path / "x.csv"), *bad])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, (bad, err)
    assert main(["simulate", "--robot", "kr5", "--out", str(tmp_path / "x.csv"), "--no-sweep", "2",
                 "--poses", "30", "--stream"]) == 0
    assert sorted(set(read_measurements(tmp_path / "x.csv", _robot("kr5")).kind)) == [-2, -1, 0, 2, 3, 4, 5]


@pytest.mark.parametrize("command", ["simulate", "plan"])
def test_a_fixture_on_the_last_axis_is_refused_before_anything_is_written(tmp_path, capsys, command):
    """The KR5's last axis is its tip frame's z: a point on it cannot see joint_a6 turn (identify would
    refuse the file; simulate and plan refuse the plan)."""
    out = ["--out", str(tmp_path / "m.csv")] if command == "simulate" else []
    assert main([command, "--robot", "kr5", "--fixture", "0,0,80", *out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--fixture 0,0,80" in err[0] and "last joint's axis" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_targets_about_a_fixture_on_the_last_axis_are_off_it(tmp_path):
    """Three targets 60 mm apart about that point are each off the axis: a valid campaign."""
    assert main(["simulate", "--robot", "kr5", "--targets", "3", "--fixture", "0,0,80",
                 "--out", str(tmp_path / "m.csv")]) == 0
