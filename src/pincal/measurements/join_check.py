"""The joined file proved against the nominal robot before it is written: units and pairing.

The nominal model's point ``F(q) p_t`` (the last joint frame at the rows'
readings, a point ``p_t`` per target on it) is registered onto the measured
points: the rigid motion (a proper rotation, or a reflection) and the points
``p_t`` minimising the squared distances, alternately the rigid fit given
the points and the points given the fit (``register``). The rows used are
those with every reading (not the base rows, not a points-only sweep's).

A nominal model is off its robot by the manufacturing errors, millimetres:
the perturbed KR5 of the tests (1 mm, 0.1° a joint) registers to 0.95 mm
RMS. Beyond ``NOMINAL_RMS`` (10 mm RMS, ten times that) the file is not
what it says, and the cause is looked for, in order:

1. angles in the wrong unit: read in the other unit, the readings register
   more than ten times better and within ``NOMINAL_RMS``;
2. (joined by order) a point missing or extra: from the robust registration
   (least trimmed squares: refitted on its best half of the rows, from each
   pairing shifted by -1, 0, +1), the rows that register in order and those
   that register one point off split at row N: a point missing (that row has
   none) and, with as many points as rows, an extra one where the pairing
   comes back; re-paired so, the points register within ``NOMINAL_RMS``;
3. a mirrored device frame (y and z swapped, an axis flipped): the best
   rigid fit is a reflection (determinant −1) and registers within it.

Each is refused (exit 2): the file, the line, the cause and the fix, in one
line. A residual that stays large with no known cause is reported by the
caller as a warning with the RMS (the model may be far off the robot).

``prove`` registers and looks for the causes that need no pairing by order
(1 and 3), a ``Proof``: the file join's ``check_registration`` and the bag
join (``bag_join``, paired by stamp) each word its refusals from it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import MeasurementFileError, MeasurementUnitsError, PincalWarning
from ..util.units import ANGLE_UNITS, LENGTH_UNITS
from .device_files import JointLog, PointExport

if TYPE_CHECKING:
    from ..geometry.kinematics import SerialChain

__all__ = ["MIN_ROWS", "NOMINAL_RMS", "Fit", "PairingFault", "Proof", "check_pairing", "check_registration",
           "find_pairing_fault", "prove", "register"]

_UNIT_WORDS = {"rad": "radians", "deg": "degrees"}

#: A nominal model registered to its own robot's points is off by less than this RMS [m].
NOMINAL_RMS = 0.01
#: Registrations need this many rows with every reading; fewer and nothing is checked.
MIN_ROWS = 12
_ALTERNATIONS = 200
_TRIM_ROUNDS = 15


@dataclass(frozen=True, eq=False)
class Fit:
    """The nominal model registered to measured points.

    Attributes:
        rotation: (3, 3) root frame to device frame: a rotation, or a reflection (det −1).
        shift: (3,) the root frame's origin in the device frame [m].
        points: (T, 3) each target's point in the last joint frame [m].
        residuals: (N,) distance of each row's measured point from the model's [m].
    """

    rotation: np.ndarray
    shift: np.ndarray
    points: np.ndarray
    residuals: np.ndarray

    @property
    def rms(self) -> float:
        """RMS of the residuals [m]."""
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def mirrored(self) -> bool:
        return bool(np.linalg.det(self.rotation) < 0)

    def distances(self, frames: np.ndarray, target: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """(N,) distances [m] of ``measured`` (N, 3) from the model at last joint ``frames`` (N, 4, 4)."""
        model = np.einsum("nij,nj->ni", frames[:, :3, :3], self.points[target]) + frames[:, :3, 3]
        return np.linalg.norm(model @ self.rotation.T + self.shift - measured, axis=1)


def _rigid(source: np.ndarray, target: np.ndarray, mirrored: bool) -> tuple[np.ndarray, np.ndarray]:
    """(R, c) minimising Σ |R s + c - t|², R a rotation or (``mirrored``) a reflection."""
    s_mean, t_mean = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((target - t_mean).T @ (source - s_mean))
    sign = np.sign(np.linalg.det(u @ vt)) or 1.0
    r = u @ np.diag([1.0, 1.0, -sign if mirrored else sign]) @ vt
    return r, t_mean - r @ s_mean


def register(frames: np.ndarray, target: np.ndarray, n_targets: int, measured: np.ndarray,
             mirrored: bool = False) -> Fit:
    """The model's last joint ``frames`` (N, 4, 4, root frame) registered to ``measured`` (N, 3) [m]:
    targets ``target`` (N,) in 0..n_targets-1 (module docstring)."""
    rot, shift = frames[:, :3, :3], frames[:, :3, 3]
    p = np.zeros((n_targets, 3))
    counts = np.maximum(np.bincount(target, minlength=n_targets), 1)[:, None]
    for _ in range(_ALTERNATIONS):
        r, c = _rigid(np.einsum("nij,nj->ni", rot, p[target]) + shift, measured, mirrored)
        local = np.einsum("nji,nj->ni", rot, (measured - c) @ r - shift)  # Aᵀ (Rᵀ (m - c) - b)
        new = np.stack([np.bincount(target, weights=local[:, c], minlength=n_targets) for c in range(3)], 1) / counts
        done = np.abs(new - p).max() < 1e-12
        p = new
        if done:
            break
    fit = Fit(r, c, p, np.zeros(len(measured)))
    return Fit(r, c, p, fit.distances(frames, target, measured))


def _trimmed(frames: np.ndarray, target: np.ndarray, n_targets: int, measured: np.ndarray) -> Fit:
    """``register`` refitted on the best half of the rows until that half stays (least trimmed squares)."""
    keep = np.ones(len(measured), dtype=bool)
    for _ in range(_TRIM_ROUNDS):
        fit = register(frames[keep], target[keep], n_targets, measured[keep])
        distances = fit.distances(frames, target, measured)
        best = distances <= np.median(distances)
        if (best == keep).all():
            break
        keep = best
    return Fit(fit.rotation, fit.shift, fit.points, distances)


@dataclass(frozen=True)
class PairingFault:
    """A point missing or extra in a pairing by order.

    Attributes:
        missing_rows: (first, last) 0-based rows one of which has no point (the same row twice when
            the residuals tell it; a run of rows without readings cannot tell which), or None.
        extra_points: (first, last) 0-based points of the export one of which has no row, or None.
        fit: The registration of the rows re-paired so.
    """

    missing_rows: tuple[int, int] | None
    extra_points: tuple[int, int] | None
    fit: Fit


def _run(cost: np.ndarray, k: int) -> tuple[int, int]:
    """(first, last) of the run of equal ``cost`` (1-D) values around index ``k``."""
    lo, hi = k, k
    while lo > 0 and cost[lo - 1] == cost[k]:
        lo -= 1
    while hi + 1 < len(cost) and cost[hi + 1] == cost[k]:
        hi += 1
    return lo, hi


def _split(first: np.ndarray, second: np.ndarray) -> tuple[int | None, int | None]:
    """(i, j), i < j, minimising ``first[i] + second[j]`` (the first such), or (None, None) for n < 2."""
    if len(first) < 2:
        return None, None
    best = np.minimum.accumulate(first)[:-1]  # best[j - 1] = min first[:j]
    j = 1 + int(np.argmin(best + second[1:]))
    return int(np.argmin(first[:j])), j


def _pairings(n: int, m: int, bad: dict[int, np.ndarray]) -> list[tuple]:
    """The best (missing rows (first, last) or None, extra points (first, last) or None, point index of
    each row or -1) hypotheses for n rows and m points, from per-row "does not register" flags of the
    pairings row k ↔ point k + s (``bad[s]``)."""
    cum = {s: np.concatenate([[0], np.cumsum(b)]) for s, b in bad.items()}

    def count(s: int, start, stop):  # bad rows of pairing s in [start, stop)
        return cum[s][np.clip(stop, 0, n)] - cum[s][np.clip(start, 0, n)]

    rows, out = np.arange(n), []
    if m == n - 1:  # row N has no point: rows after it pair one point back
        cost = count(0, 0, rows) + count(-1, rows + 1, n)
        k = int(np.argmin(cost))
        index = np.where(rows < k, rows, rows - 1)
        index[k] = -1
        out.append((_run(cost, k), None, index))
    elif m == n + 1:  # point E has no row: rows from E on pair one point on
        cost = count(0, 0, rows) + count(1, rows, n)
        e = int(np.argmin(cost))
        out.append((None, _run(cost, e), np.where(rows < e, rows, rows + 1)))
    elif m == n:  # a point missing at row N and an extra one at point E, either way round
        c0, cm, cp = cum[0], cum[-1], cum[1]
        # N < E: rows (N, E] pair one point back; E < N: rows [E, N) one point on. Either cost is
        # first(i) + second(j) + const with i < j (prefix sums), minimised in O(n).
        for missing_first, first, second in ((True, c0[:n] - cm[1:], cm[1:] - c0[1:]),
                                             (False, c0[:n] - cp[:n], cp[:n] - c0[1:])):
            i, j = _split(first, second)
            if i is None:
                continue
            k, e = (i, j) if missing_first else (j, i)
            index = np.where((rows > k) & (rows <= e), rows - 1, np.where((rows >= e) & (rows < k), rows + 1, rows))
            index[k] = -1
            runs = _run(first[:j], i), _run(np.where(rows > i, second, np.inf), j)
            out.append((runs[0], runs[1], index) if missing_first else (runs[1], runs[0], index))
    return out


def find_pairing_fault(frames: np.ndarray, usable: np.ndarray, target: np.ndarray, n_targets: int,
                       points: np.ndarray) -> PairingFault | None:
    """The one missing and/or one extra point that explains a pairing by order, or None.

    Args:
        frames: (n, 4, 4) the model's last joint frame at each row's readings (root frame).
        usable: (n,) the rows with every reading (the others' frames are not used).
        target: (n,) target index of each row.
        n_targets: T.
        points: (m, 3) the export's points, in its order [m] (m = n - 1, n or n + 1).
    """
    n, m = len(frames), len(points)
    rows = np.flatnonzero(usable)

    def paired(s: int) -> np.ndarray:  # the point of each usable row in the pairing row k <-> point k + s
        return points[np.clip(rows + s, 0, m - 1)]

    best = None
    for s in (0, 1, -1):  # the pairing most rows follow registers them: robustly, from each
        fit = _trimmed(frames[rows], target[rows], n_targets, paired(s))
        if best is None or np.median(fit.residuals) < np.median(best.residuals):
            best = fit
    bad = {}
    for s in (0, 1, -1):
        bad[s] = np.zeros(n, dtype=bool)
        bad[s][rows] = best.distances(frames[rows], target[rows], paired(s)) > NOMINAL_RMS
    for missing, extra, index in _pairings(n, m, bad):
        used = usable & (index >= 0)
        fit = register(frames[used], target[used], n_targets, points[index[used]])
        if fit.rms <= NOMINAL_RMS:
            return PairingFault(missing, extra, fit)
    return None


def _targets(log: JointLog) -> tuple[np.ndarray, int]:
    """(N,) target index of each row (0 without a target column) and the number of targets."""
    if log.targets is None:
        return np.zeros(len(log), dtype=int), 1
    names = sorted({t for t in log.targets if t})
    return np.array([names.index(t) if t else 0 for t in log.targets], dtype=int), max(len(names), 1)


def _usable(log: JointLog) -> np.ndarray:
    """(N,) rows with every reading: not base rows, not a points-only sweep's."""
    return np.array([s != "base" for s in log.sweeps]) & ~np.isnan(log.angles).any(axis=1)


def _frames(chain: SerialChain, q: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """(N, 4, 4) the last joint frame at the usable rows' model angles ``q`` [rad] (identity elsewhere)."""
    out = np.tile(np.eye(4), (len(q), 1, 1))
    out[usable] = chain.joint_frames(q[usable])[:, -1]
    return out


def _rows(log: JointLog, run: tuple[int, int], path: str | None = None) -> str:
    """"row 5", or "one of rows 1-6 (rows without readings...)", with its lines in ``path`` if given."""
    lo, hi = run
    lines = f"line {int(log.lines[lo])}" + (f"-{int(log.lines[hi])}" if hi > lo else "")
    where = f" ({lines} of {path})" if path else ""
    if lo == hi:
        return f"row {lo + 1}{where}"
    return f"one of rows {lo + 1}-{hi + 1}{where} (rows without every reading: which one the points cannot tell)"


def _points(points: PointExport, run: tuple[int, int], path: str | None = None) -> str:
    """"point 5 ('P5')", or one of a run of points, with its lines in ``path`` if given."""
    lo, hi = run
    lines = f"line {int(points.lines[lo])}" + (f"-{int(points.lines[hi])}" if hi > lo else "")
    where = f", {lines} of {path}" if path else ""
    if lo == hi:
        return f"point {lo + 1} ({points.names[lo]!r}{where})"
    return f"one of points {lo + 1}-{hi + 1} ({points.names[lo]!r}-{points.names[hi]!r}{where})"


def check_pairing(log: JointLog, points: PointExport, q: np.ndarray, scale: float, chain: SerialChain) -> None:
    """Refuse a pairing by order of ``log`` and ``points`` that one missing and/or one extra point explains
    (module docstring); ``q`` (N, n) the rows' model angles [rad], ``scale`` the points' unit [m]."""
    usable = _usable(log)
    if usable.sum() < MIN_ROWS:
        return
    target, n_targets = _targets(log)
    plain = min(len(log), len(points))
    first = register(_frames(chain, q, usable)[usable[:plain]], target[:plain][usable[:plain]], n_targets,
                     points.coordinates[:plain][usable[:plain]] * scale) if len(points) == len(log) else None
    if first is not None and first.rms <= NOMINAL_RMS:
        return
    fault = find_pairing_fault(_frames(chain, q, usable), usable, target, n_targets, points.coordinates * scale)
    if fault is None:
        return
    again = f"re-paired without them the nominal robot registers to {fault.fit.rms * 1e3:.3g} mm RMS"
    missing, extra = fault.missing_rows, fault.extra_points
    if missing is not None and (extra is None or missing[0] < extra[0]):
        also = f", and {_points(points, extra, points.source.path)} has no row: the pairing comes back there" \
            if extra else ""
        raise MeasurementFileError(
            log.source.path, int(log.lines[missing[0]]),
            f"{_rows(log, missing)} has no point: joined by order, the points pair one row off from there{also} "
            f"({again}); measure its point again or remove the row" + (", and remove the extra point" if also else ""))
    also = f", and {_rows(log, missing, log.source.path)} has no point" if missing else ""
    raise MeasurementFileError(
        points.source.path, int(points.lines[extra[0]]),
        f"{_points(points, extra)} has no row: joined by order, the points pair one row off from there{also} "
        f"({again}); remove it from the export" + (" and measure that row's point again" if also else ""))


@dataclass(frozen=True, eq=False)
class Proof:
    """The nominal robot registered to the joined rows, and the cause found when it is off.

    Attributes:
        fit: The registration of the readings in their declared unit.
        other_unit: Read in the other angle unit, the registration when it is within ``NOMINAL_RMS``
            and ten times better than ``fit`` (the readings are in that unit), else None.
        mirrored: The best reflection when it registers within ``NOMINAL_RMS`` (the device frame is
            mirrored), else None; looked for only when ``fit`` is off and ``other_unit`` None.
    """

    fit: Fit
    other_unit: Fit | None = None
    mirrored: Fit | None = None

    @property
    def rms(self) -> float:
        """RMS [m] of the registration in the declared unit."""
        return self.fit.rms

    @property
    def proved(self) -> bool:
        """The nominal robot registers within ``NOMINAL_RMS``."""
        return self.fit.rms <= NOMINAL_RMS

    def off(self) -> str:
        """How far off the registration is, in words."""
        return (f"the nominal robot registered to the joined points is off by {self.fit.rms * 1e3:.4g} mm RMS (a "
                f"model is off its robot by millimetres; beyond {NOMINAL_RMS * 1e3:g} mm the join is wrong)")

    def in_other_unit(self, unit: str) -> str:
        """The ``other_unit`` cause in words, ``unit`` the other unit (``rad`` or ``deg``)."""
        return f"read as {_UNIT_WORDS[unit]} the joint readings register to {self.other_unit.rms * 1e3:.3g} mm"

    def reflection(self) -> str:
        """The ``mirrored`` cause in words."""
        return (f"the best rigid fit is a reflection (determinant -1, {self.mirrored.rms * 1e3:.3g} mm RMS): the "
                "device frame is mirrored (left-handed: two axes swapped or one flipped)")

    def warn(self, where: str, causes: str, advice: str, stacklevel: int = 2) -> None:
        """A ``PincalWarning``: ``where`` is off, none of ``causes`` fits, written as joined; ``advice``
        (``stacklevel`` as ``warnings.warn`` counts it from the caller)."""
        warnings.warn(PincalWarning(f"{where}: {self.off()}, and no known cause fits ({causes}): written as joined; "
                                    f"{advice}"), stacklevel=stacklevel + 1)


def prove(chain: SerialChain, q: np.ndarray, q_other: np.ndarray, usable: np.ndarray, target: np.ndarray,
          n_targets: int, measured: np.ndarray) -> Proof:
    """The nominal robot ``chain`` registered to the ``usable`` rows, and the cause when beyond ``NOMINAL_RMS``.

    Args:
        chain: The nominal model (root frame).
        q: (N, n) the rows' model angles read in the declared unit [rad].
        q_other: (N, n) the same readings read in the other angle unit [rad].
        usable: (N,) the rows with every reading.
        target: (N,) target index of each row, 0..n_targets-1.
        n_targets: T.
        measured: (N, 3) each row's measured point [m].
    """
    frames = _frames(chain, q, usable)[usable]
    target, measured = target[usable], measured[usable]
    fit = register(frames, target, n_targets, measured)
    if fit.rms <= NOMINAL_RMS:
        return Proof(fit)
    in_other = register(_frames(chain, q_other, usable)[usable], target, n_targets, measured)
    if in_other.rms <= NOMINAL_RMS and in_other.rms * 10 <= fit.rms:
        return Proof(fit, other_unit=in_other)
    mirrored = register(frames, target, n_targets, measured, mirrored=True)
    return Proof(fit, mirrored=mirrored if mirrored.rms <= NOMINAL_RMS else None)


def check_registration(log: JointLog, points: PointExport, order: np.ndarray, model: np.ndarray,
                        units: tuple[str, str], chain: SerialChain) -> float | None:
    """Refuse a join the nominal robot ``chain`` does not register to, naming the cause (module docstring);
    ``order`` the point of each row, ``model`` (N, n) the model angles in the file's unit, ``units``
    (length, angle) as declared. No cause found: a ``PincalWarning`` with the RMS. Returns the RMS [m] of
    the registration, or None if too few rows have every reading (``MIN_ROWS``) to check."""
    usable = _usable(log)
    if usable.sum() < MIN_ROWS:
        return None
    target, n_targets = _targets(log)
    other = "deg" if units[1] == "rad" else "rad"
    proof = prove(chain, model * ANGLE_UNITS[units[1]], model * ANGLE_UNITS[other], usable, target, n_targets,
                  points.coordinates[order] * LENGTH_UNITS[units[0]])
    if proof.proved:
        return proof.rms
    if proof.other_unit is not None:
        first = int(np.flatnonzero(usable)[0])
        raise MeasurementUnitsError(
            log.source.path, int(log.lines[first]),
            f"{proof.off()}; {proof.in_other_unit(other)}: they are {_UNIT_WORDS[other]}: pass --angle-unit {other}")
    # A reflection and a pairing fault exclude each other (each leaves the other's fit far off): the one
    # registration first, the search after.
    if proof.mirrored is None and log.names is None and len(log) == len(points):
        check_pairing(log, points, model * ANGLE_UNITS[units[1]], LENGTH_UNITS[units[0]], chain)
    if proof.mirrored is not None:
        raise MeasurementFileError(
            points.source.path, int(points.lines[0]),
            f"{proof.off()}; {proof.reflection()}: export the points in a right-handed frame (x × y = z)")
    proof.warn(points.source.path, "angle unit, a point missing or extra, a mirrored frame",
               "check the robot model and the pairing", stacklevel=3)
    return proof.rms
