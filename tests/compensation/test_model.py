"""The controllers' kinematics (``pincal.compensation.model``): TCP poses against Pinocchio's frame
forward kinematics, Jacobians against Pinocchio's frame Jacobians and finite differences, joint
maps (couplings, and a non-linear map by the chain rule), tool data carried to the nominal robot."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import robot
from helpers.compensation import SinusoidalJointMap, frame_poses
from pincal.compensation import Arm, LinearJointMap, TCPFrameError
from pincal.compensation.model import tool_placements
from pincal.measurements import Coupling, Measurements
from pincal.simulation import perturb_robot


def _arm(name, joint_map=None):
    r = robot(name)
    return Arm(r, joint_map or LinearJointMap.of_couplings((), r.n_joints))


@pytest.mark.parametrize("name", ["kr5", "ur5", "panda"])
def test_the_tcp_pose_is_pinocchios_frame_placement(name):
    arm = _arm(name)
    frame = "tool0" if arm.robot.model.existFrame("tool0") else arm.robot.tip_frame
    q = np.random.default_rng(1).uniform(arm.robot.lower, arm.robot.upper, (10, arm.n_joints))
    expected = frame_poses(arm.robot, frame, q)
    got = np.array([arm.tcp_pose(qi, arm.frame_in_last(frame)) for qi in q])
    np.testing.assert_allclose(got, expected, atol=1e-12)


@pytest.mark.parametrize("name", ["kr5", "ur5"])
def test_the_jacobian_is_pinocchios_frame_jacobian(name):
    arm = _arm(name)
    model, data = arm.robot.model, arm.robot.model.createData()
    frame = model.getFrameId("tool0")
    for q in np.random.default_rng(2).uniform(arm.robot.lower, arm.robot.upper, (5, arm.n_joints)):
        full = arm.robot.full_configuration(q)
        pin.computeJointJacobians(model, data, full)
        pin.framesForwardKinematics(model, data, full)
        oracle = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        columns = [model.joints[j].idx_v for j in arm.robot.joint_ids]
        _, jacobian = arm.tcp_jacobian(q, arm.frame_in_last("tool0"))
        np.testing.assert_allclose(jacobian, oracle[:, columns], atol=1e-12)


def _finite_difference(arm, q, tcp, h=1e-6):
    """(6, n) central differences of the TCP pose: position, and the rotation as log3(R(q+h) R(q-h)ᵀ)."""
    out = []
    for e in np.eye(len(q)):
        a, b = arm.tcp_pose(q + h * e, tcp), arm.tcp_pose(q - h * e, tcp)
        out.append(np.r_[(a[:3, 3] - b[:3, 3]) / (2 * h), pin.log3(a[:3, :3] @ b[:3, :3].T) / (2 * h)])
    return np.array(out).T


@pytest.mark.parametrize("joint_map", ["identity", "coupling", "sinusoidal"])
def test_the_jacobian_with_respect_to_the_readings_is_the_chain_rule(joint_map):
    r = robot("kr5")
    maps = {"identity": LinearJointMap.of_couplings((), 6),
            "coupling": LinearJointMap.of_couplings((Coupling(2, 1.0, 1), Coupling(5, -0.3, 4)), 6),
            "sinusoidal": SinusoidalJointMap(6)}
    arm = Arm(r, maps[joint_map])
    tcp = arm.frame_in_last("tool0")
    for q in np.random.default_rng(3).uniform(r.lower, r.upper, (4, 6)) * 0.8:
        np.testing.assert_allclose(arm.tcp_jacobian(q, tcp)[1], _finite_difference(arm, q, tcp), atol=1e-7)


def test_the_sinusoidal_map_moves_the_tcp_by_its_joint_errors():
    """The map is applied: the TCP is the plain model's at the mapped angles (a check that can fail)."""
    r = robot("ur5")
    plain, mapped = _arm("ur5"), Arm(r, SinusoidalJointMap(6))
    tcp = plain.frame_in_last("tool0")
    q = np.random.default_rng(4).uniform(-2, 2, 6)
    np.testing.assert_allclose(mapped.tcp_pose(q, tcp), plain.tcp_pose(mapped.joint_map.angles(q), tcp), atol=1e-15)
    assert np.linalg.norm(mapped.tcp_pose(q, tcp)[:3, 3] - plain.tcp_pose(q, tcp)[:3, 3]) > 1e-4


def test_the_couplings_map_is_the_inverse_of_the_measurements_readings():
    couplings = (Coupling(2, 1.0, 1), Coupling(3, -0.5, 0))
    joint_map = LinearJointMap.of_couplings(couplings, 6)
    meas = Measurements(tuple(f"j{i}" for i in range(6)), np.zeros(1, dtype=int), np.zeros((1, 6)),
                        np.zeros((1, 3)), np.zeros(1, dtype=int), couplings=couplings)
    model = np.random.default_rng(5).normal(size=(8, 6))
    for angles in model:
        np.testing.assert_allclose(joint_map.angles(meas.readings(angles)), angles, atol=1e-14)


def test_the_nominal_tool_is_the_calibrated_tool_on_the_nominal_flange():
    nominal = _arm("ur5")
    truth, _ = perturb_robot(nominal.robot, seed=3)
    calibrated = Arm(truth, nominal.joint_map)
    cal, nom = tool_placements(calibrated, nominal, "tool0")
    tip_cal, tip_nom = calibrated.robot.tip_placement().homogeneous, nominal.robot.tip_placement().homogeneous
    np.testing.assert_allclose(np.linalg.inv(tip_cal) @ cal, np.linalg.inv(tip_nom) @ nom, atol=1e-15)
    offset = np.eye(4)
    offset[:3, 3] = [0.01, 0.02, 0.15]
    cal_offset, nom_offset = tool_placements(calibrated, nominal, "tool0", offset)
    np.testing.assert_allclose(nom_offset, nom @ offset, atol=1e-15)
    np.testing.assert_allclose(cal_offset, cal @ offset, atol=1e-15)


@pytest.mark.parametrize("frame, match", [("no_such_frame", "no frame 'no_such_frame'"),
                                          ("base", "not on the last chain joint")])
def test_a_frame_that_cannot_be_a_tcp_is_named(frame, match):
    with pytest.raises(TCPFrameError, match=match):
        _arm("ur5").frame_in_last(frame)
