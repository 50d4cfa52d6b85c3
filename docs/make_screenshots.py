"""Regenerate docs/view.png and docs/histogram.png (the README's figures).

The same case as notebooks/calibrate_kr5.ipynb: the KR5 perturbed by about
1 mm and 0.1° per joint, one sweep of 36 points per joint at ±0.01 mm noise,
300 held-out poses. The view is the static meshcat page, drawn by headless
Chromium (``apt-get install chromium``).

    python docs/make_screenshots.py
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from pincal.identify import identify
from pincal.plots import pose_errors, position_error_histogram
from pincal.robots import load_robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate
from pincal.urdf import write_calibrated_urdf
from pincal.viewer import show_side_by_side

DOCS = Path(__file__).resolve().parent
FLAGS = (
    "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--no-first-run",
    "--disable-sync", "--hide-scrollbars", "--virtual-time-budget=10000", "--window-size=1280,800",
)


def main() -> int:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        sys.stderr.write("make_screenshots: needs chromium (apt-get install chromium)\n")
        return 1
    robot = load_robot("kr5")
    real, _ = perturb_robot(robot, translation=1e-3, rotation=np.deg2rad(0.1), seed=1)
    campaign = simulate(real, CampaignPlan(points=36, poses=300, noise=1e-5), seed=2)
    cal = identify(campaign.measurements, robot)

    nominal_err, calibrated_err = pose_errors(cal)
    position_error_histogram(nominal_err, calibrated_err, DOCS / "histogram.png",
                             title="KR5: position error at 300 held-out poses")

    with tempfile.TemporaryDirectory(prefix="pincal-docs-") as tmp:
        tmp = Path(tmp)
        write_calibrated_urdf(cal, tmp / "kr5_calibrated.urdf")
        q = np.deg2rad([0.0, -30.0, 30.0, 0.0, 40.0, 0.0])
        show_side_by_side(robot, tmp / "kr5_calibrated.urdf", calibration=cal, q=q, offset=1.0,
                          html=tmp / "view.html")
        subprocess.run(
            [chromium, *FLAGS, f"--user-data-dir={tmp / 'profile'}", f"--screenshot={DOCS / 'view.png'}",
             (tmp / "view.html").as_uri()],
            check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120,
        )
    print(f"wrote {DOCS / 'view.png'} and {DOCS / 'histogram.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
