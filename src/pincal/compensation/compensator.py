"""Compensation: for each target, the readings at which the calibrated model puts the TCP there,
and the target that makes the nominal controller command them.

Per target, in the program's run order:

1. where the program means the TCP, in the calibrated URDF's root frame (a joint target: where
   the nominal model puts it at its readings);
2. the readings the nominal controller takes for it: its inverse kinematics from the seed
   (given, the previous target's, or the nominal zero; for a KUKA ``PTP`` the solution with
   the program's S and T);
3. from there, the readings at which the calibrated model (geometry, encoder offsets,
   couplings) puts the TCP on the target, to ``ik.TOLERANCE_M`` and ``ik.TOLERANCE_RAD``;
4. refused, by file, line and name, when the target is out of reach, the readings are past a
   joint limit less ``margin``, within ``singular`` of a singular configuration, or off the seed's
   branch (a joint moving more than ``BRANCH_LIMIT``); with ``skip_unreachable`` left as
   written and listed instead;
5. the target for the nominal controller: the nominal TCP at those readings (with KUKA flags,
   the S and T of those readings: an axis near 0 may change sides, and T says which).

The controllers' kinematics are ``model.Arm``: readings -> model angles (``joint_map``, the
couplings, then a result's joint errors: ``model.JointErrorMap``) -> Pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exports.result_dir import CalibrationResult, load_nominal, load_result
from ..exports.urdf import MEASURED_POINT
from . import kuka
from .ik import TOLERANCE_M, TOLERANCE_RAD, singularity_distance, solve_ik
from .model import Arm, JointErrorMap, LinearJointMap, tool_placements
from .poses import pose_change
from .programs import read_targets
from .table import COMPENSATED, SKIPPED, UNCHANGED, Compensation
from .targets import JOINTS, POSE, Target, TargetFileError, TargetProgram, TargetRefusedError

__all__ = ["BRANCH_LIMIT", "LIMIT_MARGIN", "SINGULARITY_MARGIN", "compensate",
           "controller_arms"]

#: Distance kept from every joint limit [rad]: the margin of ``pincal plan`` (``plan_campaign``).
LIMIT_MARGIN = np.deg2rad(2.0)
#: Closest a compensated target may be to a singular configuration [rad] (``ik.singularity_distance``).
SINGULARITY_MARGIN = np.deg2rad(2.0)
#: Farthest a joint may move from the nominal solution [rad]: beyond, the solution is on another branch.
BRANCH_LIMIT = np.deg2rad(10.0)


def controller_arms(result: CalibrationResult, nominal: str | Path | None = None) -> tuple[Arm, Arm]:
    """(calibrated, nominal): the result's model and the nominal controller's, both driven by readings.

    Both map readings to model angles through the result's couplings (a controller's own
    kinematics include them); the calibrated one then adds the result's joint errors (``joint_errors.json``).

    Raises:
        ResultDirectoryError: the nominal robot cannot be found (``load_nominal``), the couplings
            are malformed.
    """
    joint_map = LinearJointMap.of_couplings(result.couplings, result.robot.n_joints)
    calibrated = joint_map if result.joint_errors is None else JointErrorMap(joint_map, result.joint_errors)
    return Arm(result.robot, calibrated), Arm(load_nominal(result, nominal), joint_map)


@dataclass(frozen=True, eq=False)
class _Context:
    """What every target of one compensation shares."""

    result: CalibrationResult
    program: TargetProgram
    calibrated: Arm
    nominal: Arm
    frame_in_root: np.ndarray  # (4, 4) the program's frame in the root frame
    tcp: str | None
    margin: float
    singular: float


@dataclass(frozen=True, eq=False)
class _Row:
    status: str
    goal: np.ndarray
    nominal_readings: np.ndarray
    readings: np.ndarray
    commanded: np.ndarray
    correction: tuple[float, float]
    residual: tuple[float, float]
    note: str | None = None
    flags: tuple[int, int] | None = None


def _refuse(ctx: _Context, target: Target, cause: str):
    path, line = ctx.program.where(target)
    raise TargetRefusedError(path, line, target.name, cause)


def _tcp_frame(ctx: _Context, target: Target) -> str:
    """The URDF frame of ``target``'s TCP: ``measured_point`` of a result with several targets is
    the one of the row's name."""
    default = "tool0" if ctx.program.format != "csv" and ctx.calibrated.robot.model.existFrame("tool0") else None
    frame = target.tcp_frame or ctx.tcp or default or ctx.calibrated.robot.tip_frame
    names = ctx.result.target_names
    if frame == MEASURED_POINT and names != ("",):
        if target.name not in names:
            path, line = ctx.program.where(target)
            raise TargetFileError(path, line, f"--tcp {MEASURED_POINT}: the result measured the targets "
                                  f"{', '.join(names)}, and this row is {target.name!r}: name it after one, or give "
                                  f"--tcp {MEASURED_POINT}_<target>")
        frame = f"{MEASURED_POINT}_{target.name}"
    return frame


def _seeds(ctx: _Context, target: Target, previous: np.ndarray | None) -> tuple[list[np.ndarray], str | None]:
    """(seeds to try in turn, what the note says of them: None for a seed of the program's)."""
    if target.readings is not None:
        return [target.readings], None
    if target.seed == "previous" and previous is not None:
        return [previous], None
    robot = ctx.nominal.robot
    middle = np.where(robot.upper - robot.lower >= 2 * np.pi, 0.0, (robot.lower + robot.upper) / 2)
    return [np.clip(np.zeros(robot.n_joints), robot.lower, robot.upper), middle], "no seed"


def _nominal_solution(ctx: _Context, target: Target, goal: np.ndarray, tcp: np.ndarray, seeds: list[np.ndarray],
                      oriented: bool) -> tuple[np.ndarray, int]:
    """(the readings the nominal controller takes for ``goal`` (4, 4), the seed they came from):
    the first seed's solution inside the joint limits; with KUKA flags, the one that has them
    (from the seed, or its wrist flipped)."""
    robot, found = ctx.nominal.robot, None
    for k, seed in enumerate(seeds):
        starts = [seed] if target.branch is None else kuka.branch_seeds(ctx.nominal, seed, target.branch[1])
        for start in starts:
            solution = solve_ik(ctx.nominal, goal, tcp, start, oriented)
            if not solution.reached:
                continue
            readings = _nearest_turn(ctx.nominal, solution.readings, start)
            if not np.all((readings >= robot.lower) & (readings <= robot.upper)):
                continue
            found = readings
            if target.branch is None or kuka.flags_match(ctx.nominal, found, target.branch):
                return found, k
    if found is None:
        solution = solve_ik(ctx.nominal, goal, tcp, seeds[0], oriented)
        if solution.reached:
            _refuse(ctx, target, "the nominal solution from its seed is past a joint limit ("
                    + ", ".join(f"{v:.4g}" for v in np.rad2deg(solution.readings)) + " deg)")
        _refuse(ctx, target, f"out of reach of the nominal model from its seed (it comes within "
                f"{solution.residual_m * 1e3:.4g} mm{_turn_text(solution.residual_rad)})")
    s, t = kuka.status_turn(ctx.nominal, found)
    _refuse(ctx, target, f"the program asks S {target.branch[0]} T {target.branch[1]}, and the nominal solution "
            f"from its seed has S {s} T {t}: move to an axis point (E6AXIS) on its branch before it")


def _nearest_turn(arm: Arm, readings: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """``readings`` with each joint moved by whole turns (the same pose) to the value nearest ``seed``
    inside its limits, as a controller takes the solution nearest where the arm is."""
    out = np.array(readings, dtype=float)
    turns = np.round((seed - out) / (2 * np.pi))
    moved = out + 2 * np.pi * turns
    inside = (moved >= arm.robot.lower) & (moved <= arm.robot.upper)
    out[inside] = moved[inside]
    return out


def _turn_text(angle: float) -> str:
    return "" if np.isnan(angle) else f" and {np.rad2deg(angle):.4g} deg"


def _check(ctx: _Context, target: Target, solution, start: np.ndarray, tcp: np.ndarray, oriented: bool) -> None:
    """Refuse readings the calibrated model cannot reach, past a limit, off the branch, or near a singularity."""
    robot = ctx.calibrated.robot
    if not solution.reached:
        _refuse(ctx, target, f"out of reach of the calibrated model (it comes within "
                f"{solution.residual_m * 1e3:.4g} mm{_turn_text(solution.residual_rad)})")
    angles = ctx.calibrated.angles(solution.readings)
    for j, name in enumerate(robot.joint_names):
        lo, hi = robot.lower[j] + ctx.margin, robot.upper[j] - ctx.margin
        if not lo <= angles[j] <= hi:
            where = "past its limit" if not robot.lower[j] <= angles[j] <= robot.upper[j] else "within the margin"
            _refuse(ctx, target, f"joint {name} at {np.rad2deg(angles[j]):.4f} deg is {where} "
                    f"[{np.rad2deg(robot.lower[j]):.4g}, {np.rad2deg(robot.upper[j]):.4g}] deg less "
                    f"{np.rad2deg(ctx.margin):.3g} deg")
    distance = singularity_distance(ctx.calibrated, solution.readings, tcp, oriented)
    if distance < ctx.singular:
        _refuse(ctx, target, f"{np.rad2deg(distance):.3g} deg from a singular configuration (closer than "
                f"{np.rad2deg(ctx.singular):.3g} deg)")
    moved = np.abs(solution.readings - start)
    if moved.max() > BRANCH_LIMIT:
        j = int(np.argmax(moved))
        _refuse(ctx, target, f"the calibrated solution leaves the nominal one's branch (joint "
                f"{robot.joint_names[j]} moves {np.rad2deg(moved[j]):.3g} deg)")


def _solve_target(ctx: _Context, target: Target, previous: np.ndarray | None) -> _Row:
    n = ctx.calibrated.n_joints
    if target.kind == POSE and n < 6:
        path, line = ctx.program.where(target)
        raise TargetFileError(path, line, f"a pose for a chain of {n} joints, which cannot reach every "
                              "orientation: give the position alone")
    oriented = target.kind == POSE or (target.kind == JOINTS and n >= 6)
    cal_tcp, nom_tcp = tool_placements(ctx.calibrated, ctx.nominal, _tcp_frame(ctx, target), target.tcp)
    note = None
    if target.kind == JOINTS:
        start = target.readings
        goal = ctx.nominal.tcp_pose(start, nom_tcp)
    else:
        goal = ctx.frame_in_root @ target.pose
        seeds, unseeded = _seeds(ctx, target, previous)
        start, which = _nominal_solution(ctx, target, goal, nom_tcp, seeds, oriented)
        if unseeded:
            path, line = ctx.program.where(target)
            flags = ""
            if ctx.program.format == "krl":
                flags = "; S {} T {}".format(*kuka.status_turn(ctx.nominal, start))
            origin = ("the nominal zero", "the middle of the joint ranges (from zero: past a limit)")[which]
            note = (f"{target.name} ({path.name}:{line}): no seed; from {origin} the nominal solution is "
                    f"[{', '.join(f'{v:.3f}' for v in np.rad2deg(start))}] deg{flags}")
    solution = solve_ik(ctx.calibrated, goal, cal_tcp, start, oriented)
    _check(ctx, target, solution, start, cal_tcp, oriented)
    back = np.linalg.inv(ctx.frame_in_root)
    commanded = back @ ctx.nominal.tcp_pose(solution.readings, nom_tcp)
    if not oriented:  # a position: the orientation is the one the nominal controller has there
        goal = goal.copy()
        goal[:3, :3] = ctx.nominal.tcp_pose(start, nom_tcp)[:3, :3]
    wanted = back @ goal
    correction = pose_change(wanted, commanded)
    if target.kind == JOINTS:
        same = np.abs(solution.readings - start).max() <= TOLERANCE_RAD
    else:
        same = correction[0] <= TOLERANCE_M and (not oriented or correction[1] <= TOLERANCE_RAD)
    flags = None if target.branch is None else kuka.status_turn(ctx.nominal, solution.readings)
    return _Row(UNCHANGED if same else COMPENSATED, wanted, start, solution.readings, commanded, correction,
                (solution.residual_m, solution.residual_rad), note, flags)


def _skipped(ctx: _Context, target: Target, cause: str) -> _Row:
    """A target left as written: its readings and pose as the nominal controller has them."""
    nan = np.full(ctx.calibrated.n_joints, np.nan)
    if target.kind == JOINTS:
        cal_tcp, nom_tcp = tool_placements(ctx.calibrated, ctx.nominal, _tcp_frame(ctx, target), target.tcp)
        goal = np.linalg.inv(ctx.frame_in_root) @ ctx.nominal.tcp_pose(target.readings, nom_tcp)
        readings = target.readings
    else:
        goal, readings = target.pose, nan if target.readings is None else target.readings
    return _Row(f"{SKIPPED}: {cause}", goal, readings, readings, goal, (0.0, 0.0), (np.nan, np.nan))


def _frame_in_root(result: CalibrationResult, program: TargetProgram, frame: str) -> tuple[np.ndarray, str]:
    """((4, 4) the program's frame in the root frame, its name)."""
    if frame == "device":
        return np.linalg.inv(result.base_in_device), "device"
    if frame != "root":
        raise ValueError(f"frame must be 'root' or 'device', got {frame!r}")
    model = result.robot.model
    if program.frame == "base" and model.existFrame("base"):
        base = model.frames[model.getFrameId("base")]
        if base.parentJoint == 0:
            return base.placement.homogeneous.copy(), "base"
    return np.eye(4), "root"


def compensate(calibration: CalibrationResult | str | Path, targets: TargetProgram | str | Path, *,
               tcp: str | None = None, frame: str = "root", format: str | None = None,
               nominal: str | Path | None = None, margin: float = LIMIT_MARGIN,
               singular: float = SINGULARITY_MARGIN, skip_unreachable: bool = False,
               arms: tuple[Arm, Arm] | None = None) -> Compensation:
    """The targets of a program compensated for a calibration (module docstring).

    Args:
        calibration: A result folder of ``pincal identify`` or its ``load_result``.
        targets: A target file (CSV, URScript, KRL ``.src``; ``programs.read_targets``) or its contents.
        tcp: The TCP frame of the calibrated URDF; default: a program's flange (``tool0``) when
            the URDF has one, else the tip link. ``measured_point`` of a result with several
            targets is each row's ``measured_point_<name>``.
        frame: ``"root"`` (the robot's base: for a program, the URDF's ``base`` frame if any)
            or ``"device"`` (the measuring device's frame, by the result's registration).
        format: ``csv``, ``urscript`` or ``krl``; default: from the file's name.
        nominal: The nominal robot (name or URDF); default: the result's own (``load_nominal``).
        margin: Distance kept from every joint limit [rad].
        singular: Closest distance to a singular configuration [rad].
        skip_unreachable: Leave the targets that cannot be compensated as written (listed in
            the notes) instead of refusing the program.
        arms: (calibrated, nominal) models to use instead of ``controller_arms``'s: the seam of a
            joint-error model, whose map goes into the calibrated ``Arm``.

    Raises:
        TargetFileError: the file breaks its format, a frame or pose cannot serve.
        TargetRefusedError: a target cannot be compensated (without ``skip_unreachable``).
        ResultDirectoryError: the result folder or its nominal robot cannot be read.
        TCPFrameError: ``tcp`` is not a frame of the calibrated URDF on its last link.
    """
    result = calibration if isinstance(calibration, CalibrationResult) else load_result(calibration)
    calibrated, nominal_arm = controller_arms(result, nominal) if arms is None else arms
    program = targets if isinstance(targets, TargetProgram) else read_targets(targets, result.joint_names, format)
    if tcp is not None and any(not np.array_equal(t.tcp, np.eye(4)) for t in program.targets):
        raise TargetFileError(program.paths[0], None, f"the program sets its TCP (set_tcp) and --tcp {tcp} "
                              "names one too: give one")
    placement, frame_name = _frame_in_root(result, program, frame)
    ctx = _Context(result, program, calibrated, nominal_arm, placement, tcp, margin, singular)
    rows, previous = {}, None
    for i in sorted(range(len(program.targets)), key=lambda k: program.targets[k].order):
        target = program.targets[i]
        try:
            rows[i] = _solve_target(ctx, target, previous)
        except TargetRefusedError as exc:
            if not skip_unreachable:
                raise
            rows[i] = _skipped(ctx, target, exc.cause)
        if not np.isnan(rows[i].nominal_readings).any():
            previous = rows[i].nominal_readings
    return _table(ctx, [rows[i] for i in range(len(program.targets))], frame_name)


def _table(ctx: _Context, rows: list[_Row], frame_name: str) -> Compensation:
    program = ctx.program
    notes = [r.note for r in rows if r.note]
    for target, row in zip(program.targets, rows):
        if row.status.startswith(SKIPPED):
            path, line = program.where(target)
            notes.append(f"skipped {target.name} ({path.name}:{line}): {row.status[len(SKIPPED) + 2:]}")
    notes += [f"kept {program.paths[k.file].name}:{k.line} {k.text}: {k.reason}" for k in program.kept]
    frames = sorted({_tcp_frame(ctx, t) for t in program.targets})
    stack = lambda key: np.array([getattr(r, key) for r in rows])  # noqa: E731
    return Compensation(
        program, tuple(r.status for r in rows), stack("goal"), stack("nominal_readings"), stack("readings"),
        stack("commanded"), np.array([r.correction[0] for r in rows]), np.array([r.correction[1] for r in rows]),
        np.array([r.residual[0] for r in rows]), np.array([r.residual[1] for r in rows]), tuple(notes),
        (", ".join(frames), frame_name), tuple(r.flags for r in rows),
    )
