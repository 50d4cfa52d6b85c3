"""Target tables (``pincal.compensation.csvfile``): columns, units, kinds of target; every bad table
named by file, line and cause; the compensated table read back."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import robot
from pincal.compensation import TargetFileError, compensate
from pincal.compensation.csvfile import read_csv_targets
from pincal.compensation.targets import JOINTS, POSE, POSITION

KR5 = robot("kr5").joint_names
JOINTS_HEADER = ",".join(KR5)


def _read(tmp_path, text, name="targets.csv"):
    path = tmp_path / name
    path.write_text(text)
    return read_csv_targets(path, KR5)


def test_every_kind_of_row_is_read_in_si_units(tmp_path):
    q = pin.Quaternion(pin.exp3(np.array([0.1, -0.4, 0.3])))
    program = _read(tmp_path, "\n".join([
        "# a comment", "# units: length=mm angle=deg",
        f"z,y,x,qx,qy,qz,qw,name,{JOINTS_HEADER}",
        f"300,200,1000,{q.x},{q.y},{q.z},{q.w},hole1,10,-80,90,0,30,0",
        "", f"5,6,7,{q.x},{q.y},{q.z},{q.w},hole2,1,2,3,4,5,6",
    ]) + "\n")
    a, b = program.targets
    assert (a.name, a.line, a.kind, b.name, b.line) == ("hole1", 4, POSE, "hole2", 6)
    np.testing.assert_allclose(a.pose[:3, 3], [1.0, 0.2, 0.3])
    np.testing.assert_allclose(a.pose[:3, :3], q.toRotationMatrix(), atol=1e-15)
    np.testing.assert_allclose(a.readings, np.deg2rad([10, -80, 90, 0, 30, 0]))
    assert program.units == ("mm", "deg")
    positions = _read(tmp_path, "x,y,z\n1,2,3\n0.5,0.5,0.5\n").targets
    assert [t.kind for t in positions] == [POSITION, POSITION] and positions[0].name == "line 2"
    assert positions[0].readings is None
    joints = _read(tmp_path, f"name,{JOINTS_HEADER}\na,0.1,-1,1.5,0,0.5,0\n").targets
    assert joints[0].kind == JOINTS and joints[0].pose is None
    np.testing.assert_allclose(joints[0].readings, [0.1, -1, 1.5, 0, 0.5, 0])


@pytest.mark.parametrize("text, line, match", [
    ("x,y,z,colour\n1,2,3,red\n", 1, "unknown column 'colour'"),
    ("x,y,z,x\n1,2,3,4\n", 1, "column 'x' given twice"),
    ("x,y\n1,2\n", 1, "the position: no column z"),
    ("x,y,z,qw,qx,qy\n1,2,3,1,0,0\n", 1, "the quaternion: no column qz"),
    ("name,joint_a1,joint_a2\np,1,2\n", 1, "the joints: no column joint_a3, joint_a4"),
    ("name\np\n", 1, "neither a position"),
    ("x,y,z\n1,2,abc\n", 2, "column z: 'abc' is not a number"),
    ("x,y,z\n1,2,3,4\n", 2, "4 cells for the header's 3 columns"),
    ("x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0.01\n", 2, "norm 1.00005, not 1"),
    ("name,x,y,z\na,1,2,3\na,1,2,3\n", 3, "target 'a' given twice"),
    ("x,y,z\n1,2,3\n# units: length=mm\n", 3, "must come before the header"),
    ("# units: length=km\nx,y,z\n1,2,3\n", 1, "unknown length unit 'km'"),
    ("x,y,z\n", None, "no target"),
    ("# nothing\n", None, "no header"),
])
def test_a_bad_table_is_named_by_file_line_and_cause(tmp_path, text, line, match):
    with pytest.raises(TargetFileError, match=match) as caught:
        _read(tmp_path, text)
    assert caught.value.line == line and caught.value.path == str(tmp_path / "targets.csv")


def test_the_compensated_table_reads_back_as_its_targets_and_readings(tmp_path, calibrated_cases):
    case = calibrated_cases["kr5"]
    from helpers.compensation import configurations, frame_poses

    q = configurations("kr5", 4, seed=5)
    poses = frame_poses(case.nominal, "link_6", q)
    rows = ["# units: length=mm angle=deg", f"name,x,y,z,qw,qx,qy,qz,{JOINTS_HEADER}"]
    for k, (p, qi) in enumerate(zip(poses, q)):
        quat = pin.Quaternion(p[:3, :3])
        rows.append(",".join([f"p{k}", *map(str, p[:3, 3] * 1e3), *map(str, [quat.w, quat.x, quat.y, quat.z]),
                              *map(str, np.rad2deg(qi))]))
    (tmp_path / "targets.csv").write_text("\n".join(rows) + "\n")
    from pincal.compensation import program_texts

    table = compensate(case.folder, tmp_path / "targets.csv")
    (tmp_path / "out.csv").write_text(program_texts(table, "compensated")[0])
    back = read_csv_targets(tmp_path / "out.csv", KR5)
    assert [t.name for t in back.targets] == ["p0", "p1", "p2", "p3"] and back.units == ("mm", "deg")
    for t, commanded, readings in zip(back.targets, table.commanded, table.readings):
        np.testing.assert_allclose(t.pose, commanded, atol=1e-12)
        np.testing.assert_allclose(t.readings, readings, atol=1e-12)
    assert (table.correction_m > 1e-4).all()  # millimetres: the perturbation
