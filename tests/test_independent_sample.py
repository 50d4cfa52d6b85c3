"""pincal on a measurement file it did not write: an independent simulator's UR5.

The sample's README states what a calibration can reach on it: 3.36 mm RMS
for the nominal UR5 and about 0.035 mm RMS (0.08 mm max) for a maximum-
likelihood fit of the whole model, after a best-fit rigid alignment, over
random configurations inside the limits.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import DATA as TESTS_DATA
from helpers import robot
from pincal.measurements import read_measurements
from pincal.pipeline import calibrate

DATA = TESTS_DATA / "independent"


def _aligned_error(ours: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(N,) distances after the best rigid alignment of ``ours`` onto ``truth`` (Kabsch)."""
    ca, cb = ours.mean(0), truth.mean(0)
    u, _, vt = np.linalg.svd((ours - ca).T @ (truth - cb))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rot = (u @ d @ vt).T
    return np.linalg.norm((ours - ca) @ rot.T + cb - truth, axis=1)


@pytest.mark.parametrize("refine", [False, True])
def test_independent_ur5_sample(refine):
    nominal = robot("ur5")
    meas = read_measurements(DATA / "ur5_sweeps_random_locks.csv", nominal)
    cal = calibrate(meas, nominal, joint_refinement=refine, noise=5e-5)
    truth = pin.buildModelFromUrdf(str(DATA / "ur5_truth.urdf"))
    data = truth.createData()
    fid = truth.getFrameId("measured_point")
    q = np.random.default_rng(0).uniform(nominal.lower, nominal.upper, (500, 6))
    truth_pts = []
    for qi in q:
        pin.framesForwardKinematics(truth, data, qi)
        truth_pts.append(data.oMf[fid].translation.copy())
    truth_pts = np.array(truth_pts)
    err = _aligned_error(cal.predict(q), truth_pts)
    nominal_err = _aligned_error(nominal.chain().points(q, cal.point_in_last), truth_pts)
    rms = float(np.sqrt(np.mean(err**2)))
    print(f"refine={refine}: calibrated RMS {rms * 1e3:.4f} mm, max {err.max() * 1e3:.4f} mm; "
          f"nominal RMS {np.sqrt(np.mean(nominal_err**2)) * 1e3:.3f} mm")
    assert np.sqrt(np.mean(nominal_err**2)) > 2.5e-3
    # Within 1.3x of the sample's stated maximum-likelihood limit (0.035 mm RMS, 0.08 mm max).
    assert rms < 1.3 * 0.035e-3
    assert err.max() < 1.3 * 0.08e-3
