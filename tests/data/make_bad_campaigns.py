"""Rebuild the corpus of campaigns the reader accepts but the calibration must refuse (``bad_campaigns/``).

    python tests/data/make_bad_campaigns.py

Campaigns of poses alone of the repository's KR5 (``urdf/kr5_arc.urdf``, its Pinocchio forward
kinematics; no pincal code, so that the corpus does not change when pincal does), measured by a
device 2.5 m away, 10 µm Gaussian noise, pincal-measurements v2 in metres and radians. Each file's
expected refusal (the options, a word of the reason) is in ``cases.json``; the CLI tests
(``tests/cli/test_identify_campaigns.py``) run ``pincal identify FILE --robot kr5`` on each.

- ``poses_too_few.csv``: 8 configurations, one target: 24 coordinates for 27 parameters;
- ``poses_too_few_for_three_targets.csv``: 3 configurations of 3 targets: 27 coordinates for 33;
- ``poses_one_configuration.csv``: one configuration measured 30 times: every joint parked, no axis
  determined;
- ``poses_collinear_targets.csv`` with ``fixture_triangle.csv``: three targets on one line of the
  last link. The calibration is determined (each target alone determines it); the tip frame the
  fixture asks for is not (its rotation about that line): refused with ``--fixture`` only.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin

HERE = Path(__file__).resolve().parent
URDF = HERE.parents[1] / "src" / "pincal" / "urdf" / "kr5_arc.urdf"
NAMES = [f"joint_a{i}" for i in range(1, 7)]
#: Targets on the flange (link_6 frame) [m]: one line through the fixture point.
LINE = np.array([[0.05, 0.03, 0.08], [0.07, 0.03, 0.09], [0.09, 0.03, 0.10]])


def _device() -> pin.SE3:
    """The device in the robot's root frame: 2.5 m away, turned 30° about z and tilted 4°."""
    return pin.SE3(pin.utils.rotate("z", np.radians(30.0)) @ pin.utils.rotate("x", np.radians(4.0)),
                   np.array([2.5, -0.4, 0.6]))


def _points(q: np.ndarray, target_in_tip: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) the target seen by the device at readings ``q`` (N, 6), 10 µm noise."""
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    tip = model.getFrameId("link_6")
    idx = [model.joints[model.getJointId(n)].idx_q for n in NAMES]
    device_inv = _device().inverse()
    out = []
    for qi in q:
        full = pin.neutral(model)
        full[idx] = qi
        pin.framesForwardKinematics(model, data, full)
        out.append(device_inv.act(data.oMf[tip].act(target_in_tip)))
    return np.array(out) + rng.normal(0.0, 1e-5, (len(q), 3))


def _configurations(count: int, rng: np.random.Generator) -> np.ndarray:
    model = pin.buildModelFromUrdf(str(URDF))
    idx = [model.joints[model.getJointId(n)].idx_q for n in NAMES]
    lower, upper = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
    return np.round(rng.uniform(lower, upper, (count, 6)) * 0.8, 6)


def _file(q: np.ndarray, targets: np.ndarray, rng: np.random.Generator, note: str) -> str:
    named = len(targets) > 1
    header = ["sweep", *(["target"] if named else []), *NAMES, "x", "y", "z"]
    lines = ["# pincal-measurements v2", "# robot: kr5 (tests/data/make_bad_campaigns.py)", f"# {note}",
             ",".join(header)]
    points = [_points(q, t, rng) for t in targets]
    for k, qi in enumerate(q):
        for t in range(len(targets)):
            cells = ["pose", *([f"smr{t + 1}"] if named else []), *(f"{v:.6f}" for v in qi),
                     *(f"{v:.7f}" for v in points[t][k])]
            lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def files() -> dict[str, str]:
    rng = np.random.default_rng(2024)
    one = LINE[:1]
    return {
        "poses_too_few.csv": _file(_configurations(8, rng), one, rng, "8 configurations: too few"),
        "poses_too_few_for_three_targets.csv": _file(_configurations(3, rng), LINE, rng,
                                                     "3 configurations of 3 targets: too few"),
        "poses_one_configuration.csv": _file(np.repeat(_configurations(1, rng), 30, axis=0), one, rng,
                                             "one configuration measured 30 times"),
        "poses_collinear_targets.csv": _file(_configurations(60, rng), LINE, rng,
                                             "60 configurations, three targets on one line"),
        "fixture_triangle.csv": "# designed positions of the three targets on the flange\n# units: length=mm\n"
                                "target,x,y,z\nsmr1,50,30,80\nsmr2,70,30,90\nsmr3,60,50,90\n",
    }


#: file -> (extra options, a word the one-line refusal must hold)
CASES = {
    "poses_too_few.csv": ([], "8 configuration(s)"),
    "poses_too_few_for_three_targets.csv": ([], "33 parameters"),
    "poses_one_configuration.csv": ([], "all parked"),
    "poses_collinear_targets.csv": (["--fixture", "fixture_triangle.csv"], "lie on a line"),
}


def main() -> None:
    folder = HERE / "bad_campaigns"
    folder.mkdir(exist_ok=True)
    for name, text in files().items():
        (folder / name).write_text(text, encoding="utf-8")
    (folder / "cases.json").write_text(json.dumps(CASES, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
