"""Warnings for an identified robot too far from its nominal model to be a calibration.

A calibration corrects manufacturing errors: millimetres of length and
tenths of a degree of angle. An identified model that differs from the
nominal by a large fraction of the robot's reach, or by a quarter or half
turn, is not a calibration of that robot: the model named is wrong (another
robot or variant, a file in other units) or the readings follow another
convention than the URDF's (a joint read in the opposite sense, a zero a
quarter turn away, a coupling). The data fit such a model just as well, so
nothing else flags it; :func:`check_model` does, with a ``PincalWarning``
per finding that names the joint, the parameter, the values and what to check.

What is compared (identified against nominal DH rows, ``dh.DHParameters``):

- lengths: b and a on DH rows, a on Hayati rows (b is 0 there by
  definition), against ``MAX_LENGTH_FRACTION`` of the robot's reach;
- angles: α on every row, β on Hayati rows, θ (the joint zero offsets,
  ``Calibration.encoder_offsets``) on all but joint 1's (the base heading
  convention) and the last joint's (the measured point's azimuth, unknown on
  the fixture), and the tilt of axis 1 on a measured base plane, against
  ``MAX_ANGLE_DEG``;
- not the last row's b and a (the measured point's height and radius: the
  nominal carries the identified point) nor anything of a ``base: device``
  file's base tilt (the device's plane is arbitrary).

A joint read in the opposite sense reverses its identified axis, which
shows not in its own row but in its neighbours' (a half turn of their θ or
α, a sign of their a or b). So before the rows are reported, each joint's
axis is turned round in turn (``dh_frames`` on the flipped axis, under the
same base convention), greedily while that removes angle findings; every
joint so found gets one warning naming it and the rows it explains, and
only the findings it leaves are reported row by row.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import PincalError, PincalWarning
from ..geometry.dh import DHChain, DHParameters
from ..geometry.lines import Line, Plane
from ..geometry.spatial import wrap_angle
from .calibration import Calibration, dh_frames

__all__ = ["ANGLE_CLASS_DEG", "MAX_ANGLE_DEG", "MAX_LENGTH_FRACTION", "check_model"]

#: An identified length further than this fraction of the robot's reach from
#: nominal is not a manufacturing error (those are millimetres: 5 % of a 1 m
#: reach is 50 mm, ~50 times more); it is another robot, variant or unit.
MAX_LENGTH_FRACTION = 0.05
#: An identified angle (twist, joint zero, axis-1 tilt) further than this [deg]
#: from nominal is not a manufacturing error (tenths of a degree: 20° is ~100
#: times more, and far above what a sweep that passes ``conditioning`` leaves);
#: it is a sign, zero or model convention.
MAX_ANGLE_DEG = 20.0
#: A finding within this [deg] of a half turn (180°) or a quarter turn (±90°)
#: is named as such: the readings run opposite, or are offset by a quarter turn.
ANGLE_CLASS_DEG = 20.0

_LABEL = {"b": "b", "a": "a", "theta": "θ", "alpha": "α", "beta": "β", "tilt_x": "axis-1 tilt γ",
          "tilt_y": "axis-1 tilt δ"}


def check_model(cal: Calibration) -> list[str]:
    """Warn (``PincalWarning``) where ``cal`` is too far from its nominal robot to be a
    calibration of it (module docstring); returns the messages: the joints found reversed
    first, then each finding they leave, in joint order."""
    names = cal.robot.joint_names
    identified, nominal = cal.identified.params, cal.nominal.params
    with_tilt = cal.measurements.base_frame == "plane"
    limit = MAX_LENGTH_FRACTION * cal.robot.reach
    found = _findings(identified, nominal, limit, with_tilt)
    flipped, left = _reversed_joints(cal, found, limit, with_tilt)

    messages = []
    for joint, explained in flipped:
        rows = "; ".join(_describe(names, f, nominal, identified) for f in explained)
        other = {row for row, _ in explained}
        alias = ""
        if len(other) == 1 and {p for _, p in explained} == {"theta"}:
            # Only a neighbour's θ moves (a spherical wrist): the same data as that zero a half turn off.
            alias = (f", or joint {names[other.pop()]!r}'s zero is a half turn from the URDF's "
                     "(the measurements cannot tell the two apart)")
        messages.append(
            f"joint {names[joint]!r} turns opposite to the URDF's joint axis: its identified axis points "
            f"180° from the nominal one, and turned round it brings these back to nominal: {rows}; "
            f"its readings likely run opposite to the URDF's joint axis{alias}: check the joint's sign "
            "convention in the controller against the URDF's axis, or a coupling"
        )
    for f in sorted(left, key=lambda f: (f[0], f[1])):
        row, par = f
        text = _describe(names, f, nominal, identified)
        if par in ("b", "a"):
            messages.append(
                f"{text} differs from nominal by more than {MAX_LENGTH_FRACTION:.0%} of the reach "
                f"({limit * 1e3:.0f} mm), no manufacturing error: check the robot model (is it the right "
                "robot and variant?) and the units of the measurement file (metres?)"
            )
        else:
            messages.append(f"{text}: {_angle_advice(_difference(identified, nominal, row, par), par)}")
    for message in messages:
        warnings.warn(message, PincalWarning, stacklevel=3)
    return messages


def _findings(identified: DHParameters, nominal: DHParameters, limit: float,
              with_tilt: bool) -> set[tuple[int, str]]:
    """{(row, parameter)} too far from nominal: lengths beyond ``limit`` [m], angles beyond MAX_ANGLE_DEG."""
    n = len(identified.kind)
    out = set()
    for row in range(n - 1):  # the last row is the measured point's (module docstring)
        lengths = ("a",) if identified.kind[row] == "hayati" else ("b", "a")
        angles = ("alpha", "beta") if identified.kind[row] == "hayati" else ("alpha",)
        if row > 0:
            angles += ("theta",)
        out |= {(row, p) for p in lengths if abs(_difference(identified, nominal, row, p)) > limit}
        out |= {(row, p) for p in angles
                if abs(np.rad2deg(_difference(identified, nominal, row, p))) > MAX_ANGLE_DEG}
    if with_tilt:
        out |= {(0, p) for p in ("tilt_x", "tilt_y")
                if abs(np.rad2deg(_difference(identified, nominal, 0, p))) > MAX_ANGLE_DEG}
    return out


def _value(params: DHParameters, row: int, par: str) -> float:
    if par.startswith("tilt_"):
        return float(params.base_tilt[0 if par == "tilt_x" else 1])
    return float(getattr(params, par)[row])


def _difference(identified: DHParameters, nominal: DHParameters, row: int, par: str) -> float:
    """Identified minus nominal [m or rad, wrapped into (-π, π]]."""
    d = _value(identified, row, par) - _value(nominal, row, par)
    return d if par in ("b", "a") else float(wrap_angle(d))


def _describe(names: tuple[str, ...], finding: tuple[int, str], nominal: DHParameters,
              identified: DHParameters) -> str:
    """"joint 'j2': a = 425.0 mm (nominal 243.7 mm, Δ +181.3 mm)" and the like, in mm or degrees."""
    row, par = finding
    scale, unit = (1e3, " mm") if par in ("b", "a") else (np.rad2deg(1.0), "°")
    d = _difference(identified, nominal, row, par)
    return (f"joint {names[row]!r}: {_LABEL[par]} = {_value(identified, row, par) * scale:.1f}{unit} "
            f"(nominal {_value(nominal, row, par) * scale:.1f}{unit}, Δ {d * scale:+.1f}{unit})")


def _angle_advice(difference: float, par: str) -> str:
    """What an angle finding likely means, by its kind and how near it is to a half or a quarter turn."""
    d = abs(np.rad2deg(difference))
    half, quarter = d > 180.0 - ANGLE_CLASS_DEG, abs(d - 90.0) < ANGLE_CLASS_DEG
    if par == "theta" and half:
        return ("off by about 180° (a half turn, no manufacturing error): the joint's zero is likely a half "
                "turn from the URDF's, or a neighbouring joint's readings run opposite to its URDF axis; check "
                "the joints' zero and sign conventions in the controller against the URDF, or a coupling")
    if par == "theta" and quarter:
        return ("off by about 90° (a quarter turn, no manufacturing error): the readings are likely offset by "
                "a quarter turn against the URDF's joint zero; check the joint's zero convention in the "
                "controller against the URDF, or a coupling")
    if half:
        return ("off by about 180° (a half turn, no manufacturing error): the axis runs opposite to the URDF's; "
                "the readings likely run opposite to the URDF's joint axis: check the joint's sign convention "
                "in the controller against the URDF's axis, or a coupling")
    if quarter:
        return ("off by about 90° (a quarter turn, no manufacturing error): the axis lies a quarter turn from "
                "the URDF's: check the URDF's joint axis and the robot model (is it the right robot and variant?)")
    return (f"off by more than {MAX_ANGLE_DEG:g}° (no manufacturing error): check the robot model (is it the "
            "right robot and variant?) and the joint's zero and sign convention in the controller against the URDF")


def _reversed_joints(cal: Calibration, found: set, limit: float, with_tilt: bool):
    """Joints whose axis, turned round, removes angle findings (greedily, best first).

    Returns ([(joint, findings it explains)], findings left) where the findings
    left are those of the model with every such axis turned round.
    """
    axes = list(cal.axes)
    current = found
    flipped: list[tuple[int, list]] = []

    def angles(findings):
        return {f for f in findings if f[1] not in ("b", "a")}

    while angles(current):
        best = None
        for j in range(len(axes)):
            if any(j == k for k, _ in flipped):
                continue
            trial = list(axes)
            trial[j] = Line(-trial[j].direction, -trial[j].moment)
            chain = _chain(cal, trial)
            if chain is None:
                continue
            after = _findings(chain.params, cal.nominal.params, limit, with_tilt)
            # Taken only if it removes angle findings and adds none: a true reversal gives back the truth.
            if angles(after) < angles(current) and (best is None or len(angles(after)) < len(angles(best[2]))):
                best = (j, trial, after)
        if best is None:
            break
        j, axes, after = best
        flipped.append((j, sorted(current - after)))
        current = after
    # The findings left are reported with the values identified: those the flips did not explain.
    return flipped, found & current


def _chain(cal: Calibration, axes: list[Line]) -> DHChain | None:
    """The DH chain of ``axes`` under ``cal``'s base convention, or ``None`` if it cannot be made."""
    kinds = list(cal.identified.params.kind[:-1])
    point = cal.identified.frames[-1][:3, 3]
    plane = cal.identified.base_plane
    if axes[0].direction @ cal.axes[0].direction < 0:
        # The base plane's normal was put on the robot's side by axis 1's sense (identify): turn it with it.
        plane = Plane(-plane.normal, -plane.offset)
    try:
        chain, _ = dh_frames(axes, plane, point, kinds, cal.measurements.base_frame, cal.nominal, cal.heading_point)
    except PincalError:  # a hypothesis that gives no chain is simply not taken
        return None
    return chain
