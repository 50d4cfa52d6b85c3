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

__all__ = ["CrossValidationError", "configuration_ids", "fold_assignment"]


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


def configuration_ids(meas: Measurements, rows: np.ndarray) -> np.ndarray:
    """(len(rows),) a number per configuration of ``rows`` (equal exactly when their kind, sweep
    and readings are), 0.. in the order of the configurations' sorted bytes."""
    key = np.column_stack([meas.kind[rows], meas.sweep[rows], meas.q[rows]]).astype(float) + 0.0  # -0.0 is 0.0
    key = np.ascontiguousarray(key)
    return np.unique(key.view(np.dtype((np.void, key.dtype.itemsize * key.shape[1]))).ravel(),
                     return_inverse=True)[1].ravel()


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
    held = np.flatnonzero(fold >= 0)
    configurations = int(configuration_ids(meas, held).max()) + 1 if len(held) else 0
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
    """Pose configurations (readings all known) into ``fold`` (in place), in random order, each to
    the fold then holding the fewest rows (counting a configuration as its mean size: one pass,
    no loop over them); returns how many."""
    rows = np.flatnonzero((meas.kind == POSE) & np.isfinite(meas.q).all(axis=1))
    if len(rows) == 0:
        return 0
    config = configuration_ids(meas, rows)
    count = int(config.max()) + 1
    sizes = np.bincount(fold[fold >= 0], minlength=k).astype(float)
    size = len(rows) / count
    # Fold f's level after its m-th new configuration is sizes[f] + m * size; the lowest levels first.
    levels = sizes[:, None] + size * np.arange(count)[None, :]
    chosen = np.argsort(levels, axis=None, kind="stable")[:count] // count
    order = np.random.default_rng(seed).permutation(count)
    of_config = np.empty(count, dtype=int)
    of_config[order] = chosen
    fold[rows] = of_config[config]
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
