"""Robot loading: names, URDF paths, the chain, and refusal of bad URDFs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import robot

from pincal.errors import RobotModelError
from pincal.robots import load_robot


def test_kr5_chain_and_limits():
    r = robot("kr5")
    assert r.joint_names == tuple(f"joint_a{i}" for i in range(1, 7))
    np.testing.assert_allclose(np.rad2deg(r.lower), [-155, -180, -15, -350, -130, -350])
    np.testing.assert_allclose(np.rad2deg(r.upper), [155, 65, 158, 350, 130, 350])
    # The flange (tool0) sits 0.115 m beyond joint a6 along its axis.
    model, data = r.model, r.model.createData()
    pin.framesForwardKinematics(model, data, r.full_configuration(np.zeros(6)))
    flange = data.oMf[model.getFrameId("tool0")].translation
    a6 = data.oMi[r.joint_ids[-1]]
    axis = a6.rotation[:, 2]
    np.testing.assert_allclose(abs((flange - a6.translation) @ axis), 0.115, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(np.cross(flange - a6.translation, axis)), 0, atol=1e-12)


def test_kr5_meshes_resolve_from_installed_package():
    r = robot("kr5")
    geom = pin.buildGeomFromUrdf(r.model, str(r.urdf_path), pin.GeometryType.VISUAL, package_dirs=list(r.package_dirs))
    assert geom.ngeoms == 7
    assert all("rtbdata" in g.meshPath for g in geom.geometryObjects)


@pytest.mark.parametrize("name,n,tip", [("ur5", 6, "wrist_3_link"), ("ur10", 6, "wrist_3_link"), ("panda", 7, "panda_link7")])
def test_example_robot_data_arms(name, n, tip):
    r = robot(name)
    assert r.n_joints == n and r.tip_frame == tip


def test_panda_fingers_stay_out_of_the_chain():
    r = robot("panda")
    assert all("finger" not in j for j in r.joint_names)
    assert r.model.nq == 9


def test_tip_option_and_path_loading():
    path = robot("ur5").urdf_path
    r = load_robot(path, tip="tool0")
    assert r.tip_frame == "tool0" and r.n_joints == 6


def test_missing_urdf(tmp_path):
    with pytest.raises(RobotModelError, match="no such URDF"):
        load_robot(tmp_path / "nope.urdf")


def test_malformed_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(RobotModelError, match="malformed XML"):
        load_robot(bad)


def test_entities_are_refused(tmp_path):
    evil = tmp_path / "evil.urdf"
    evil.write_text(
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        "<robot name='r'><link name='a'>&x;</link></robot>"
    )
    with pytest.raises(RobotModelError, match="entity"):
        load_robot(evil)


@pytest.mark.parametrize("kind", ["prismatic", "continuous"])
def test_unsupported_joint_in_chain(tmp_path, kind):
    urdf = tmp_path / f"{kind}.urdf"
    limit = "<limit lower='-1' upper='1' effort='1' velocity='1'/>"
    urdf.write_text(
        "<robot name='r'><link name='l0'/><link name='l1'/><link name='l2'/>"
        f"<joint name='j1' type='revolute'><parent link='l0'/><child link='l1'/><axis xyz='0 0 1'/>{limit}</joint>"
        f"<joint name='j2' type='{kind}'><parent link='l1'/><child link='l2'/><origin xyz='0.3 0 0'/><axis xyz='0 0 1'/>{limit}</joint>"
        "</robot>"
    )
    with pytest.raises(RobotModelError, match=f"j2.*{kind}.*revolute"):
        load_robot(urdf, tip="l2")


def test_tip_not_in_model():
    with pytest.raises(RobotModelError, match="tip link 'nowhere'"):
        load_robot("kr5", tip="nowhere")


def test_unknown_name():
    with pytest.raises(RobotModelError, match="unknown robot"):
        load_robot("no_such_robot")
