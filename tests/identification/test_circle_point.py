"""Circle point identification against Pinocchio's truth (the oracle)."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import pinocchio_axes, pinocchio_points, robot
from pincal.geometry.circle import fit_circle
from pincal.identification.circle_point import identify
from pincal.simulation import CampaignPlan, perturb_robot, simulate, truth_chain


def _truth_base_points(truth, campaign, cal, q):
    """Pinocchio FK of the truth, in the truth's base frame (the documented convention)."""
    base = truth_chain(truth, campaign.point_in_last, cal).base
    pts = pinocchio_points(truth, q, campaign.point_in_last)
    inv = np.linalg.inv(base)
    return pts @ inv[:3, :3].T + inv[:3, 3]


def _compare_frames(cal, truth, campaign):
    """Max difference of the identified DH frames from the truth's, each in its own base frame."""
    ref = truth_chain(truth, campaign.point_in_last, cal)
    ours = np.linalg.inv(cal.identified.base) @ cal.identified.frames
    theirs = np.linalg.inv(ref.base) @ ref.frames
    return np.abs(ours[:, :3, 3] - theirs[:, :3, 3]).max(), np.abs(ours[:, :3, :3] - theirs[:, :3, :3]).max()


@pytest.mark.parametrize("method", ["algebraic", "geometric", "sweep"])
@pytest.mark.parametrize("locks", ["zero", "random"])
def test_noise_free_kr5_frames_equal_truth(method, locks):
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=3)
    lock = None if locks == "zero" else tuple(np.random.default_rng(4).uniform(nominal.lower, nominal.upper) * 0.8)
    campaign = simulate(truth, CampaignPlan(noise=0.0, lock=lock), seed=5)
    cal = identify(campaign.measurements, nominal, method=method)
    dp, dr = _compare_frames(cal, truth, campaign)
    assert dp < 1e-9 and dr < 1e-9
    q = np.random.default_rng(6).uniform(nominal.lower, nominal.upper, (200, 6))
    err = np.linalg.norm(cal.predict(q) - _truth_base_points(truth, campaign, cal, q), axis=1)
    assert err.max() < 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_noise_free_random_dh_chains(random_chain, seed):
    nominal = random_chain(seed)
    truth, _ = perturb_robot(nominal, seed=seed + 10)
    lock = tuple(np.random.default_rng(seed).uniform(-1, 1, nominal.n_joints))
    campaign = simulate(truth, CampaignPlan(noise=0.0, lock=lock, points=12), seed=seed)
    cal = identify(campaign.measurements, nominal)
    dp, dr = _compare_frames(cal, truth, campaign)
    assert dp < 1e-9 and dr < 1e-9
    # Every kind of consecutive pair occurs across these chains.
    assert set(cal.nominal.params.kind) >= {"dh", "point"}


def test_random_chains_cover_parallel_intersecting_skew(random_chain):
    from pincal.geometry.lines import Relation, relation

    seen = set()
    for seed in range(6):
        nominal = random_chain(seed)
        dirs, points = pinocchio_axes(nominal)
        from pincal.geometry.lines import Line

        lines = [Line.through(p, d) for p, d in zip(points, dirs)]
        seen |= {relation(u, v) for u, v in zip(lines[:-1], lines[1:])}
    assert {Relation.PARALLEL, Relation.INTERSECTING, Relation.SKEW} <= seen


@pytest.mark.parametrize("name", ["kr5", "ur5", "panda"])
def test_fitted_axes_agree_with_pinocchio_within_noise(name):
    """Each sweep's axis, against the truth's joint axis at the sweep's locks
    (Pinocchio's joint Jacobian), within a tolerance derived from the noise."""
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=1)
    noise = 1e-4
    sigma = noise / np.sqrt(3)
    lock = np.clip(np.full(nominal.n_joints, 0.3), nominal.lower, nominal.upper)
    campaign = simulate(truth, CampaignPlan(noise=noise, lock=tuple(lock)), seed=2)
    meas, pose = campaign.measurements, campaign.device_in_root
    dirs, points = pinocchio_axes(truth, lock)
    for j in range(nominal.n_joints):
        rows = meas.sweep_rows(j)
        q = meas.q[rows, j]
        fit = fit_circle(meas.points[rows], q, "sweep")
        # Truth axis in the device frame.
        d = pose[:3, :3].T @ dirs[j]
        p = pose[:3, :3].T @ (points[j] - pose[:3, 3])
        # Least-squares spread of the points about the centre fixes the tolerances.
        spread = np.sqrt(np.mean(np.sum((meas.points[rows] - fit.center) ** 2, axis=1)
                                 - (((meas.points[rows] - fit.center) @ fit.normal) ** 2)))
        n = len(rows)
        tilt_tol = 6 * sigma * np.sqrt(2) / (spread * np.sqrt(n))
        angle = np.arccos(np.clip(fit.normal @ d, -1, 1))
        assert angle < tilt_tol, (name, j, angle, tilt_tol)
        offset = np.linalg.norm(np.cross(fit.center - p, d))
        assert offset < 6 * sigma * np.sqrt(2 / n) + tilt_tol * 0.1, (name, j, offset)


def test_noise_scales_error():
    """Identification error grows with the noise, about linearly (an independent check that noise matters)."""
    nominal = robot("kr5")
    errs = []
    for noise in (1e-5, 1e-4):
        campaign = simulate(nominal, CampaignPlan(noise=noise), seed=8)
        cal = identify(campaign.measurements, nominal)
        dp, _ = _compare_frames(cal, nominal, campaign)
        errs.append(dp)
    assert 3 < errs[1] / errs[0] < 30


def test_heading_point_sets_base_heading():
    """With a measured reference point, the base x axis points at its projection on the base plane."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=3)
    campaign = simulate(truth, CampaignPlan(noise=0.0), seed=5)
    pose = campaign.device_in_root
    reference_root = np.array([1.5, 0.7, 0.2])
    reference = pose[:3, :3].T @ (reference_root - pose[:3, 3])
    cal = identify(campaign.measurements, nominal, heading_point=reference)
    base = cal.identified.base
    rel = reference - base[:3, 3]
    rel -= (rel @ base[:3, 2]) * base[:3, 2]
    np.testing.assert_allclose(base[:3, 0], rel / np.linalg.norm(rel), atol=1e-12)
    # The default heading differs from this one.
    default = identify(campaign.measurements, nominal)
    assert np.linalg.norm(default.identified.base[:3, 0] - base[:3, 0]) > 1e-3


@pytest.mark.parametrize("base_frame", ["plane", "device", "none"])
def test_many_chains_extracted_together_are_each_extracted_alone(base_frame):
    """``dh_frames_of`` on K models (the uncertainty's finite differences) gives what ``dh_frames``
    gives on each, for every base convention, and the DH frames rebuild the points (Pinocchio's)."""
    from pincal.geometry.lines import Line, Plane
    from pincal.identification.calibration import dh_frames, dh_frames_of

    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=8)
    campaign = simulate(truth, CampaignPlan(noise=0.0), seed=9)
    cal = identify(campaign.measurements, nominal)
    rng = np.random.default_rng(10)
    kinds = list(cal.identified.params.kind[:-1])
    models = []
    for _ in range(5):  # axes, plane and point moved a little, as a finite difference does
        dirs = np.array([a.direction for a in cal.axes]) + rng.normal(0, 1e-3, (6, 3))
        dirs /= np.linalg.norm(dirs, axis=1)[:, None]
        anchors = np.array([a.point for a in cal.axes]) + rng.normal(0, 1e-3, (6, 3))
        normal = cal.base_plane.normal + rng.normal(0, 1e-3, 3)
        normal /= np.linalg.norm(normal)
        models.append(([Line.through(c, d) for c, d in zip(anchors, dirs)], Plane(normal, cal.base_plane.offset),
                       cal.identified.frames[-1][:3, 3] + rng.normal(0, 1e-3, 3)))
    heading = None if base_frame != "plane" else cal.identified.frames[1][:3, 3] + 0.3 * cal.identified.frames[1][:3, 0]
    batch, roots = dh_frames_of(
        np.array([[a.direction for a in m[0]] for m in models]), np.array([[a.moment for a in m[0]] for m in models]),
        np.array([m[1].normal for m in models]), np.array([m[1].offset for m in models]),
        np.array([m[2] for m in models]), kinds, base_frame, cal.nominal, heading)
    for k, (axes, plane, point) in enumerate(models):
        alone, root = dh_frames(axes, plane, point, kinds, base_frame, cal.nominal, heading)
        together = batch.chain(k, kinds)
        np.testing.assert_allclose(together.frames, alone.frames, rtol=0, atol=1e-14)
        np.testing.assert_allclose(roots[k], root, rtol=0, atol=1e-14)
        for field in ("b", "theta", "a", "alpha", "beta"):
            np.testing.assert_allclose(getattr(together.params, field), getattr(alone.params, field),
                                       rtol=0, atol=1e-13)
    # The identified chain's frames, walked by its own parameters, give Pinocchio's points.
    q = np.random.default_rng(11).uniform(nominal.lower, nominal.upper, (50, 6))
    err = np.linalg.norm(cal.predict(q) - _truth_base_points(truth, campaign, cal, q), axis=1)
    assert err.max() < 1e-9
