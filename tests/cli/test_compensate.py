"""``pincal compensate``: each format written with its summary; every bad input exits 2 with one line
naming the file, the line and the cause, and nothing written."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from helpers import robot
from helpers.compensation import frame_poses, krl_program, path_configurations, urscript_program
from pincal.cli import main

KR5 = robot("kr5").joint_names


def _kr5_table(path, rows=None):
    q = path_configurations("kr5", 3, seed=1)
    rows = rows or [[f"p{k}", *(frame_poses(robot("kr5"), "link_6", qi)[0][:3, 3] * 1e3)] for k, qi in enumerate(q)]
    path.write_text("# units: length=mm\nname,x,y,z\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


def test_each_format_is_written_with_its_summary(tmp_path, calibrated_cases, capsys):
    kr5, ur5 = calibrated_cases["kr5"].folder, calibrated_cases["ur5"].folder
    table = _kr5_table(tmp_path / "t.csv")
    (tmp_path / "u.script").write_text(urscript_program("ur5", path_configurations("ur5", 8, seed=2)))
    src, dat = krl_program(path_configurations("kr5", 5, seed=3))
    (tmp_path / "k.src").write_text(src)
    (tmp_path / "k.dat").write_text(dat)
    out = tmp_path / "out"
    for result, target, written in ((kr5, table, ["t.csv"]), (ur5, tmp_path / "u.script", ["u.script"]),
                                    (kr5, tmp_path / "k.src", ["k.src", "k.dat"])):
        assert main(["compensate", str(result), str(target), "--out", str(out / written[0])]) == 0
        printed = capsys.readouterr().out
        assert "compensated" in printed and "largest" in printed and "median" in printed
        assert printed.splitlines()[-1] == "wrote " + ", ".join(str(out / w) for w in written)
        for w in written:
            assert (out / w).is_file()
    assert sorted(p.name for p in out.iterdir()) == ["k.dat", "k.src", "t.csv", "u.script"]
    lines = (out / "t.csv").read_text().splitlines()
    assert lines[0].startswith("# Compensated by pincal") and lines[1] == "# units: length=mm angle=rad"
    assert lines[2] == "name," + ",".join(KR5) + ",x,y,z,correction_mm,correction_deg,residual_m,residual_rad,status"


def _expect_refusal(capsys, args, folder, *where):
    before = sorted(p.name for p in folder.iterdir())
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    for text in where:
        assert text in err[0], err[0]
    assert sorted(p.name for p in folder.iterdir()) == before  # nothing written, no temporary left
    return err[0]


def test_bad_inputs_exit_2_with_one_line_and_nothing_written(tmp_path, calibrated_cases, capsys):
    kr5, ur5 = str(calibrated_cases["kr5"].folder), str(calibrated_cases["ur5"].folder)
    out = str(tmp_path / "out.csv")
    far = _kr5_table(tmp_path / "far.csv", [["near", 1000, 0, 1000], ["far", 3000, 0, 1000]])
    _expect_refusal(capsys, ["compensate", kr5, str(far), "--out", out], tmp_path, f"{far}:4:", "target far",
                    "out of reach")
    script = tmp_path / "bad.script"
    script.write_text("def p():\n  movel(p[0.4, 0.1, 0.3, 0, 3.1])\nend\n")
    _expect_refusal(capsys, ["compensate", ur5, str(script), "--out", str(tmp_path / "o.script")], tmp_path,
                    f"{script}:2:", "malformed target")
    quaternion = tmp_path / "q.csv"
    quaternion.write_text("x,y,z,qw,qx,qy,qz\n1,0,1,0.9,0,0,0\n")
    _expect_refusal(capsys, ["compensate", kr5, str(quaternion), "--out", out], tmp_path, f"{quaternion}:2:",
                    "norm 0.9, not 1")
    src = tmp_path / "lonely.src"
    src.write_text("DEF lonely( )\nPTP XP1\nEND\n")
    _expect_refusal(capsys, ["compensate", kr5, str(src), "--out", str(tmp_path / "o.src")], tmp_path,
                    f"{src}:2:", "there is no lonely.dat")
    empty = tmp_path / "empty.script"
    empty.write_text("def p():\n  textmsg(\"nothing\")\nend\n")
    _expect_refusal(capsys, ["compensate", ur5, str(empty), "--out", str(tmp_path / "o.script")], tmp_path,
                    str(empty), "no target")
    table = _kr5_table(tmp_path / "good.csv")
    _expect_refusal(capsys, ["compensate", kr5, str(table), "--out", out, "--tcp", "flange"], tmp_path,
                    "--tcp flange", "no frame 'flange'", "calibrated.urdf")


def test_an_existing_output_is_replaced_only_with_force(tmp_path, calibrated_cases, capsys):
    kr5 = str(calibrated_cases["kr5"].folder)
    table = _kr5_table(tmp_path / "t.csv")
    out = tmp_path / "o.csv"
    out.write_text("mine\n")
    _expect_refusal(capsys, ["compensate", kr5, str(table), "--out", str(out)], tmp_path, f"{out}: exists")
    assert out.read_text() == "mine\n"
    assert main(["compensate", kr5, str(table), "--out", str(out), "--force"]) == 0
    assert out.read_text().startswith("# Compensated by pincal")


def test_options_and_the_nominal_robot_are_checked(tmp_path, calibrated_cases, capsys):
    folder = tmp_path / "moved"
    shutil.copytree(calibrated_cases["kr5"].folder, folder)
    report = json.loads((folder / "report.json").read_text())
    report["urdf"], report["robot"] = "/nowhere/my_kr5.urdf", "my_kr5"
    (folder / "report.json").write_text(json.dumps(report))
    table = _kr5_table(tmp_path / "t.csv")
    _expect_refusal(capsys, ["compensate", str(folder), str(table), "--out", str(tmp_path / "o.csv")], tmp_path,
                    "report.json", "/nowhere/my_kr5.urdf, is not there")
    assert main(["compensate", str(folder), str(table), "--out", str(tmp_path / "o.csv"), "--nominal", "kr5"]) == 0
    capsys.readouterr()
    src, dat = krl_program(path_configurations("kr5", 5, seed=4))
    (tmp_path / "k.src").write_text(src)
    (tmp_path / "k.dat").write_text(dat)
    _expect_refusal(capsys, ["compensate", str(folder), str(tmp_path / "k.src"), "--out", str(tmp_path / "k.txt"),
                             "--nominal", "kr5"], tmp_path, "--out", "NAME.src")
    _expect_refusal(capsys, ["compensate", str(folder), str(table), "--out", str(tmp_path / "p.csv"), "--margin",
                             "-1"], tmp_path, "--margin")


@pytest.mark.parametrize("option", [["--skip-unreachable"], []])
def test_skip_unreachable_leaves_the_target_and_lists_it(tmp_path, calibrated_cases, capsys, option):
    kr5 = str(calibrated_cases["kr5"].folder)
    far = _kr5_table(tmp_path / "far.csv", [["near", 1000, 0, 1000], ["far", 3000, 0, 1000]])
    status = main(["compensate", kr5, str(far), "--out", str(tmp_path / "o.csv"), *option])
    captured = capsys.readouterr()
    if not option:
        assert status == 2 and not (tmp_path / "o.csv").exists()
        return
    assert status == 0 and "skipped far (far.csv:4): out of reach" in captured.out
    rows = (tmp_path / "o.csv").read_text().splitlines()
    assert rows[-1].startswith("far,") and ",skipped: out of reach" in rows[-1]
    assert np.allclose([float(v) for v in rows[-1].split(",")[7:10]], [3000, 0, 1000])
