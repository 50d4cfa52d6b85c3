"""KUKA KRL programs (``pincal.compensation.krl``): the points of a ``.src`` and its ``.dat``, the
rewritten files differing only on the target lines (difflib), S, T and the external axes kept,
read back to the compensated targets; bad programs named by file, line and cause."""

from __future__ import annotations

import difflib

import numpy as np
import pinocchio as pin
import pytest

from helpers import robot
from helpers.compensation import frame_poses, krl_program, path_configurations
from pincal.compensation import TargetFileError, compensate, program_texts
from pincal.compensation.krl import read_krl
from pincal.compensation.kuka import axis_readings, status_turn
from pincal.compensation.targets import JOINTS, POSE

KR5 = robot("kr5").joint_names
Q = path_configurations("kr5", 5, seed=21)


@pytest.fixture
def files(tmp_path):
    src, dat = krl_program(Q)
    (tmp_path / "cell.src").write_text(src)
    (tmp_path / "cell.dat").write_text(dat)
    return tmp_path / "cell.src", src, dat


def test_the_points_of_the_src_and_its_dat(files):
    path, src, dat = files
    program = read_krl(path, KR5)
    assert [(t.name, t.file, t.kind) for t in program.targets] == [
        ("line 9", 0, JOINTS), ("line 15", 0, POSE), ("XP1", 1, POSE), ("XP2", 1, POSE), ("XP4", 1, JOINTS)]
    assert [(k.line, k.text) for k in program.kept] == [(14, "LIN_REL"), (18, "PTP $POS_ACT")]
    by_name = {t.name: t for t in program.targets}
    from pincal.compensation import Arm, LinearJointMap

    arm = Arm(robot("kr5"), LinearJointMap.of_couplings((), 6))
    assert by_name["XP1"].branch == status_turn(arm, Q[1])  # used by a PTP: its S and T count
    assert by_name["XP2"].branch is None  # a FRAME, moved to by LIN
    np.testing.assert_allclose(by_name["XP4"].readings, Q[4], atol=1e-6)
    expected = frame_poses(robot("kr5"), "tool0", Q[1], in_frame="base")[0]  # Pinocchio's oracle
    np.testing.assert_allclose(by_name["XP1"].pose[:3, 3], expected[:3, 3], atol=1e-6)
    assert np.linalg.norm(pin.log3(by_name["XP1"].pose[:3, :3].T @ expected[:3, :3])) < 2e-5  # 3 decimals
    run = sorted(program.targets, key=lambda t: t.order)  # the .src's moves, a declared point at its first
    assert [t.name for t in run] == ["line 9", "XP1", "XP2", "line 15", "XP4"]


def _changes(old: str, new: str) -> list[tuple[str, str]]:
    lines = [x for x in difflib.ndiff(old.splitlines(), new.splitlines()) if x[:2] in ("- ", "+ ")]
    return [(a[2:], b[2:]) for a, b in zip(lines[::2], lines[1::2])]


def test_only_the_target_lines_change_and_they_read_back(files, tmp_path, calibrated_cases):
    path, src, dat = files
    table = compensate(calibrated_cases["kr5"].folder, path)
    assert table.changed.all()
    new_src, new_dat = program_texts(table, "Compensated by a test")
    for old, new, lines in ((src, new_src, {9, 15}), (dat, new_dat, {6, 8, 9})):
        new_lines = new.splitlines()
        assert new_lines[2] == "; Compensated by a test" and new_lines[:2] == old.splitlines()[:2]
        without = "\n".join(new_lines[:2] + new_lines[3:]) + "\n"
        changed = [k + 1 for k, (a, b) in enumerate(zip(old.splitlines(), without.splitlines())) if a != b]
        assert set(changed) == lines and len(without.splitlines()) == len(old.splitlines())
        for k in changed:  # S, T, E1..E6 and the rest of the line as written
            a, b = old.splitlines()[k - 1], without.splitlines()[k - 1]
            keep = lambda s: [c.split()[0] for c in s.split(",")]  # noqa: E731
            assert keep(a) == keep(b) and a.split(",S ")[1:] == b.split(",S ")[1:]
    (tmp_path / "back").mkdir()
    (tmp_path / "back" / "cell.src").write_text(new_src)
    (tmp_path / "back" / "cell.dat").write_text(new_dat)
    back = read_krl(tmp_path / "back" / "cell.src", KR5)
    for t, commanded, readings in zip(back.targets, table.commanded, table.readings):
        if t.kind == POSE:
            np.testing.assert_allclose(t.pose[:3, 3], commanded[:3, 3], atol=1e-9)
            assert np.linalg.norm(pin.log3(t.pose[:3, :3].T @ commanded[:3, :3])) < 1e-9
        else:
            np.testing.assert_allclose(t.readings, readings, atol=1e-9)


def _bad(tmp_path, src, dat=None):
    (tmp_path / "p.src").write_text(src)
    if dat is not None:
        (tmp_path / "p.dat").write_text(dat)
    return tmp_path / "p.src"


@pytest.mark.parametrize("src, dat, where, line, match", [
    ("DEF p( )\nPTP XP1\nEND\n", None, "p.src", 2, "XP1 is not declared in p.src and there is no p.dat"),
    ("DEF p( )\nPTP {A1 0, A2 -90}\nEND\n", None, "p.src", 2, "partial axes aggregate \\(no A3, A4, A5, A6\\)"),
    ("DEF p( )\nLIN {X 1, Y 2, Z 3, A 0, B 0, C zero}\nEND\n", None, "p.src", 2, "C 'zero' is not a number"),
    ("DEF p( )\nPTP XP1\nEND\n", "DEFDAT p\nDECL E6POS XP1={X 1,Y 2,Z 3,A 0,B 0}\nENDDAT\n", "p.dat", 2,
     "partial Cartesian aggregate \\(no C\\)"),
    ("DEF p( )\nXP1={A1 0,A2 -90,A3 90,A4 0,A5 30,A6 0}\nPTP XP1\nEND\n",
     "DEFDAT p\nDECL E6AXIS XP1={A1 0,A2 -90,A3 90,A4 0,A5 30,A6 0}\nENDDAT\n", "p.dat", 2, "XP1 is defined twice"),
    ("DEF p( )\nPTP_REL {A1 10}\n; PTP {A1 0, A2 0, A3 0, A4 0, A5 0, A6 0}\nEND\n", None, "p.src", None,
     "no target"),
])
def test_a_bad_program_is_named_by_file_line_and_cause(tmp_path, src, dat, where, line, match):
    with pytest.raises(TargetFileError, match=match) as caught:
        read_krl(_bad(tmp_path, src, dat), KR5)
    assert caught.value.path == str(tmp_path / where) and caught.value.line == line


def test_a_point_declared_in_neither_file_is_kept_and_listed(tmp_path):
    path = _bad(tmp_path, "DEF p( )\nPTP XHOME\nPTP {A1 0, A2 -90, A3 90, A4 0, A5 30, A6 0}\nEND\n",
                "DEFDAT p\nENDDAT\n")
    program = read_krl(path, KR5)
    assert len(program.targets) == 1 and [(k.line, k.text) for k in program.kept] == [(2, "PTP XHOME")]
    np.testing.assert_allclose(program.targets[0].readings, axis_readings([0, -90, 90, 0, 30, 0], KR5))


def test_s_and_t_are_rewritten_when_the_compensated_readings_have_others(files):
    """A point whose axis crosses 0 when compensated: its T says so, in the file's own notation."""
    from pincal.compensation.krl import rewrite_krl

    path, src, dat = files
    text = dat.replace(",S {},T {}".format(*read_krl(path, KR5).targets[2].branch), ",S 'B010',T 'B000010'")
    path.with_suffix(".dat").write_text(text)
    program = read_krl(path, KR5)
    xp1 = [t.name for t in program.targets].index("XP1")
    assert program.targets[xp1].branch == (2, 2)
    flags = [None] * len(program.targets)
    flags[xp1] = (2, 34)
    changed = np.zeros(len(program.targets), dtype=bool)
    changed[xp1] = True
    commanded = np.array([np.eye(4)] * len(program.targets))
    commanded[xp1] = program.targets[xp1].pose
    new_dat = rewrite_krl(program, changed, np.zeros((5, 6)), commanded, "p", flags)[1]
    line = new_dat.splitlines()[program.targets[xp1].line]  # one comment line above
    assert ",S 'B010',T 'B100010'," in line and line.count("'B") == 2


def test_declarations_no_move_goes_to_are_not_read_as_points(tmp_path):
    """A partial FRAME and an FDAT in the .dat stay as they are; only points moved to must be complete."""
    path = _bad(tmp_path, "DEF p( )\nPTP XP1\nEND\n", "DEFDAT p\nDECL FRAME OFFSET1={X 10}\n"
                "DECL FDAT FP1={TOOL_NO 1,BASE_NO 0}\nDECL E6AXIS XP1={A1 0,A2 -90,A3 90,A4 0,A5 30,A6 0}\nENDDAT\n")
    program = read_krl(path, KR5)
    assert [(t.name, t.line) for t in program.targets] == [("XP1", 4)]
    bad = _bad(tmp_path, "DEF p( )\nPTP FP1\nEND\n", "DEFDAT p\nDECL FDAT FP1={TOOL_NO 1,BASE_NO 0}\nENDDAT\n")
    with pytest.raises(TargetFileError, match="FDAT FP1 is no point: a move goes to it"):
        read_krl(bad, KR5)
