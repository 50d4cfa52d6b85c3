"""The folds of a cross-validation, by configuration (``cross_validation`` says why so).

A configuration is the rows of identical readings in one sweep, or among the poses: every target
measured there. Pose configurations are dealt at random, each to the fold holding the fewest
rows; a sweep whose joint has another sweep is held out whole (a joint's sweeps dealt to
different folds); a joint's only sweep is cut into K arcs of consecutive readings. Points-only
sweeps and base rows are in no fold: every fold trains on them.
"""

from __future__ import annotations

import numpy as np

from ..errors import PincalError
from ..measurements import POSE, Measurements

__all__ = ["CrossValidationError", "fold_assignment"]


class CrossValidationError(PincalError):
    """The folds of a cross-validation cannot be made or calibrated.

    Attributes:
        k: The number of folds asked for.
        fold: The fold (1-based) at fault, or ``None``.
        reason: What is wrong, in words.
    """

    def __init__(self, k: int, fold: int | None, reason: str):
        self.k, self.fold, self.reason = k, fold, reason
        where = f"cross-validation with {k} folds" + (f", fold {fold}" if fold is not None else "")
        super().__init__(f"{where}: {reason}")


def fold_assignment(meas: Measurements, k: int, seed: int = 0) -> tuple[np.ndarray, tuple[int, ...], str]:
    """Deal the rows of ``meas`` into ``k`` folds.

    Returns:
        (fold (N,): each row's fold 0..k-1, -1 for the rows every fold trains on; the sweeps held
        out whole (their indices); how the rows were dealt, in words).

    Raises:
        CrossValidationError: ``k`` < 2, or fewer configurations to hold out than ``k``.
    """
    if k < 2:
        raise CrossValidationError(k, None, "it takes 2 folds or more")
    fold = np.full(len(meas), -1)
    readings = np.isfinite(meas.q).all(axis=1)
    whole, arcs = _deal_sweeps(meas, k, readings, fold)
    poses = _deal_poses(meas, k, seed, fold)
    held = fold >= 0
    configurations = len(np.unique(np.column_stack([meas.kind[held], meas.sweep[held], meas.q[held]]), axis=0))
    if configurations < k or (np.bincount(fold[held], minlength=k) == 0).any():
        raise CrossValidationError(k, None, f"the file has {configurations} configuration(s) with every reading "
                                   f"known to hold out: at most that many folds")
    return fold, tuple(whole), _words(meas, k, whole, arcs, poses, readings, seed)


def _deal_sweeps(meas: Measurements, k: int, readings: np.ndarray, fold: np.ndarray) -> tuple[list[int], list[int]]:
    """Sweeps with readings into ``fold`` (in place): whole, or in arcs; returns both lists of sweeps."""
    joints = np.array([meas.sweep_joint(s) for s in range(meas.n_sweeps)], dtype=int)
    known = np.array([bool(readings[meas.rows_of_sweep(s)].all()) for s in range(meas.n_sweeps)], dtype=bool)
    whole, arcs = [], []
    for s in np.flatnonzero(known):
        j, rows = int(joints[s]), meas.rows_of_sweep(s)
        if (joints == j).sum() >= 2:  # another sweep of the joint stands in for it
            rank = int(np.sum(known[:s] & (joints[:s] == j)))
            fold[rows] = (j + rank) % k
            whole.append(int(s))
            continue
        # Configurations in reading order, cut into k arcs of consecutive ones.
        values, config = np.unique(meas.q[rows][:, j], return_inverse=True)
        for c, chunk in enumerate(np.array_split(np.arange(len(values)), k)):
            fold[rows[np.isin(config, chunk)]] = (c + s) % k
        arcs.append(int(s))
    return whole, arcs


def _deal_poses(meas: Measurements, k: int, seed: int, fold: np.ndarray) -> int:
    """Pose configurations (readings all known) into ``fold`` (in place), each to the fold with the
    fewest rows; returns how many."""
    rows = np.flatnonzero((meas.kind == POSE) & np.isfinite(meas.q).all(axis=1))
    if len(rows) == 0:
        return 0
    _, config = np.unique(meas.q[rows], axis=0, return_inverse=True)
    config = config.ravel()
    count = int(config.max()) + 1
    sizes = np.bincount(fold[fold >= 0], minlength=k)
    members = np.argsort(config, kind="stable")
    starts = np.searchsorted(config[members], np.arange(count + 1))
    for c in np.random.default_rng(seed).permutation(count):
        mine = rows[members[starts[c]:starts[c + 1]]]
        target = int(np.argmin(sizes))
        fold[mine] = target
        sizes[target] += len(mine)
    return count


def _words(meas: Measurements, k: int, whole: list[int], arcs: list[int], poses: int, readings: np.ndarray,
           seed: int) -> str:
    """How the rows were dealt, in words."""
    names = meas.joint_names
    parts = []
    if whole:
        parts.append(f"{len(whole)} sweep(s) held out whole ({', '.join(names[meas.sweep_joint(s)] for s in whole)}: "
                     "another sweep of the joint stays in training)")
    if arcs:
        parts.append(f"{len(arcs)} sweep(s) cut into {k} arcs of consecutive readings (a joint's only sweep: held out "
                     "whole, it would leave the joint without one)")
    if poses:
        parts.append(f"{poses} pose configuration(s) dealt at random (seed {seed})")
    always = []
    base = len(meas.base_rows())
    if base:
        always.append(f"{base} base row(s)")
    points_only = int(((meas.kind >= 0) & ~readings).sum())
    if points_only:
        always.append(f"{points_only} points-only sweep row(s)")
    text = f"{k} folds by configuration (every target of a configuration in one fold): " + "; ".join(parts)
    if always:
        text += "; " + " and ".join(always) + " in every fold's training (no model predicts them)"
    return text
