"""Perturb a robot, measure it in simulation, calibrate, and check the result against the truth.

    python examples/simulate_and_check.py [ROBOT]

The check is independent of pincal's own kinematics: Pinocchio's forward
kinematics of the perturbed ("real") model at held-out configurations.
"""

import sys

import numpy as np
import pinocchio as pin

import pincal
from pincal.simulation import random_configurations, truth_chain

nominal = pincal.load_robot(sys.argv[1] if len(sys.argv) > 1 else "kr5")
real, _ = pincal.perturb_robot(nominal, translation=1e-3, rotation=np.deg2rad(0.1), seed=1)
campaign = pincal.simulate(real, pincal.CampaignPlan(points=36, noise=1e-4), seed=2)  # ±0.1 mm
cal = pincal.calibrate(campaign.measurements, nominal, noise=1e-4)

# The measured point by Pinocchio, on the real model, at 500 configurations no sweep visited.
q = random_configurations(nominal, 500, np.random.default_rng(3))
data = real.model.createData()
point = campaign.point_in_last
truth_root = []
for qi in q:
    pin.forwardKinematics(real.model, data, real.full_configuration(qi))
    truth_root.append(data.oMi[real.joint_ids[-1]].act(point))
# The calibration's base frame is on the base plane at axis 1: express the truth there too.
root_in_base = np.linalg.inv(truth_chain(real, point, cal).base)
truth_pin = np.array(truth_root) @ root_in_base[:3, :3].T + root_in_base[:3, 3]

error = np.linalg.norm(cal.predict(q) - truth_pin, axis=1)
before = np.linalg.norm(nominal.chain().points(q, point) - truth_root, axis=1)
predicted = cal.refinement.predicted_position_error(q).rms
print(f"position error: nominal RMS {np.sqrt(np.mean(before**2)) * 1e3:.3f} mm, "
      f"calibrated RMS {np.sqrt(np.mean(error**2)) * 1e3:.4f} mm, predicted {predicted * 1e3:.4f} mm")
