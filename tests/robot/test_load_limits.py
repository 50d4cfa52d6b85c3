"""URDF trees deeper than Pinocchio's recursive parser takes are refused before it sees them.

Before, a 5000-joint chain killed the process with SIGSEGV inside ``pin.buildModelFromXML``."""

from __future__ import annotations

import subprocess
import sys

import pytest

from helpers.chains import chain_urdf
from pincal.errors import RobotModelError
from pincal.robot.load import MAX_TREE_DEPTH, load_robot


def test_the_deepest_tree_allowed_loads_and_one_joint_more_is_refused(tmp_path):
    urdf = tmp_path / "deep.urdf"
    urdf.write_text(chain_urdf(MAX_TREE_DEPTH))
    assert load_robot(urdf, tip=f"b0_l{MAX_TREE_DEPTH}").n_joints == MAX_TREE_DEPTH
    urdf.write_text(chain_urdf(MAX_TREE_DEPTH + 1))
    with pytest.raises(RobotModelError) as err:
        load_robot(urdf, tip="b0_l1")
    assert f"{MAX_TREE_DEPTH + 1} joints deep" in str(err.value) and f"up to {MAX_TREE_DEPTH} deep" in str(err.value)


def test_depth_is_the_longest_branch_not_the_joint_count(tmp_path):
    urdf = tmp_path / "wide.urdf"
    urdf.write_text(chain_urdf(MAX_TREE_DEPTH // 2 + 1, branches=2))  # more joints than the limit, half as deep
    assert load_robot(urdf, tip="b1_l3").joint_names == ("b1_j1", "b1_j2", "b1_j3")


def test_joints_in_a_loop_are_refused(tmp_path):
    urdf = tmp_path / "loop.urdf"
    text = chain_urdf(3).replace("<parent link='root'/>", "<parent link='b0_l3'/>")
    urdf.write_text(text)
    with pytest.raises(RobotModelError, match="loop"):
        load_robot(urdf, tip="b0_l2")


def test_a_5000_joint_chain_is_one_line_not_a_crash(tmp_path):
    urdf = tmp_path / "long.urdf"
    urdf.write_text(chain_urdf(5000))
    done = subprocess.run([sys.executable, "-m", "pincal.cli", "plan", "--urdf", str(urdf)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2 and done.stdout == ""
    line, = done.stderr.strip().splitlines()
    assert line == (f"pincal plan: error: {urdf}: its joint tree is 5000 joints deep; pincal loads trees up to "
                    f"{MAX_TREE_DEPTH} deep (Pinocchio's URDF parser recurses once per level)")
