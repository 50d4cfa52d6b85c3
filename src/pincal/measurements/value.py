"""The measurement rows of one calibration, as a value (spec: ``../shared/spec``, ``docs/measurement-format.md``)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..util.arrays import distinct, rows_by_value
from ..util.parallel import Background
from ..util.units import ANGLE_UNITS, LENGTH_UNITS

__all__ = ["BASE", "POSE", "Coupling", "Measurements", "number_sweeps_by_joint"]

#: Row kinds besides sweeps (a sweep row's kind is its joint's chain index >= 0).
BASE = -1
POSE = -2
BASE_FRAMES = ("device", "plane", "none")


@dataclass(frozen=True)
class Coupling:
    """The controller's reading of ``joint`` is not the model's angle (``# coupling: J += K * I``).

    model angle of ``joint`` [rad] = reading(``joint``) + ``factor`` * reading(``source``);
    every other model angle is its reading. ``joint`` and ``source`` are 0-based
    chain indices; ``factor`` is dimensionless.
    """

    joint: int
    factor: float
    source: int


def number_sweeps_by_joint(kind: np.ndarray) -> np.ndarray:
    """(N,) sweep index by the version 1 rule: one sweep per joint present, numbered in
    chain order (sweep s is the s-th joint that has rows); -1 on base and pose rows."""
    kind = np.asarray(kind)
    if kind.size == 0:
        return np.zeros(0, dtype=np.int64)
    # One table over the kinds (POSE, BASE, joints 0..): a count, then one lookup per row.
    present = np.bincount(kind - POSE)[-POSE:] > 0          # joints 0.. that have rows
    table = np.concatenate(([-1, -1], np.where(present, np.cumsum(present) - 1, -1)))
    return table[kind - POSE]


@dataclass(frozen=True, eq=False)
class Measurements:
    """All points of one calibration, in file order.

    Attributes:
        joint_names: (n,) chain joint names, base to tip.
        kind: (N,) int row kind: joint index 0..n-1 for a sweep row (the joint
            swept), ``BASE`` (-1) for a base-plane point, ``POSE`` (-2) for a pose row.
        q: (N, n) the MODEL's joint angles [rad], after units and couplings;
            NaN on base rows, and in the swept column of points-only sweeps.
            ``readings(q)`` gives what the controller showed.
        points: (N, 3) measured points in the device frame [m].
        source_lines: (N,) 1-based line number of each row in its file (0 if made in memory).
        source: The file the rows came from, or ``"<memory>"``.
        comments: Free-text comment lines of the file, without the leading ``#``
            (and the one space after it); the version line and directives left out.
        target: (N,) int index into ``targets`` of the target measured on each
            row, -1 on base rows (default: 0 on every other row).
        targets: Target names in order of first appearance; ``()`` when the file
            has no target column (then every non-base row has target 0: one unnamed target).
        sweep: (N,) int sweep index 0..S-1 on sweep rows, -1 on base and pose
            rows. Sweeps are numbered by joint, then by first row. Default: the
            version 1 rule, one sweep per joint present (``number_sweeps_by_joint``).
        couplings: The couplings applied to the readings to give ``q``.
        base_frame: ``"device"`` (the device frame is the robot's root frame,
            ``# base: device``), ``"plane"`` (base rows present) or ``"none"``;
            default from the rows.
        units: (length, angle) units the file declared (``("m", "rad")`` by default);
            the arrays are SI whatever they are.
        version: Format version of the file (1 or 2; 1 for values made in memory).
        sigma: (N,) the standard deviation of each coordinate of each row's point [m], as the
            device reported it (spec v2's ``sigma`` column): rows are weighted by ``1/sigma²``;
            ``None`` (no column): every point has the same, unknown noise.
        digest: SHA-256 of the file's bytes as read (hexadecimal), or ``None`` for values
            made in memory or changed since (``subset`` keeps it: the rows came from that file);
            or a ``parallel.Background`` still computing it (the reader hashes a big file
            beside the calibration). Read it as ``sha256``.
    """

    joint_names: tuple[str, ...]
    kind: np.ndarray
    q: np.ndarray
    points: np.ndarray
    source_lines: np.ndarray
    source: str = "<memory>"
    comments: tuple[str, ...] = field(default=())
    target: np.ndarray | None = None
    targets: tuple[str, ...] = field(default=())
    sweep: np.ndarray | None = None
    couplings: tuple[Coupling, ...] = field(default=())
    base_frame: str | None = None
    units: tuple[str, str] = ("m", "rad")
    version: int = 1
    digest: str | Background | None = field(default=None, repr=False)
    sigma: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        kind = np.asarray(self.kind)
        if self.target is None:
            object.__setattr__(self, "target", -(kind == BASE).astype(np.int64))
        given_sweep = self.sweep is not None
        if not given_sweep:  # numbered here: >= 0 exactly on the sweep rows by construction
            object.__setattr__(self, "sweep", number_sweeps_by_joint(kind))
        if self.base_frame is None:
            object.__setattr__(self, "base_frame", "plane" if (kind == BASE).any() else "none")
        if self.base_frame not in BASE_FRAMES:
            raise ValueError(f"base_frame must be one of {BASE_FRAMES}, got {self.base_frame!r}")
        if self.units[0] not in LENGTH_UNITS or self.units[1] not in ANGLE_UNITS:
            raise ValueError(f"units must be (m|mm, rad|deg), got {self.units!r}")
        if given_sweep and np.any((np.asarray(self.sweep) >= 0) != (kind >= 0)):
            raise ValueError("sweep must be >= 0 exactly on the sweep rows (kind >= 0)")
        object.__setattr__(self, "targets", tuple(self.targets))
        object.__setattr__(self, "couplings", tuple(self.couplings))
        if self.sigma is not None:
            sigma = np.asarray(self.sigma, dtype=float)
            if sigma.shape != kind.shape or not (np.isfinite(sigma).all() and (sigma > 0).all()):
                raise ValueError("sigma must be (N,) positive finite values, one per row")
            object.__setattr__(self, "sigma", sigma)
        # A value: its arrays are read-only (a subset or an edit makes new ones).
        names = ("kind", "q", "points", "source_lines", "target", "sweep")
        names += ("sigma",) if self.sigma is not None else ()
        for name in names:
            array = np.asarray(getattr(self, name))
            if array.flags.writeable:
                array = array.view()
                array.flags.writeable = False
            object.__setattr__(self, name, array)

    @property
    def sha256(self) -> str | None:
        """SHA-256 of the file's bytes as read (hexadecimal), or ``None`` (``digest``); waits for
        the reader's hash if it is still being computed."""
        return self.digest.result() if isinstance(self.digest, Background) else self.digest

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_targets(self) -> int:
        """Number of targets: ``max(1, len(targets))``."""
        return max(1, len(self.targets))

    @property
    def n_sweeps(self) -> int:
        """Number of sweeps S (sweep indices are 0..S-1)."""
        return int(self.sweep.max()) + 1 if self.sweep.size else 0

    def __len__(self) -> int:
        return len(self.kind)

    def sweep_rows(self, joint: int) -> np.ndarray:
        """Row indices of every sweep of chain joint ``joint`` (0-based)."""
        return np.flatnonzero(self.kind == joint)

    def rows_of_sweep(self, s: int) -> np.ndarray:
        """Row indices of sweep ``s``, in file order."""
        return self.rows_by_sweep[s] if 0 <= s < self.n_sweeps else np.zeros(0, dtype=np.intp)

    @functools.cached_property
    def rows_by_sweep(self) -> tuple[np.ndarray, ...]:
        """(S,) row indices of each sweep, in file order (read-only), from one pass over ``sweep``
        when each sweep is one run of rows (as files hold them), else from one stable sort."""
        spans = rows_by_value(self.sweep, skip=-1)
        out = [np.zeros(0, dtype=np.intp)] * self.n_sweeps
        for s, rows in spans.items():
            out[s] = np.arange(rows.start, rows.stop) if isinstance(rows, slice) else rows
        for rows in out:
            rows.flags.writeable = False
        return tuple(out)

    def sweep_joint(self, s: int) -> int:
        """Chain index of the joint swept in sweep ``s``."""
        rows = self.rows_of_sweep(s)
        if rows.size == 0:
            raise IndexError(f"no sweep {s} (the value has {self.n_sweeps})")
        return int(self.kind[rows[0]])

    def points_only(self, s: int) -> bool:
        """Whether sweep ``s`` was recorded as points only (its swept joint's readings unknown)."""
        rows = self.rows_of_sweep(s)
        return bool(rows.size) and bool(np.isnan(self.q[rows[0], self.sweep_joint(s)]))

    def base_rows(self) -> np.ndarray:
        """Row indices of the base-plane points."""
        return np.flatnonzero(self.kind == BASE)

    def pose_rows(self) -> np.ndarray:
        """Row indices of the pose (several joints moved) points."""
        return np.flatnonzero(self.kind == POSE)

    def subset(self, rows: np.ndarray) -> Measurements:
        """The rows ``rows`` (indices or boolean mask) as a new value (sweeps renumbered 0..S'-1
        in the same order; targets kept)."""
        sweep = self.sweep[rows]
        kept = np.bincount(sweep[sweep >= 0], minlength=self.n_sweeps) > 0
        new_index = np.append(np.cumsum(kept) - 1, -1)  # the last: for base and pose rows
        renumbered = new_index[np.where(sweep >= 0, sweep, kept.size)]
        return Measurements(
            self.joint_names, self.kind[rows], self.q[rows], self.points[rows],
            self.source_lines[rows], self.source, self.comments, self.target[rows], self.targets,
            renumbered, self.couplings, "device" if self.base_frame == "device" else None,  # by the rows kept
            self.units, self.version, self.digest, None if self.sigma is None else self.sigma[rows],
        )

    def sweep_name(self, kind: int) -> str:
        """The ``sweep`` column text of a row kind."""
        if kind == BASE:
            return "base"
        if kind == POSE:
            return "pose"
        return self.joint_names[kind]

    def readings(self, q_model: np.ndarray) -> np.ndarray:
        """(..., n) what the controller shows for the model angles ``q_model`` (..., n) [rad].

        The inverse of the couplings: reading(J) = model(J) - K * model(I), since the
        source I of a coupling is not itself coupled (reading(I) = model(I)).
        """
        out = np.array(q_model, dtype=float, copy=True)
        q = np.asarray(q_model, dtype=float)
        for c in self.couplings:
            out[..., c.joint] = q[..., c.joint] - c.factor * q[..., c.source]
        return out

    def reading_offsets(self, model_offsets: np.ndarray) -> np.ndarray:
        """(n,) encoder offsets to add to the controller's readings [rad], given (n,) offsets
        to add to the model's angles.

        The couplings make the model angles a linear map of the readings,
        ``model = C @ reading``. A corrected controller must show ``r + e``
        with ``C (r + e) = C r + d``, i.e. ``e = C^-1 d``: offsets transform
        as readings do, ``e = readings(d)``. So a model offset ``d_I`` on the
        source of ``J += K * I`` also asks ``-K d_I`` of J's encoder.
        """
        d = np.asarray(model_offsets, dtype=float)
        if d.shape != (self.n_joints,):
            raise ValueError(f"model_offsets has shape {d.shape}, expected ({self.n_joints},)")
        return self.readings(d)

    def needs_version_2(self) -> bool:
        """Whether only version 2 of the format can hold this value: targets, points-only
        sweeps, a joint with several sweeps or none, couplings, per-point sigma, no base rows (a version 1
        file needs them) (units are the writer's choice: ``write_measurements(..., units=)``)."""
        if self.targets or self.couplings or self.base_frame != "plane" or self.sigma is not None:
            return True
        s = self.sweep[self.sweep >= 0]
        joints = self.kind[self.sweep >= 0]
        one_each = distinct(s).size == distinct(joints).size == self.n_joints
        if not one_each or not (number_sweeps_by_joint(self.kind) == self.sweep).all():
            return True
        return any(self.points_only(k) for k in range(self.n_sweeps))
