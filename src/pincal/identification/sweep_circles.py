"""Each sweep's circles: one per target measured in it, sharing the joint axis; streams thinned.

A sweep is the rows of one sweep label with the same locked readings
(``Measurements.sweep``). Each target measured in it traces its own circle
about the same joint axis; the axis of the sweep is the line along the mean
of their normals through the mean of their centres (the centres lie on the
axis).

Streams. A device streaming while the joint turns repeats points where the
robot stood still or turned around (dwells, overshoots). Consecutive samples
of one standing point are not independent measurements (the device's
slowly varying errors are common to them), so each target's points of a
sweep are grouped in bins of ``STREAM_BIN`` [rad] of angle on their circle
and every bin with several points is replaced by their mean (readings
averaged too): every bin counts once. A sweep measured point by point, with
more than ``STREAM_BIN`` between points, is left as it is. With a per-point
uncertainty, a merged bin keeps the σ of its first row: one measurement's, as
the bin counts once.

A sweep recorded as points only has no sense of rotation of its own; it is
taken from the nominal model by ``orient_points_only``.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np

from ..errors import DegenerateSweepError
from ..geometry.circle import CircleFit, fit_circle, joint_scale
from ..geometry.lines import Line, fit_rigid
from ..geometry.spatial import perpendicular_basis
from ..measurements import Measurements
from ..util.arrays import distinct
from ..util.parallel import map_blocks

__all__ = ["STREAM_BIN", "SweepFit", "fit_sweeps", "orient_points_only", "thin_streams"]

#: Width of the angle bins a streamed sweep is thinned to [rad] (0.05°: at 1 m from the
#: axis, a chord 0.9 mm long whose mean lies 0.1 µm inside the circle).
STREAM_BIN = np.deg2rad(0.05)
#: Fewest points a target's circle needs.
MIN_CIRCLE_POINTS = 3
#: Above this many sweeps of unknown sense, the senses are chosen one at a time.
_EXHAUSTIVE_SIGNS = 12


@dataclass(frozen=True, eq=False)
class SweepFit:
    """The circles of one sweep, one per target measured in it, and the joint axis they share.

    Attributes:
        index: Sweep index in the measurements.
        joint: Chain index of the swept joint.
        rows: (K,) row indices of the sweep, every target.
        lock: (n,) readings of the other joints during the sweep [rad]; 0 for the swept one.
        targets: (C,) target index of each circle.
        circles: (C,) the circles (device frame).
        points_only: The swept joint's readings were not recorded.
    """

    index: int
    joint: int
    rows: np.ndarray
    lock: np.ndarray
    targets: tuple[int, ...]
    circles: tuple[CircleFit, ...]
    points_only: bool

    @property
    def axis(self) -> Line:
        """The joint axis at ``lock`` (device frame): mean normal through the mean centre."""
        normal = np.sum([c.normal for c in self.circles], axis=0)
        return Line.through(np.mean([c.center for c in self.circles], axis=0), normal)

    @property
    def n_points(self) -> int:
        return int(sum(len(c.residuals) for c in self.circles))

    def flipped(self) -> SweepFit:
        """The same sweep with the other sense of rotation."""
        return dataclasses.replace(self, circles=tuple(c.flipped() for c in self.circles))


def fit_sweeps(meas: Measurements, method: str) -> tuple[SweepFit, ...]:
    """Fit every sweep of ``meas``, one circle per target; points-only sweeps left unoriented.

    Raises:
        DegenerateSweepError: a sweep with no target measured at 3 points or more.
    """
    out = []
    for s in range(meas.n_sweeps):
        rows = meas.rows_of_sweep(s)
        j = int(meas.kind[rows[0]])
        lock = np.nan_to_num(meas.q[rows[0]].copy())
        lock[j] = 0.0
        points_only = bool(np.isnan(meas.q[rows[0], j]))
        targets, circles = [], []
        for t in distinct(meas.target[rows]):
            mine = rows[meas.target[rows] == t]
            if len(mine) < MIN_CIRCLE_POINTS:
                continue
            points = np.ascontiguousarray(meas.points[mine])
            q = None if points_only else np.ascontiguousarray(meas.q[mine, j])
            circle = fit_circle(points, q, method)
            if q is not None:
                circle = dataclasses.replace(circle, scale_check=joint_scale(points, q, circle))
            targets.append(int(t))
            circles.append(circle)
        if not circles:
            raise DegenerateSweepError(meas.joint_names[j], len(rows), 0.0,
                                       f"no target measured at {MIN_CIRCLE_POINTS} points or more")
        # Several targets of a points-only sweep: one sense for all (the first circle's).
        if points_only:
            circles = [c if c.normal @ circles[0].normal >= 0 else c.flipped() for c in circles]
        out.append(SweepFit(s, j, rows, lock, tuple(targets), tuple(circles), points_only))
    return tuple(out)


def orient_points_only(sweeps: tuple[SweepFit, ...], nominal: list[Line]) -> tuple[SweepFit, ...]:
    """Each points-only sweep turned to the sense of rotation the nominal model gives it.

    The device frame is unknown, so the senses are chosen together: the rigid
    motion device ← root that best maps the nominal axes of all sweeps (at
    their locks) onto the measured ones (``lines.fit_rigid``), over the
    senses of the points-only sweeps, fits best for the right ones: a wrong
    sense leaves an axis pointing backwards, or asks for a rotation that
    puts the nominal axes' positions away from the measured ones (directions
    alone can be symmetric: the KR5's at zero readings, under a half turn
    about axis 1). The fit weighs directions and positions, the latter in
    units of the axes' spread.

    Args:
        sweeps: The sweeps, senses known for those with readings.
        nominal: (S,) the nominal axis of each sweep's joint at its lock (root frame).
    """
    unknown = [k for k, s in enumerate(sweeps) if s.points_only]
    if not unknown:
        return sweeps
    measured = [s.axis for s in sweeps]
    centres = np.array([line.point for line in measured])
    scale = max(float(np.sqrt(np.mean(np.sum((centres - centres.mean(axis=0)) ** 2, axis=1)))), 1e-3)

    def misfit(signs) -> float:
        lines = list(measured)
        for k, sign in zip(unknown, signs):
            if sign < 0:
                lines[k] = lines[k].reversed()
        _, _, directions, positions = fit_rigid(nominal, lines)
        return directions + positions / scale**2

    if len(unknown) <= _EXHAUSTIVE_SIGNS:
        best = min(itertools.product((1.0, -1.0), repeat=len(unknown)), key=misfit)
    else:  # one at a time, each against the others as they stand
        best = [1.0] * len(unknown)
        for k in range(len(unknown)):
            best[k] = min((1.0, -1.0), key=lambda sign: misfit([*best[:k], sign, *best[k + 1:]]))
    out = list(sweeps)
    for k, sign in zip(unknown, best):
        if sign < 0:
            out[k] = sweeps[k].flipped()
    return tuple(out)


def thin_streams(meas: Measurements, bin_width: float = STREAM_BIN) -> tuple[Measurements, dict[int, tuple[int, int]]]:
    """``meas`` with each sweep's repeated points (dwells, overshoots) averaged per angle bin.

    The angle is the swept joint's model angle where the sweep has readings
    (the angle on the circle up to a constant), else the angle about the
    axis of a quick fit (``_angle_bins``). One pass over the rows a sweep.

    Returns:
        (the thinned rows, {sweep index: (rows before, rows after)} for each
        sweep that was thinned). Base and pose rows are kept as they are; a
        thinned bin keeps the file line of its first row.
    """
    drop = np.zeros(len(meas), dtype=bool)
    firsts, point_means, q_means = [], [], []  # each merged bin: its first row and its means
    report: dict[int, tuple[int, int]] = {}
    sweeps = map_blocks(lambda s: _thin_sweep(meas, s, bin_width, drop), meas.n_sweeps)  # on every core
    for s, (merged, f, p, q) in enumerate(sweeps):
        firsts += f
        point_means += p
        q_means += q
        if merged:
            rows = len(meas.rows_of_sweep(s))
            report[s] = (rows, rows - merged)
    if not report:
        return meas, report
    kept = np.flatnonzero(~drop)
    thinned = meas.subset(kept)
    at = np.searchsorted(kept, np.concatenate(firsts))  # where each bin's first row is among the kept
    points, q = np.array(thinned.points), np.array(thinned.q)
    points[at], q[at] = np.concatenate(point_means), np.concatenate(q_means)
    return dataclasses.replace(thinned, points=points, q=q), report


def _thin_sweep(meas: Measurements, s: int, bin_width: float, drop: np.ndarray
                ) -> tuple[int, list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """Sweep ``s`` thinned: (rows merged away, and of each merged bin its first row and means);
    the rows merged away are set in ``drop`` (N,) (the sweeps' rows are disjoint: each thread
    writes its own)."""
    rows = meas.rows_of_sweep(s)
    merged, firsts, point_means, q_means = 0, [], [], []
    j = int(meas.kind[rows[0]]) if len(rows) else 0
    for mine in _per_target(meas, rows):
        if len(mine) < 2 * MIN_CIRCLE_POINTS:
            continue
        # One run of rows (as devices write them): slices, no index copies.
        at = slice(mine[0], mine[-1] + 1) if mine[-1] - mine[0] + 1 == len(mine) else mine
        points, q = meas.points[at], meas.q[at]
        angle = q[:, j]
        if np.isnan(angle[0]):  # points only
            bins = _angle_bins(points, bin_width)
        else:
            bins = np.floor((angle - angle.min()) / bin_width).astype(np.int64)
        step = bins[1:] != bins[:-1]
        if 1 + np.count_nonzero(step) != np.count_nonzero(np.bincount(bins)):  # a bin visited twice
            # Its points together, in file order within it.
            order = np.argsort(bins, kind="stable")
            mine, bins, points, q = mine[order], bins[order], points[order], q[order]
            step = bins[1:] != bins[:-1]
        starts = np.flatnonzero(np.concatenate(([True], step)))
        if len(starts) == len(mine):
            continue  # one point a bin: nothing to thin
        counts = np.diff(np.append(starts, len(mine)))
        several = counts > 1
        firsts.append(mine[starts[several]])
        point_means.append(np.add.reduceat(points, starts)[several] / counts[several, None])
        q_means.append(np.add.reduceat(q, starts)[several] / counts[several, None])
        drop[mine] = True  # the sweeps' rows are disjoint: each thread writes its own
        drop[mine[starts]] = False
        merged += len(mine) - len(starts)
    return merged, firsts, point_means, q_means


def _per_target(meas: Measurements, rows: np.ndarray) -> list[np.ndarray]:
    """The rows of one sweep, split by target (one list entry without a target column)."""
    if not meas.targets:
        return [rows]
    target = meas.target[rows]
    return [rows[target == t] for t in distinct(target)]


def _angle_bins(points: np.ndarray, width: float) -> np.ndarray:
    """(N,) bin index of each point's angle about the axis of a quick plane-and-circle fit.

    The bins only need the angles to well within a bin, so the fit is the
    algebraic one from moments: the plane's normal from the 3 x 3 scatter,
    the centre from the 3 x 3 normal equations of the in-plane circle (Kasa),
    a few passes over the points whatever their number.
    """
    centroid = points.mean(axis=0)
    d = points - centroid
    normal = np.linalg.eigh(d.T @ d)[1][:, 0]
    u, v = perpendicular_basis(normal)
    x, y = d @ u, d @ v
    design = np.column_stack([x, y, np.ones_like(x)])
    coef = np.linalg.solve(design.T @ design, design.T @ -(x * x + y * y))
    angle = np.arctan2(y + coef[1] / 2, x + coef[0] / 2)
    return np.floor((angle + np.pi) / width).astype(np.int64)