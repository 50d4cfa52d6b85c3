"""Rebuild the corpus of held-out files ``pincal validate`` must refuse (``tests/cli/test_validate_bad_input.py``).

    python tests/data/make_bad_heldout.py

writes ``bad_heldout/*.csv`` and ``bad_heldout/cases.json``: per file, the result it is given to
(``plain``: the result of ``good/kr5_sweeps.csv``, one unnamed target, no coupling, a measured
base plane; ``targets``: a simulated KR5 with three targets smr1..smr3 and the coupling
``joint_a3 += 1 * joint_a2``), the line the refusal names (``null``: the file as a whole) and what
it says. The rows are the good file's three pose rows (model angles, valid readings of the KR5).
Self-contained on purpose: the corpus must not change when pincal does.
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
GOOD = HERE / "good" / "kr5_sweeps.csv"
OUT = HERE / "bad_heldout"
NAMES = [f"joint_a{i}" for i in range(1, 7)]
UR = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
V2 = "# pincal-measurements v2"
COUPLING = "# coupling: joint_a3 += 1 * joint_a2"


def _header(names, target=False):
    return ",".join(["sweep", *(["target"] if target else []), *names, "x", "y", "z"])


def _poses() -> list[list[str]]:
    """The good file's pose rows, as cells."""
    return [line.split(",") for line in GOOD.read_text().splitlines() if line.startswith("pose,")]


def _base() -> list[str]:
    return [line for line in GOOD.read_text().splitlines() if line.startswith("base,")]


def _with_target(cells, name):
    return ",".join([cells[0], name, *cells[1:]])


def files() -> dict[str, tuple[list[str], str, int | None, str]]:
    """{file name: (lines, result, line named, what the refusal says)}."""
    poses = _poses()
    plain = [",".join(c) for c in poses]
    return {
        "other_robot.csv": ([V2, _header(UR), *plain], "plain", 2, "a file of another robot"),
        "other_joint_names.csv": ([V2, _header([n.replace("joint_a3", "joint_3") for n in NAMES]), *plain], "plain",
                                  2, "other joint names"),
        "unknown_target.csv": ([V2, _header(NAMES, True), *(_with_target(c, "smr1") for c in poses)], "plain", 3,
                               "one unnamed target"),
        "coupling_not_calibrated.csv": ([V2, COUPLING, _header(NAMES), *plain], "plain", 2,
                                        "not those the result"),
        "base_device.csv": ([V2, "# base: device", _header(NAMES), *plain], "plain", 2, "training's device frame"),
        "nothing_to_predict.csv": ([V2, _header(NAMES), *_base()], "plain", None, "nothing to predict"),
        "no_target_column.csv": ([V2, COUPLING, _header(NAMES), *plain], "targets", 3, "no target column"),
        "unknown_target_named.csv": ([V2, COUPLING, _header(NAMES, True), _with_target(poses[0], "smr1"),
                                      _with_target(poses[1], "smr7")], "targets", 5, "'smr7' is not one"),
        "missing_coupling.csv": ([V2, _header(NAMES, True), *(_with_target(c, "smr2") for c in poses)], "targets",
                                 None, "add '# coupling: joint_a3 += 1.0 * joint_a2'"),
    }


def main() -> None:
    OUT.mkdir(exist_ok=True)
    cases = {}
    for name, (lines, result, line, says) in files().items():
        (OUT / name).write_text("\n".join(lines) + "\n", encoding="utf-8")
        cases[name] = {"result": result, "line": line, "says": says}
    (OUT / "cases.json").write_text(json.dumps(cases, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
