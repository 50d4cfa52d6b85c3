"""The joint error model identified with the geometry, as ``pincal identify`` prints it."""

from __future__ import annotations

import numpy as np

from ..robot.joint_errors import JointErrors

__all__ = ["joint_errors_summary"]


def _value(c: float, s: float, scale: float) -> str:
    return f"{c * scale:+.4g} ± {s * scale:.2g}" if np.isfinite(s) else f"{c * scale:+.4g} (not determined)"


def joint_errors_summary(errors: JointErrors) -> str:
    """Lines: the terms and payload, each coefficient ± its std (compliance [1e-6 rad/Nm], harmonics
    [mdeg]), what the data did not determine, and that positions need the terms."""
    basis = errors.basis
    std = errors.std if errors.std is not None else np.full(basis.size, np.nan)
    payload = "" if basis.payload is None else f", payload {basis.payload}"
    form = " (inertia-free)" if basis.terms.compliance == "free" else ""
    lines = [f"joint errors {basis.terms}{form}{payload}, identified jointly with the geometry:"]
    for (kind, _, _), name, c, s in zip(basis.kinds, basis.names, errors.coef, std):
        if kind == "compliance":
            lines.append(f"  {name:<40} {_value(c, s, 1e6)} 1e-6 rad/Nm")
        elif kind == "gravity":
            lines.append(f"  {name:<40} {_value(c, s, 1.0)} rad per regressor unit")
        else:
            lines.append(f"  {name:<40} {_value(c, s, np.rad2deg(1e3))} mdeg")
    if basis.without_torque:
        lines.append(f"  no compliance for {', '.join(basis.without_torque)}: its gravity torque never varies")
    if errors.fixed:
        lines.append(f"  not determined by these data (held at 0): {', '.join(errors.fixed)}")
    lines.append("  calibrated.urdf is the geometry of this model: positions need joint_errors.json "
                 "(dh_standard.csv, dh_modified.csv and the other exports are geometric only)")
    return "\n".join(lines)
