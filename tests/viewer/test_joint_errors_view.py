"""``pincal view`` of a result identified with joint errors: the calibrated robot at its model angles.

Read back from the static page (what a browser receives), against Pinocchio's forward kinematics
of the reloaded calibrated URDF at ``q + Δ(q)``, Δ applied here from ``joint_errors.json`` by hand.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin

from helpers.viewer import decode_page, transforms
from pincal.cli import main
from pincal.robot.load import load_robot

Q_DEG = [10.0, -60.0, 80.0, 20.0, 30.0, 0.0]


def test_the_calibrated_robot_is_shown_at_its_model_angles(tmp_path, capsys):
    meas, out, html = tmp_path / "m.csv", tmp_path / "r", tmp_path / "v.html"
    assert main(["simulate", "--robot", "ur5", "--no-sweep", "all", "--poses", "60", "--base", "none",
                 "--compliance", "2=3e-4,3=3e-4", "--out", str(meas)]) == 0
    assert main(["identify", str(meas), "--robot", "ur5", "--out", str(out), "--joint-errors", "compliance"]) == 0
    assert main(["view", "--robot", "ur5", str(out / "calibrated.urdf"), "--q", ",".join(map(str, Q_DEG)),
                 "--html", str(html)]) == 0
    assert "model angles" in capsys.readouterr().out
    errors = json.loads((out / "joint_errors.json").read_text())["joints"]
    nominal, calibrated = load_robot("ur5"), load_robot(out / "calibrated.urdf")
    q = np.deg2rad(Q_DEG)
    tau = pin.computeGeneralizedGravity(nominal.model, nominal.model.createData(), q)
    theta = q + np.array([(errors[n]["compliance_rad_per_Nm"] or 0.0) * tau[i]
                          for i, n in enumerate(nominal.joint_names)])
    assert np.abs(theta - q).max() > 1e-3  # the test would not see a model shown at its readings
    tf = transforms(decode_page(html.read_text(encoding="utf-8")))
    for rob, root, at in ((nominal, "nominal", q), (calibrated, "calibrated", theta)):
        data = rob.model.createData()
        pin.framesForwardKinematics(rob.model, data, rob.full_configuration(at))
        link = rob.model.getFrameId("wrist_3_link", pin.FrameType.BODY)
        shown = tf[f"/meshcat/{root}/visuals/wrist_3_link_0"]
        assert np.allclose(shown, data.oMf[link].homogeneous, atol=1e-9)
