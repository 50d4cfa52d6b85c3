"""KUKA's conventions (``pincal.compensation.kuka``): the axis table against the KR5's URDF (axis
directions, zero, the data sheet's limits), A B C against an independent Euler composition, and
the S and T flags against the configurations that set them."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import pinocchio_axes, robot
from helpers.compensation import frame_poses
from pincal.compensation import Arm, LinearJointMap
from pincal.compensation.kuka import (
    KUKA_AXES,
    abc_near,
    abc_rotation,
    axis_readings,
    axis_values,
    branch_seeds,
    elbow_angle,
    flags_match,
    status_turn,
)

#: The KR5 arc's data sheet: axis ranges [deg], and which way each axis turns at zero (in $ROBROOT).
DATA_SHEET_RANGES = {"A1": (-155, 155), "A2": (-180, 65), "A3": (-15, 158), "A4": (-350, 350),
                     "A5": (-130, 130), "A6": (-350, 350)}
KUKA_AXIS_DIRECTIONS = {"A1": (0, 0, -1), "A2": (0, 1, 0), "A3": (0, 1, 0), "A4": (-1, 0, 0), "A5": (0, 1, 0),
                        "A6": (-1, 0, 0)}


def _kr5():
    r = robot("kr5")
    return Arm(r, LinearJointMap.of_couplings((), 6))


def test_the_axis_table_maps_the_data_sheet_onto_the_kr5_urdf():
    r = robot("kr5")
    assert [joint for _, joint, _, _ in KUKA_AXES] == list(r.joint_names)
    lower = axis_readings([DATA_SHEET_RANGES[a][0] for a, *_ in KUKA_AXES], r.joint_names)
    upper = axis_readings([DATA_SHEET_RANGES[a][1] for a, *_ in KUKA_AXES], r.joint_names)
    np.testing.assert_allclose(np.minimum(lower, upper), r.lower, atol=1e-9)
    np.testing.assert_allclose(np.maximum(lower, upper), r.upper, atol=1e-9)
    directions, _ = pinocchio_axes(r, axis_readings(np.zeros(6), r.joint_names))
    for (axis, *_), direction in zip(KUKA_AXES, directions):
        np.testing.assert_allclose(direction, KUKA_AXIS_DIRECTIONS[axis], atol=1e-12)
    # KUKA's zero: the arm stretched forward along +x, the flange beyond the wrist.
    flange = frame_poses(r, "tool0", axis_readings(np.zeros(6), r.joint_names))[0]
    assert flange[0, 3] > 1.4 and abs(flange[1, 3]) < 1e-12


def test_axis_values_and_readings_are_inverse():
    values = np.random.default_rng(1).uniform(-150, 150, 6)
    names = robot("kr5").joint_names
    np.testing.assert_allclose(axis_values(axis_readings(values, names), names), values, atol=1e-12)


def test_another_chain_has_no_kuka_axes():
    with pytest.raises(ValueError, match="ROS-Industrial KUKA chain"):
        axis_readings(np.zeros(6), robot("ur5").joint_names)


def test_abc_is_z_y_x_euler_angles_of_the_fixed_axes():
    rng = np.random.default_rng(2)
    for a, b, c in rng.uniform([-180, -90, -180], [180, 90, 180], (20, 3)):
        expected = pin.rpy.rpyToMatrix(np.deg2rad(c), np.deg2rad(b), np.deg2rad(a))  # Rz(yaw) Ry(pitch) Rx(roll)
        np.testing.assert_allclose(abc_rotation([a, b, c]), expected, atol=1e-14)
        np.testing.assert_allclose(abc_near(abc_rotation([a, b, c])), [a, b, c], atol=1e-9)


@pytest.mark.parametrize("old", [(170.0, 30.0, -175.0), (-10.0, 150.0, 190.0), (-179.0, -60.0, 359.0)])
def test_abc_written_back_is_the_triple_nearest_the_old_one(old):
    """A turn of a few µrad changes the numbers by as little, whichever of the two triples and turns the file used."""
    turned = abc_rotation(old) @ pin.exp3(np.array([1e-6, -2e-6, 1e-6]))
    near = abc_near(turned, np.array(old))
    np.testing.assert_allclose(abc_rotation(near), turned, atol=1e-12)
    assert np.abs(near - old).max() < 1e-3


@pytest.mark.parametrize("old", [(45.0, 90.0, 10.0), (5.0, -90.0, 80.0)])
def test_at_b_90_the_old_c_is_kept(old):
    """B = ±90°: A and C turn about one axis, only A - C (or A + C) is fixed; C stays as written."""
    near = abc_near(abc_rotation(old), np.array(old))
    np.testing.assert_allclose(abc_rotation(near), abc_rotation(old), atol=1e-12)
    np.testing.assert_allclose(near, old, atol=1e-9)


def test_the_elbow_angle_is_that_of_the_kr5_forearm_offset():
    """A3 stretches the arm when the forearm (620 mm, 120 mm above A3) lines up with A2-A3 (600 mm)."""
    assert np.rad2deg(elbow_angle(_kr5())) == pytest.approx(np.rad2deg(np.arctan2(120, 620)), abs=1e-9)


def test_status_and_turn_follow_the_axes():
    arm, names = _kr5(), robot("kr5").joint_names
    home = axis_readings([0, -90, 90, 0, 30, 0], names)
    assert status_turn(arm, home) == (0b010, 0b000010)  # A3 past the elbow angle; A2 negative
    flipped = axis_readings([-20, -90, 90, 10, -30, -5], names)
    assert status_turn(arm, flipped) == (0b110, 0b110011)  # A5 <= 0; A1, A2, A5, A6 negative
    low_elbow = axis_readings([0, -60, 5, 0, 30, 0], names)
    assert status_turn(arm, low_elbow)[0] & 0b010 == 0
    overhead = axis_readings([0, -150, 60, 0, 30, 0], names)  # the upper arm leaning back: wrist behind A1
    wrist = frame_poses(robot("kr5"), "link_5", overhead)[0][:3, 3]
    assert wrist[0] < 0 and status_turn(arm, overhead)[0] & 0b001


def test_the_flipped_wrist_seed_is_the_same_pose():
    arm, names = _kr5(), robot("kr5").joint_names
    seed = axis_readings([10, -80, 100, 40, 35, -60], names)
    tcp = arm.frame_in_last("tool0")
    seeds = branch_seeds(arm, seed, turn=0b000000)
    poses = [arm.tcp_pose(s, tcp) for s in seeds]
    for p in poses:
        np.testing.assert_allclose(p, poses[0], atol=1e-12)
    assert any(s[4] < 0 for s in seeds) and any(np.allclose(s, seed) for s in seeds)


def test_a_flag_on_its_boundary_matches_either_way():
    arm, names = _kr5(), robot("kr5").joint_names
    on_zero = axis_readings([10, -80, 95, 15, 45, 1e-4], names)  # A6 at 0, written rounded
    s, t = status_turn(arm, on_zero)
    assert flags_match(arm, on_zero, (s, t)) and flags_match(arm, on_zero, (s, t | 0b100000))
    clear = axis_readings([10, -80, 95, 15, 45, 1.0], names)
    assert not flags_match(arm, clear, (s, t | 0b100000)) and not flags_match(arm, clear, (s ^ 0b100, t))
