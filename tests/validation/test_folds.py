"""The folds of a cross-validation (``pincal.validation.folds``): by configuration, a joint's only
sweep in K arcs of consecutive readings, a joint's several sweeps whole and apart, poses dealt
evenly, base and points-only rows in every training."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from helpers.validation import rigid_campaign
from pincal.measurements import BASE, POSE, Measurements
from pincal.simulation import CampaignPlan
from pincal.validation import CrossValidationError, fold_assignment


def _campaign(**plan) -> Measurements:
    return rigid_campaign("kr5", CampaignPlan(points=20, **plan))[1].measurements


def _configurations(meas: Measurements, rows: np.ndarray) -> list[tuple]:
    return [(int(meas.kind[r]), int(meas.sweep[r]), *meas.q[r]) for r in rows]


def test_every_target_of_a_configuration_is_in_one_fold_and_base_rows_in_none():
    meas = _campaign(targets=3, poses=10)
    fold, whole, _ = fold_assignment(meas, 4)
    assert whole == ()
    assert (fold[meas.kind == BASE] == -1).all() and (fold[meas.kind != BASE] >= 0).all()
    by_configuration = {}
    for r, key in zip(range(len(meas)), _configurations(meas, np.arange(len(meas)))):
        by_configuration.setdefault(key, set()).add(int(fold[r]))
    assert all(len(folds) == 1 for folds in by_configuration.values())


def test_a_joints_only_sweep_is_cut_into_k_arcs_of_consecutive_readings():
    meas = _campaign(points_only=(3,))
    fold, _, words = fold_assignment(meas, 5)
    for s in range(meas.n_sweeps):
        rows = meas.rows_of_sweep(s)
        j = meas.sweep_joint(s)
        labels = fold[rows[np.argsort(meas.q[rows, j])]] if not meas.points_only(s) else fold[rows]
        if meas.points_only(s):
            assert (labels == -1).all()  # every fold trains on it: no model predicts it
            continue
        runs = labels[np.r_[True, labels[1:] != labels[:-1]]]
        assert sorted(runs) == list(range(5))  # five arcs, each one run of readings, one per fold
        assert np.ptp(np.bincount(labels)) <= 1
    assert "cut into 5 arcs" in words and "points-only sweep row(s) in every fold's training" in words


def _two_sweeps_of(meas: Measurements, other: Measurements, joint: int) -> Measurements:
    """``meas`` with the sweep of ``joint`` of ``other`` (another lock) appended as a second sweep."""
    rows = other.sweep_rows(joint)
    sweep = np.concatenate([meas.sweep, np.full(len(rows), meas.n_sweeps)])
    return dataclasses.replace(
        meas, kind=np.concatenate([meas.kind, other.kind[rows]]), q=np.vstack([meas.q, other.q[rows]]),
        points=np.vstack([meas.points, other.points[rows]]),
        source_lines=np.zeros(len(meas) + len(rows), dtype=int),
        target=np.concatenate([meas.target, other.target[rows]]), sweep=sweep)


def test_a_joints_several_sweeps_are_held_out_whole_in_different_folds():
    meas = _two_sweeps_of(_campaign(), _campaign(lock=(0.3, -0.5, 0.4, 0.2, 0.6, -0.2)), 2)
    fold, whole, words = fold_assignment(meas, 3)
    sweeps = [s for s in range(meas.n_sweeps) if meas.sweep_joint(s) == 2]
    assert sorted(whole) == sorted(sweeps)
    labels = [set(fold[meas.rows_of_sweep(s)].tolist()) for s in sweeps]
    assert all(len(label) == 1 for label in labels) and labels[0] != labels[1]
    assert "2 sweep(s) held out whole (joint_a3, joint_a3" in words


def test_pose_configurations_even_out_the_folds():
    meas = _campaign(no_sweep=tuple(range(6)), poses=23, targets=2, base="none")
    fold, _, words = fold_assignment(meas, 4)
    sizes = np.bincount(fold, minlength=4)
    assert sizes.sum() == 46 and np.ptp(sizes) <= 2  # two targets a configuration
    assert (fold[meas.kind == POSE] >= 0).all() and "23 pose configuration(s) dealt at random (seed 0)" in words
    again, _, _ = fold_assignment(meas, 4)
    other, _, _ = fold_assignment(meas, 4, seed=1)
    assert (again == fold).all() and (other != fold).any()  # seeded


def test_k_that_cannot_make_folds_is_refused():
    meas = _campaign(no_sweep=tuple(range(6)), poses=5, base="none")
    with pytest.raises(CrossValidationError, match="2 folds or more"):
        fold_assignment(meas, 1)
    with pytest.raises(CrossValidationError, match="5 configuration"):
        fold_assignment(meas, 6)
    assert fold_assignment(meas, 5)[0].max() == 4
