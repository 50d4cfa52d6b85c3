"""Calibrate a simulated KR5 and show it beside the nominal one, as a self-contained meshcat page.

    python examples/view_side_by_side.py [OUT.html]

Open the page in a browser: the nominal robot translucent blue (shifted
0.6 m), the calibrated one orange, with the sweeps' points, circles, axes and
DH frames as layers.
"""

import sys
import tempfile
from pathlib import Path

import pincal
from pincal.viewer import show_side_by_side

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("kr5_view.html")
nominal = pincal.load_robot("kr5")
real, _ = pincal.perturb_robot(nominal, seed=4)
cal = pincal.calibrate(pincal.simulate(real, pincal.CampaignPlan(points=24), seed=5).measurements, nominal)
with tempfile.TemporaryDirectory() as folder:
    urdf = Path(folder) / "calibrated.urdf"
    pincal.write_calibrated_urdf(cal, urdf)
    show_side_by_side(nominal, urdf, calibration=cal, offset=0.6, html=out)
print(f"wrote {out}")
