"""Compensation for a result identified with joint errors: the compensated readings put the calibrated
model's TCP on the target once the joint errors are applied, by hand here from ``joint_errors.json``
(Pinocchio's gravity of the nominal URDF, the calibrated URDF's forward kinematics)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin

from pincal.cli import main
from pincal.compensation import compensate
from pincal.compensation.model import JointErrorMap, LinearJointMap
from pincal.exports.result_dir import load_result
from pincal.robot.load import load_robot


def _result(tmp_path):
    meas, out = tmp_path / "m.csv", tmp_path / "r"
    assert main(["simulate", "--robot", "ur5", "--no-sweep", "all", "--poses", "60", "--base", "none",
                 "--compliance", "2=3e-4,3=3e-4", "--out", str(meas)]) == 0
    assert main(["identify", str(meas), "--robot", "ur5", "--out", str(out), "--joint-errors", "compliance"]) == 0
    return out


def _by_hand(out, readings):
    """(N, 3) measured_point of calibrated.urdf at the readings plus c_j τ_j(readings) [m]."""
    errors = json.loads((out / "joint_errors.json").read_text())["joints"]
    nominal = load_robot("ur5")
    calibrated = pin.buildModelFromUrdf(str(out / "calibrated.urdf"))
    data, cdata = nominal.model.createData(), calibrated.createData()
    frame = calibrated.getFrameId("measured_point")
    points = []
    for q in readings:
        tau = pin.computeGeneralizedGravity(nominal.model, data, q)
        theta = q + np.array([(errors[n]["compliance_rad_per_Nm"] or 0.0) * tau[i]
                              for i, n in enumerate(nominal.joint_names)])
        pin.framesForwardKinematics(calibrated, cdata, theta)
        points.append(cdata.oMf[frame].translation.copy())
    return np.array(points)


def test_compensated_readings_put_the_compliant_model_on_the_target(tmp_path):
    out = _result(tmp_path)
    q = np.deg2rad([[10, -70, 80, -40, 60, 0], [-30, -100, 60, 10, -50, 20], [50, -50, 100, -60, 90, 0]])
    wanted = _by_hand(out, q) + np.array([0.01, -0.005, 0.008])  # targets near those points [m]
    path = tmp_path / "t.csv"
    path.write_text("name,x,y,z\n" + "\n".join(f"p{k},{x},{y},{z}" for k, (x, y, z) in enumerate(wanted)) + "\n")
    table = compensate(out, path, tcp="measured_point")
    assert np.abs(_by_hand(out, table.readings) - wanted).max() < 1e-7


def test_the_joint_error_map_jacobian_is_its_derivative(tmp_path):
    """Against central differences of its own angles at a larger step (and the couplings' map composed)."""
    result = load_result(_result(tmp_path))
    base = LinearJointMap.of_couplings((), 6)
    jmap = JointErrorMap(base, result.joint_errors)
    r = np.deg2rad([10, -70, 80, -40, 60, 0])
    h = 1e-4
    numeric = np.column_stack([(jmap.angles(r + h * e) - jmap.angles(r - h * e)) / (2 * h) for e in np.eye(6)])
    assert np.abs(jmap.jacobian(r) - numeric).max() < 1e-8
    assert np.abs(jmap.jacobian(r) - np.eye(6)).max() > 1e-3  # the errors do move the angles
