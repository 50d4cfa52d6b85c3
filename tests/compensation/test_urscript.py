"""URScript programs (``pincal.compensation.urscript``): the targets found and the ones kept, the
rewritten program differing from the input only on its target lines (difflib) and read back to
the compensated targets; bad programs named by file, line and cause."""

from __future__ import annotations

import difflib

import numpy as np
import pinocchio as pin
import pytest

from helpers import robot
from helpers.compensation import frame_poses, path_configurations, urscript_program
from pincal.compensation import TargetFileError, compensate, program_texts
from pincal.compensation.targets import JOINTS, POSE
from pincal.compensation.urscript import read_urscript

UR5 = robot("ur5").joint_names
TCP = np.eye(4)
TCP[:3, 3] = [0.0, 0.01, 0.12]


@pytest.fixture(scope="module")
def program_text():
    return urscript_program("ur5", path_configurations("ur5", 8, seed=11), tcp_offset=TCP)


def test_the_targets_and_what_is_kept(tmp_path, program_text):
    path = tmp_path / "cell.script"
    path.write_text(program_text)
    program = read_urscript(path, UR5)
    names = [t.name for t in program.targets]
    assert names == ["home", "approach", "line 11", "line 12", "line 13", "line 14", "line 15", "line 16"]
    assert [t.kind for t in program.targets] == [JOINTS, POSE, POSE, POSE, JOINTS, JOINTS, POSE, POSE]
    assert [(k.line, k.text) for k in program.kept] == [(10, "movel")]  # the pose_trans move
    for t in program.targets:
        np.testing.assert_allclose(t.tcp, TCP, atol=1e-12)
    # Poses as written: the tool0 pose times set_tcp's, in the base frame (Pinocchio's oracle).
    q = path_configurations("ur5", 8, seed=11)
    expected = frame_poses(robot("ur5"), "tool0", q, in_frame="base") @ TCP
    approach = program.targets[1]
    np.testing.assert_allclose(approach.pose, expected[1], atol=2e-6)
    np.testing.assert_allclose(program.targets[0].readings, q[0], atol=1e-6)


def _changed_lines(old: str, new: str) -> tuple[list[str], list[str]]:
    removed, added = [], []
    for line in difflib.unified_diff(old.splitlines(), new.splitlines(), lineterm="", n=0):
        if line.startswith("-") and not line.startswith("---"):
            removed.append(line[1:])
        elif line.startswith("+") and not line.startswith("+++"):
            added.append(line[1:])
    return removed, added


def test_only_the_target_lines_change_and_they_read_back(tmp_path, program_text, calibrated_cases):
    path = tmp_path / "cell.script"
    path.write_text(program_text)
    table = compensate(calibrated_cases["ur5"].folder, path)
    assert table.changed.all()
    text = program_texts(table, "Compensated by a test")[0]
    removed, added = _changed_lines(program_text, text)
    target_lines = {t.line for t in table.program.targets}
    old_lines = program_text.splitlines()
    assert removed == [old_lines[k - 1] for k in sorted(target_lines)]
    assert added[0] == "# Compensated by a test" and len(added) == len(removed) + 1
    for before, after in zip(removed, added[1:]):  # the same line, its numbers changed
        assert before.split("[")[0] == after.split("[")[0] and before.split("]")[1] == after.split("]")[1]
    (tmp_path / "back.script").write_text(text)
    back = read_urscript(tmp_path / "back.script", UR5)
    for t, commanded, readings in zip(back.targets, table.commanded, table.readings):
        if t.kind == POSE:
            np.testing.assert_allclose(t.pose[:3, 3], commanded[:3, 3], atol=1e-9)
            assert np.linalg.norm(pin.log3(t.pose[:3, :3].T @ commanded[:3, :3])) < 1e-9
        else:
            np.testing.assert_allclose(t.readings, readings, atol=1e-9)


@pytest.mark.parametrize("body, line, match", [
    ("  movel(p[0.1, 0.2, 0.3, 0, 0])", 2, "malformed target 'p\\[0.1, 0.2, 0.3, 0, 0\\]': 5 values"),
    ("  movej([0.1, 0.2, 0.3])", 2, "3 values for a joint list of the 6 joints"),
    ("  movel(p[0.1, 0.2, 0.3, 0, 0, 1e999])", 2, "is not a finite number"),
    ("  set_tcp(get_tcp_offset())\n  movel(p[0.4, 0.1, 0.3, 0, 3.1, 0])", 2, "set_tcp of a pose that is not written"),
    ("  textmsg(\"movej([1, 2, 3, 4, 5, 6])\")  # movel(p[1,2,3,4,5,6])", None, "no target"),
    ("  movel(pose_trans(get_actual_tcp_pose(), p[0, 0, 0.1, 0, 0, 0]))", None, "no target"),
])
def test_a_bad_program_is_named_by_file_line_and_cause(tmp_path, body, line, match):
    path = tmp_path / "bad.script"
    path.write_text(f"def prog():\n{body}\nend\n")
    with pytest.raises(TargetFileError, match=match) as caught:
        read_urscript(path, UR5)
    assert caught.value.line == line and caught.value.path == str(path)
