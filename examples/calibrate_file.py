"""Calibrate a robot from a measurement file and write the corrected URDF: the whole job.

    python examples/calibrate_file.py [MEAS.csv] [OUT_DIR]

Default: the KR5 measurement file in the test data, results in ./kr5_result.
"""

import sys
from pathlib import Path

import pincal
from pincal.reports.report import refinement_summary

here = Path(__file__).resolve().parent
path = Path(sys.argv[1]) if len(sys.argv) > 1 else here.parent / "tests" / "data" / "good" / "kr5_sweeps.csv"
out = Path(sys.argv[2]) if len(sys.argv) > 2 else Path("kr5_result")

robot = pincal.load_robot("kr5")                 # or load_robot("my_robot.urdf")
meas = pincal.read_measurements(path, robot)     # validated; SI units inside
cal = pincal.calibrate(meas, robot)              # outliers, circle point analysis, refinement
pincal.write_outputs(cal, out, force=True)       # dh.csv, report.json, calibrated.urdf; replaces
                                                 # a previous result, never a folder holding anything else
print(refinement_summary(cal.refinement))
print(f"wrote {out}/calibrated.urdf")
