"""The measurement rows of one calibration, as a value (spec: ``../shared/spec``, ``docs/measurement-format.md``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["BASE", "POSE", "Measurements"]

#: Row kinds besides sweeps (a sweep row's kind is its joint's chain index >= 0).
BASE = -1
POSE = -2


@dataclass(frozen=True, eq=False)
class Measurements:
    """All points of one calibration, in file order.

    Attributes:
        joint_names: (n,) chain joint names, base to tip.
        kind: (N,) int row kind: joint index 0..n-1 for a sweep row,
            ``BASE`` (-1) for a base-plane point, ``POSE`` (-2) for a pose row.
        q: (N, n) joint readings [rad]; NaN on base rows.
        points: (N, 3) measured points in the device frame [m].
        source_lines: (N,) 1-based line number of each row in its file (0 if made in memory).
        source: The file the rows came from, or ``"<memory>"``.
        comments: Comment lines of the file, without the leading ``#`` (and the one
            space after it), the version line left out.
    """

    joint_names: tuple[str, ...]
    kind: np.ndarray
    q: np.ndarray
    points: np.ndarray
    source_lines: np.ndarray
    source: str = "<memory>"
    comments: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        # A value: its arrays are read-only (a subset or an edit makes new ones).
        for name in ("kind", "q", "points", "source_lines"):
            array = np.asarray(getattr(self, name))
            if array.flags.writeable:
                array = array.view()
                array.flags.writeable = False
            object.__setattr__(self, name, array)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def __len__(self) -> int:
        return len(self.kind)

    def sweep_rows(self, joint: int) -> np.ndarray:
        """Row indices of the sweep of chain joint ``joint`` (0-based)."""
        return np.flatnonzero(self.kind == joint)

    def base_rows(self) -> np.ndarray:
        """Row indices of the base-plane points."""
        return np.flatnonzero(self.kind == BASE)

    def pose_rows(self) -> np.ndarray:
        """Row indices of the pose (several joints moved) points."""
        return np.flatnonzero(self.kind == POSE)

    def subset(self, rows: np.ndarray) -> "Measurements":
        """The rows ``rows`` (indices or boolean mask) as a new value."""
        return Measurements(
            self.joint_names, self.kind[rows], self.q[rows], self.points[rows],
            self.source_lines[rows], self.source, self.comments,
        )

    def sweep_name(self, kind: int) -> str:
        """The ``sweep`` column text of a row kind."""
        if kind == BASE:
            return "base"
        if kind == POSE:
            return "pose"
        return self.joint_names[kind]

