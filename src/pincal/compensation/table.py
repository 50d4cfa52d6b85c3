"""The compensated targets as a value: per target what to command, what it changed, how well it
reaches, and the summary the command prints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .targets import TargetProgram

__all__ = ["COMPENSATED", "SKIPPED", "UNCHANGED", "Compensation"]

#: Statuses of a target: changed, left as it was (its change below the solver's tolerance), or
#: left as it was because it cannot be compensated (``skipped: <why>``).
COMPENSATED, UNCHANGED, SKIPPED = "compensated", "unchanged", "skipped"


@dataclass(frozen=True, eq=False)
class Compensation:
    """The targets of one program, compensated (arrays in the program's target order).

    Attributes:
        program: The program read.
        status: (N,) ``COMPENSATED``, ``UNCHANGED`` or ``"skipped: <why>"``.
        targets: (N, 4, 4) where each target means the TCP, program frame [m]
            (joint targets: where the nominal model puts it at their readings).
        nominal_readings: (N, n) the readings the nominal controller takes for the target as
            written (nominal inverse kinematics from its seed; joint targets: their readings) [rad].
        readings: (N, n) the readings to command: the calibrated model puts the TCP on the
            target there (skipped targets: ``nominal_readings``) [rad].
        commanded: (N, 4, 4) the target to give the nominal controller: the nominal TCP at
            ``readings``, program frame [m] (skipped: ``targets``).
        correction_m: (N,) distance from ``targets`` to ``commanded`` [m] (0 when skipped).
        correction_rad: (N,) rotation from ``targets`` to ``commanded`` [rad] (0 when skipped).
        residual_m: (N,) distance of the calibrated TCP at ``readings`` from the target [m]
            (NaN when skipped).
        residual_rad: (N,) its rotation from the target's orientation [rad] (NaN when skipped or
            for a position target).
        notes: What the summary says besides the numbers: seeds taken from the nominal zero
            (with the branch found), motions left as written, targets skipped.
        tcp: The TCP frame named, and the program frame (``"root"``, ``"base"``, ``"device"``).
        flags: (N,) per target the configuration flags of ``readings`` (KUKA's S, T) when its
            program gives them, else None.
    """

    program: TargetProgram
    status: tuple[str, ...]
    targets: np.ndarray
    nominal_readings: np.ndarray
    readings: np.ndarray
    commanded: np.ndarray
    correction_m: np.ndarray
    correction_rad: np.ndarray
    residual_m: np.ndarray
    residual_rad: np.ndarray
    notes: tuple[str, ...] = ()
    tcp: tuple[str, str] = ("", "root")
    flags: tuple[tuple[int, int] | None, ...] = ()

    def __len__(self) -> int:
        return len(self.status)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.program.targets)

    @property
    def changed(self) -> np.ndarray:
        """(N,) bool: the targets whose text changes."""
        return np.array([s == COMPENSATED for s in self.status], dtype=bool)

    @property
    def skipped(self) -> np.ndarray:
        """(N,) bool: the targets left as written because they cannot be compensated."""
        return np.array([s.startswith(SKIPPED) for s in self.status], dtype=bool)

    def summary(self) -> list[str]:
        """The lines the command prints: counts, the largest and median corrections, the notes."""
        done = ~self.skipped
        lines = [f"{len(self)} targets: {int(self.changed.sum())} compensated, "
                 f"{int(sum(s == UNCHANGED for s in self.status))} unchanged (below 1e-9 m and 1e-9 rad), "
                 f"{int(self.skipped.sum())} skipped; TCP {self.tcp[0]}, {self.tcp[1]} frame"]
        if done.any():
            mm, deg = self.correction_m[done] * 1e3, np.rad2deg(self.correction_rad[done])
            names = np.array(self.names, dtype=object)[done]
            lines.append(f"correction: largest {mm.max():.4f} mm ({names[int(np.argmax(mm))]}), "
                         f"{deg.max():.4f} deg ({names[int(np.argmax(deg))]}); "
                         f"median {np.median(mm):.4f} mm, {np.median(deg):.4f} deg")
            residual = float(np.nanmax(self.residual_m[done]))
            turn = self.residual_rad[done]
            turn_text = f", {np.nanmax(turn):.2g} rad" if not np.isnan(turn).all() else ""
            lines.append(f"largest residual of the calibrated model at the readings: {residual:.2g} m{turn_text}")
        return lines + list(self.notes)
