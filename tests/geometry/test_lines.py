"""Property tests of the dual-vector line algebra."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st

from pincal.geometry.lines import Line, Plane, Relation, common_normal, dual_cross, dual_dot, relation

coord = st.floats(-2.0, 2.0, allow_nan=False)
vec = st.tuples(coord, coord, coord).map(np.array)
unit = vec.filter(lambda v: np.linalg.norm(v) > 0.1).map(lambda v: v / np.linalg.norm(v))
rotvec = st.tuples(*[st.floats(-3.0, 3.0)] * 3).map(np.array)


def _line(p, d):
    return Line.through(p, d)


def _motion(w, t):
    return pin.exp3(w), t


@settings(max_examples=200, deadline=None)
@given(vec, unit, vec, unit, rotvec, vec)
def test_dual_products_invariant_under_rigid_motion(p1, d1, p2, d2, w, t):
    u, v = _line(p1, d1), _line(p2, d2)
    rot, tr = _motion(w, t)
    u2, v2 = u.transformed(rot, tr), v.transformed(rot, tr)
    np.testing.assert_allclose(dual_dot(u2, v2), dual_dot(u, v), atol=1e-9)
    c_real, c_dual = dual_cross(u, v)
    c2_real, c2_dual = dual_cross(u2, v2)
    # The dual cross product is a line-like dual vector: it moves like one.
    np.testing.assert_allclose(c2_real, rot @ c_real, atol=1e-9)
    np.testing.assert_allclose(c2_dual, rot @ c_dual + np.cross(tr, rot @ c_real), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(vec, unit, vec, unit)
def test_dual_dot_gives_angle_and_distance(p1, d1, p2, d2):
    u, v = _line(p1, d1), _line(p2, d2)
    s = np.linalg.norm(np.cross(d1, d2))
    if s < 1e-3:
        return
    # Independent distance: minimise |p1 + t d1 - p2 - s d2| by least squares.
    a = np.column_stack([d1, -d2])
    ts, *_ = np.linalg.lstsq(a, p2 - p1, rcond=None)
    gap = p1 + ts[0] * d1 - (p2 + ts[1] * d2)
    real, dual = dual_dot(u, v)
    assert np.isclose(real, d1 @ d2)
    assert np.isclose(abs(dual), np.linalg.norm(gap) * s, atol=1e-9)
    foot, n, dist, angle = common_normal(u, v)
    assert np.isclose(abs(dist), np.linalg.norm(gap), atol=1e-9)
    assert np.isclose(np.cos(angle), d1 @ d2)
    assert u.distance_to(foot) < 1e-9
    assert v.distance_to(foot + dist * n) < 1e-9


@settings(max_examples=200, deadline=None)
@given(vec, unit, unit, st.floats(0.05, 1.0), unit)
def test_relation_three_cases(p, d1, d2, gap, side):
    if np.linalg.norm(np.cross(d1, d2)) < 0.05:
        return
    u = _line(p, d1)
    assert relation(u, _line(p + 0.7 * d1, d2)) is Relation.INTERSECTING
    n = np.cross(d1, d2)
    n /= np.linalg.norm(n)
    assert relation(u, _line(p + gap * n, d2)) is Relation.SKEW
    off = np.cross(d1, side)
    if np.linalg.norm(off) < 0.05:
        return
    off /= np.linalg.norm(off)
    assert relation(u, _line(p + gap * off, -d1)) is Relation.PARALLEL
    assert relation(u, _line(p + 0.3 * d1, d1)) is Relation.COINCIDENT


@settings(max_examples=200, deadline=None)
@given(vec, unit, unit, coord)
def test_line_meets_plane_eq7(p, d, n, offset):
    if abs(d @ n) < 0.05:
        return
    line, plane = _line(p, d), Plane(n, offset)
    x = line.meet_plane(plane)
    assert abs(n @ x - offset) < 1e-9
    assert line.distance_to(x) < 1e-9


def test_rotated_about_matches_pinocchio():
    axis = _line(np.array([0.3, -0.2, 0.5]), np.array([0.0, 1.0, 1.0]))
    line = _line(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    moved = line.rotated_about(axis, 0.7)
    m = pin.SE3(pin.exp3(axis.direction * 0.7), np.zeros(3))
    t = pin.SE3(np.eye(3), axis.point)
    motion = t * m * t.inverse()
    assert moved.distance_to(motion.act(line.point)) < 1e-12
    np.testing.assert_allclose(moved.direction, motion.rotation @ line.direction, atol=1e-12)


def test_moment_sign_matches_pinocchio_world_twist():
    """A revolute joint's world-frame twist (v, ω) carries v = p × ω: the moment, same sign."""
    from helpers import pinocchio_axes, robot

    r = robot("kr5")
    dirs, points = pinocchio_axes(r)
    model, data = r.model, r.model.createData()
    pin.computeJointJacobians(model, data, r.full_configuration(np.zeros(6)))
    jac = pin.getJointJacobian(model, data, r.joint_ids[-1], pin.ReferenceFrame.WORLD)
    for k, jid in enumerate(r.joint_ids):
        line = Line.through(points[k], dirs[k])
        np.testing.assert_allclose(jac[:3, model.joints[jid].idx_v], line.moment, atol=1e-12)
