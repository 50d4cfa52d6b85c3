"""Poses chosen for observability: the D-optimal choice beats random poses of the same count.

Same robot, same seed, same candidates: the predicted RMS error of the calibrated robot
(``plan.predict_campaign``: the refinement's covariance at the nominal robot, in the identified
base frame, over 1000 random configurations: a computation of its own, not the selection's
criterion) is lower with the poses the greedy D-optimal selection chose than with the first ones
drawn, beside sweeps and alone. The model the selection differentiates is checked against
Pinocchio's forward kinematics.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from helpers import pinocchio_points, robot
from pincal.measurements import POSE
from pincal.planning import predict_campaign, select_poses
from pincal.planning.collision import build_collision_checker
from pincal.planning.poses import free_candidates, nominal_model
from pincal.simulation import CampaignPlan, sweep_angles

FIXTURE = np.array([0.05, 0.03, 0.08])
MARGIN = np.deg2rad(2.0)
LOCKS = {"kr5": np.zeros(6), "ur5": np.deg2rad([0.0, -90.0, 0.0, -90.0, 0.0, 0.0])}
NOISE = 1e-4


@functools.cache
def candidates(name: str) -> np.ndarray:
    r = robot(name)
    checker = build_collision_checker(r, 0.0, FIXTURE, 0.05)
    return free_candidates(r, checker, 300, np.random.default_rng(11), MARGIN, LOCKS[name])


def _sweep_rows(name: str) -> tuple[np.ndarray, np.ndarray]:
    r, lock = robot(name), LOCKS[name]
    rows, kind = [], []
    for j in range(r.n_joints):
        block = np.tile(lock, (12, 1))
        block[:, j] = sweep_angles(r.lower[j], r.upper[j], 12, np.deg2rad(90.0), lock[j])
        rows.append(block)
        kind.append(np.full(12, j))
    return np.vstack(rows), np.concatenate(kind)


def _predicted(name: str, sweeps: tuple[np.ndarray, np.ndarray] | None, poses: np.ndarray) -> float:
    r = robot(name)
    q = poses if sweeps is None else np.vstack([sweeps[0], poses])
    kind = np.full(len(poses), POSE) if sweeps is None else np.concatenate([sweeps[1], np.full(len(poses), POSE)])
    plan = CampaignPlan(lock=tuple(LOCKS[name]), fixture=tuple(FIXTURE))
    return predict_campaign(r, q, kind, plan, NOISE, seed=3).predicted_rms


@pytest.mark.parametrize("name", ["kr5", "ur5"])
@pytest.mark.parametrize("with_sweeps", [True, False], ids=["beside sweeps", "poses alone"])
def test_d_optimal_poses_beat_random_ones_of_the_same_count(name, with_sweeps):
    r = robot(name)
    pool = candidates(name)
    assert len(pool) == 300
    sweeps = _sweep_rows(name) if with_sweeps else None
    point = r.tip_placement().act(FIXTURE)[None]
    for count in (10, 30):
        chosen = select_poses(r, pool, count, point, prior=None if sweeps is None else sweeps[0])
        drawn = select_poses(r, pool, count, point, prior=None if sweeps is None else sweeps[0], criterion="random")
        assert len(chosen) == len(drawn) == count and np.array_equal(drawn.chosen, np.arange(count))
        best, random = _predicted(name, sweeps, chosen.q), _predicted(name, sweeps, drawn.q)
        assert np.isfinite(best) and best < random, f"{count} poses: D-optimal {best * 1e3:.4g} mm, " \
            f"random {random * 1e3:.4g} mm"


def test_the_prefix_of_a_selection_is_the_selection_of_that_many():
    r, pool = robot("kr5"), candidates("kr5")
    point = r.tip_placement().act(FIXTURE)[None]
    ten = select_poses(r, pool, 10, point)
    thirty = select_poses(r, pool, 30, point)
    continued = select_poses(r, pool, 30, point, initial=ten.chosen)
    assert np.array_equal(thirty.chosen[:10], ten.chosen)
    assert np.array_equal(continued.chosen, thirty.chosen)
    assert np.all(np.diff(thirty.gains[5:]) <= 1e-9)  # past the start, each pose adds less (submodular)


def test_a_pose_refused_by_its_move_is_passed_over():
    """Refusing the best candidate gives the selection among the candidates without it."""
    r, pool = robot("ur5"), candidates("ur5")
    point = r.tip_placement().act(FIXTURE)[None]
    first = int(select_poses(r, pool, 1, point).chosen[0])
    picky = select_poses(r, pool, 5, point, eligible=lambda q: not np.array_equal(q, pool[first]))
    without = select_poses(r, np.delete(pool, first, axis=0), 5, point)
    assert picky.refused == (first,) and first not in picky.chosen
    np.testing.assert_array_equal(picky.q, without.q)
    with pytest.raises(ValueError):
        select_poses(r, pool, 5, point, criterion="a-optimal")


@pytest.mark.parametrize("name", ["kr5", "ur5", "panda"])
def test_the_selections_model_is_the_nominal_robot(name):
    r = robot(name)
    point = r.tip_placement().act(FIXTURE)
    model = nominal_model(r, point[None])
    q = np.random.default_rng(5).uniform(r.lower, r.upper, (20, r.n_joints))
    np.testing.assert_allclose(model.predict(q), pinocchio_points(r, q, point), rtol=0, atol=1e-12)
