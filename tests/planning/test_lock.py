"""The default lock: zero readings when free, else the first free pose of the documented rule, said so
(an explicit --lock that touches stays an error: tests/planning/test_campaign.py).

The oracle of "on the floor" is independent of ``pincal.planning.collision``: the UR5's collision meshes
placed by Pinocchio from its URDF, their lowest vertex, and the measured point's ball.
"""

from __future__ import annotations

import csv
import functools

import numpy as np
import pinocchio as pin

from helpers import robot
from pincal.cli import main
from pincal.planning.lock import READY_TURNS_DEG, lock_candidates

FIXTURE = np.array([0.05, 0.03, 0.08])  # the default --fixture [m]
FIXTURE_RADIUS = 0.05  # the default --fixture-radius [m]
MARGIN = np.deg2rad(2.0)


@functools.cache
def _ur5_geometry() -> pin.GeometryModel:
    r = robot("ur5")
    return pin.buildGeomFromUrdf(r.model, str(r.urdf_path), pin.COLLISION, package_dirs=list(r.package_dirs))


def _lowest(q: np.ndarray) -> float:
    """Height [m] of the UR5's lowest point at readings ``q``: mesh vertices off the base, the fixture's ball."""
    r = robot("ur5")
    geom = _ur5_geometry()
    data, gdata = r.model.createData(), pin.GeometryData(geom)
    pin.forwardKinematics(r.model, data, r.full_configuration(q))
    pin.updateGeometryPlacements(r.model, data, geom, gdata)
    low = []
    for k, obj in enumerate(geom.geometryObjects):
        if obj.parentJoint == 0:
            continue  # the base link stands on the floor
        g = obj.geometry
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        local = g.vertices() if hasattr(g, "vertices") else corners * g.halfSide
        low.append(np.min(local @ gdata.oMg[k].rotation[2] + gdata.oMg[k].translation[2]))
    fixture = r.chain().points(q[None], r.tip_placement().act(FIXTURE))[0, 2] - FIXTURE_RADIUS
    return float(min(*low, fixture))


def test_ur5_plans_without_a_lock_about_the_first_free_ready_pose(tmp_path, capsys):
    joints = tmp_path / "J.csv"
    argv = ["plan", "--robot", "ur5", "--points", "8", "--check-step", "10", "--no-pose-table"]
    assert main([*argv, "--write-joints", str(joints)]) == 0
    out = capsys.readouterr().out
    ur5 = robot("ur5")
    candidates = lock_candidates(ur5, MARGIN)
    chosen = np.deg2rad([0.0, -30.0, 0.0, 0.0, 0.0, 0.0])
    rank = next(k for k, c in enumerate(candidates) if np.allclose(c, chosen))
    # The rule's order: zero readings, then joint 2 turned by +30 (down, into the floor), then -30.
    assert rank == 2 and np.allclose(candidates[1], np.deg2rad([0, READY_TURNS_DEG[0], 0, 0, 0, 0]))
    assert _lowest(candidates[0]) < 0 and _lowest(candidates[1]) < 0 < _lowest(chosen)
    first = out.splitlines()[0]
    assert first.startswith("lock: zero readings are not free (") and "touches pincal_floor" in first
    assert "planned about (0, -30, 0, 0, 0, 0) deg (shoulder_lift_joint -30 deg), candidate 2 of the default rule" \
        in first
    with open(joints, newline="") as f:
        rows = list(csv.reader(f))[1:]
    q = np.array([[float(v) for v in row[1:]] for row in rows])
    locked = np.array([[k for k in range(6) if ur5.joint_names[k] != row[0]] for row in rows])
    assert np.allclose(np.take_along_axis(q, locked, axis=1), chosen[locked])  # every sweep about that lock
    assert min(_lowest(qi) for qi in q) > 0

