"""The calibrated chain: the only longest revolute run without a tip, refused branches, floating roots and
mimic joints (each one line naming what to do), and the tip's frame found by type, not by name alone."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from helpers import robot
from pincal.cli import main
from pincal.errors import RobotModelError
from pincal.robot.load import load_robot

_LIMIT = "<limit lower='-2' upper='2' effort='1' velocity='1'/>"


def _joint(name: str, parent: str, child: str, kind: str = "revolute", extra: str = "", xyz: str = "0 0 0.2") -> str:
    limit = _LIMIT if kind in ("revolute", "prismatic") else ""
    return (f"<joint name='{name}' type='{kind}'><parent link='{parent}'/><child link='{child}'/>"
            f"<origin xyz='{xyz}'/><axis xyz='0 1 0'/>{limit}{extra}</joint>")


def _urdf(tmp_path, joints: list[str], name: str = "r.urdf"):
    links = sorted({part.split("'")[1] for j in joints for part in j.split("link=")[1:]})
    path = tmp_path / name
    path.write_text("<robot name='r'>" + "".join(f"<link name='{n}'/>" for n in links) + "".join(joints) + "</robot>")
    return path


def _yourdfpy_chain(path, tip: str) -> tuple[str, ...]:
    """The joints from the root to ``tip``, walked by an independent URDF reader (yourdfpy)."""
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False)
    by_child = {j.child: j for j in urdf.robot.joints}
    out, link = [], tip
    while link in by_child:
        out.append(by_child[link].name)
        link = by_child[link].parent
    return tuple(j for j in reversed(out) if urdf.joint_map[j].type != "fixed")


def test_branching_revolute_chains_are_not_guessed(tmp_path):
    """A humanoid's torso with two arms: the two chains end at l_hand and r_hand; --tip picks one."""
    joints = [_joint("waist", "base", "torso"),
              _joint("l1", "torso", "l_upper"), _joint("l2", "l_upper", "l_hand"),
              _joint("r1", "torso", "r_upper"), _joint("r2", "r_upper", "r_hand")]
    path = _urdf(tmp_path, joints)
    with pytest.raises(RobotModelError) as info:
        load_robot(path)
    text = str(info.value)
    assert "branch at link 'torso'" in text and "l_hand" in text and "r_hand" in text and "--tip" in text
    r = load_robot(path, tip="r_hand")
    assert r.joint_names == _yourdfpy_chain(path, "r_hand") == ("waist", "r1", "r2")


def test_a_humanoid_description_asks_for_the_tip():
    """example-robot-data's simple humanoid (legs, arms, head from its waist): once refused, then its left
    arm by --tip, joint for joint as yourdfpy walks it."""
    from example_robot_data.robots_loader import getModelPath

    path = getModelPath("simple_humanoid_description/urdf/simple_humanoid.urdf")
    path = f"{path}/simple_humanoid_description/urdf/simple_humanoid.urdf"
    with pytest.raises(RobotModelError, match="branch at link .*--tip LINK .*l_wrist"):
        load_robot(path)
    assert load_robot(path, tip="l_wrist").joint_names == _yourdfpy_chain(path, "l_wrist")


@pytest.mark.parametrize("tip", [None, "l2"])
def test_a_floating_root_says_what_to_do(tmp_path, tip):
    path = _urdf(tmp_path, ["<joint name='float' type='floating'><parent link='world'/><child link='base'/></joint>",
                            _joint("j1", "base", "l1"), _joint("j2", "l1", "l2")])
    with pytest.raises(RobotModelError) as info:
        load_robot(path, tip=tip)
    text = str(info.value)
    assert "'float' attaches 'base' to the root as a floating joint" in text
    assert "free-flying base" in text and "the arm's own URDF" in text and "--tip" in text


def test_a_floating_root_is_one_line_exit_2(tmp_path, capsys):
    path = _urdf(tmp_path, ["<joint name='float' type='floating'><parent link='world'/><child link='base'/></joint>",
                            _joint("j1", "base", "l1"), _joint("j2", "l1", "l2")])
    assert main(["plan", "--urdf", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "floating joint" in err


def test_a_mimic_joint_in_the_chain_is_refused(tmp_path):
    """j3 follows j2 (``<mimic>``): no sweep turns either alone. Pinocchio alone would make j3 independent."""
    mimic = "<mimic joint='j2' multiplier='-1' offset='0'/>"
    path = _urdf(tmp_path, [_joint("j1", "base", "l1"), _joint("j2", "l1", "l2"),
                            _joint("j3", "l2", "l3", extra=mimic), _joint("j4", "l3", "l4")])
    assert pin.buildModelFromUrdf(str(path)).nq == 4  # what a plain load would calibrate
    with pytest.raises(RobotModelError) as info:
        load_robot(path)
    text = str(info.value)
    assert "joint 'j3'" in text and "mimics 'j2'" in text and "--coupling 'j3 += K * j2'" in text and "--tip" in text
    assert load_robot(path, tip="l2").joint_names == ("j1", "j2")  # the chain before it


def test_the_so100_tip_is_its_link_not_the_joint_of_the_same_name():
    """SO-100: link 'gripper' and joint 'gripper' (the jaw): a lookup by name alone is ambiguous."""
    r = robot("so100")
    named = [f for f in r.model.frames if f.name == "gripper"]
    assert {f.type for f in named} == {pin.FrameType.BODY, pin.FrameType.JOINT}
    frame = r.model.frames[r.tip_frame_id]
    assert frame.name == "gripper" and frame.type == pin.FrameType.BODY
    assert frame.parentJoint == r.joint_ids[-1]
    # The tip's placement is the URDF's: yourdfpy's transform from wrist_roll's child to 'gripper' at zero.
    urdf = yourdfpy.URDF.load(str(r.urdf_path), load_meshes=False, build_scene_graph=True)
    child = urdf.joint_map["wrist_roll"].child
    np.testing.assert_allclose(r.tip_placement().homogeneous, urdf.get_transform("gripper", child), atol=1e-12)
