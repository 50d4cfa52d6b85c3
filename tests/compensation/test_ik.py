"""The solver (``pincal.compensation.ik``): targets reached to the tolerance, checked by Pinocchio's
forward kinematics; a non-linear joint map; position targets; the distance to a singularity
against the wrist and elbow angles that make the KR5 and the UR5 singular."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import robot
from helpers.compensation import SinusoidalJointMap, configurations, frame_poses
from pincal.compensation import Arm, LinearJointMap, singularity_distance, solve_ik
from pincal.compensation.ik import TOLERANCE_M, TOLERANCE_RAD


def _arm(name, joint_map=None):
    r = robot(name)
    return Arm(r, joint_map or LinearJointMap.of_couplings((), r.n_joints))


@pytest.mark.parametrize("name", ["kr5", "ur5", "panda"])
def test_targets_near_the_seed_are_reached_to_rounding(name):
    arm = _arm(name)
    tcp = arm.frame_in_last("tool0") if arm.robot.model.existFrame("tool0") else np.eye(4)
    frame = "tool0" if arm.robot.model.existFrame("tool0") else arm.robot.tip_frame
    rng = np.random.default_rng(1)
    q = rng.uniform(arm.robot.lower, arm.robot.upper, (20, arm.n_joints)) * 0.8
    goals = frame_poses(arm.robot, frame, q)
    for qi, goal in zip(q, goals):
        solution = solve_ik(arm, goal, tcp, qi + rng.normal(0, 0.05, arm.n_joints))
        assert solution.reached and solution.residual_m < 1e-12 and solution.residual_rad < 1e-12
        reached = frame_poses(arm.robot, frame, solution.readings)[0]  # the oracle, not the solver's own FK
        assert np.linalg.norm(reached[:3, 3] - goal[:3, 3]) < TOLERANCE_M
        assert np.linalg.norm(pin.log3(reached[:3, :3].T @ goal[:3, :3])) < TOLERANCE_RAD
        if name != "panda":  # six joints: the one solution on the seed's branch
            np.testing.assert_allclose(solution.readings, qi, atol=1e-9)


def test_a_non_linear_joint_map_is_solved_through_the_chain_rule():
    r = robot("kr5")
    joint_map = SinusoidalJointMap(6)
    arm = Arm(r, joint_map)
    tcp = arm.frame_in_last("tool0")
    for q in configurations("kr5", 10, seed=2):
        goal = frame_poses(r, "tool0", q)[0]
        solution = solve_ik(arm, goal, tcp, q)
        assert solution.reached and solution.iterations <= 8  # Newton's convergence: the Jacobian is right
        reached = frame_poses(r, "tool0", joint_map.angles(solution.readings))[0]  # Pinocchio at the model angles
        assert np.linalg.norm(reached[:3, 3] - goal[:3, 3]) < TOLERANCE_M
        assert np.abs(solution.readings - q).max() > 1e-4  # the joint errors were compensated


def test_a_position_target_moves_the_readings_little():
    arm = _arm("ur5")
    tcp = arm.frame_in_last("tool0")
    for q in configurations("ur5", 5, seed=3):
        goal = frame_poses(arm.robot, "tool0", q)[0]
        goal[:3, 3] += [0.002, -0.001, 0.0015]
        position = solve_ik(arm, goal, tcp, q, oriented=False)
        full = solve_ik(arm, goal, tcp, q)  # the seed's orientation kept too
        assert position.reached and np.isnan(position.residual_rad)
        assert np.linalg.norm(arm.tcp_pose(position.readings, tcp)[:3, 3] - goal[:3, 3]) < TOLERANCE_M
        assert np.linalg.norm(position.readings - q) < np.linalg.norm(full.readings - q)


def test_a_target_out_of_reach_is_not_reached():
    arm = _arm("kr5")
    goal = np.eye(4)
    goal[:3, 3] = [3.0, 0.0, 1.0]  # twice the KR5's reach
    solution = solve_ik(arm, goal, arm.frame_in_last("tool0"), np.zeros(6))
    assert not solution.reached and solution.residual_m > 1.0


@pytest.mark.parametrize("wrist_deg", [0.0, 0.5, 2.0, 5.0])
def test_the_kr5_wrist_singularity_is_at_its_a5_angle(wrist_deg):
    """A5 = 0 aligns A4 and A6: the distance is the A5 angle itself (to first order)."""
    arm = _arm("kr5")
    q = np.deg2rad([20, -70, 100, 30, wrist_deg, -40])
    distance = np.rad2deg(singularity_distance(arm, q, arm.frame_in_last("tool0")))
    assert distance == pytest.approx(wrist_deg, abs=0.02 + 0.02 * wrist_deg)


@pytest.mark.parametrize("elbow_deg", [1.0, 3.0, -4.0])
def test_the_ur5_elbow_singularity_is_at_its_elbow_angle(elbow_deg):
    """The UR5's elbow at 0 stretches the arm: its distance from there is the elbow angle."""
    arm = _arm("ur5")
    q = np.deg2rad([30, -60, elbow_deg, -80, 70, 20])
    distance = np.rad2deg(singularity_distance(arm, q, arm.frame_in_last("tool0")))
    assert distance == pytest.approx(abs(elbow_deg), rel=0.05)
