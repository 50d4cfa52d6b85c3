"""Corrected URDF: round trip through Pinocchio's URDF parser, and nothing else changed."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import pinocchio_points, robot
from lxml import etree

from pincal.simulation import truth_chain
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan, perturb_robot, random_configurations, simulate
from pincal.urdf import MEASURED_POINT, write_calibrated_urdf

ROBOTS = ["kr5", "ur5", "ur10", "panda"]


def _calibrate(name, noise, seed, lock=None):
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=seed)
    campaign = simulate(truth, CampaignPlan(noise=noise, lock=lock), seed=seed + 1)
    return nominal, truth, campaign, calibrate(campaign.measurements, nominal)


def _urdf_points(path, nominal, q):
    """(N, 3) measured_point of the written URDF, by Pinocchio's parser and FK."""
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    fid = model.getFrameId(MEASURED_POINT)
    idx = [model.joints[model.getJointId(n)].idx_q for n in nominal.joint_names]
    out = []
    for qi in q:
        full = pin.neutral(model)
        full[idx] = qi
        pin.framesForwardKinematics(model, data, full)
        out.append(data.oMf[fid].translation.copy())
    return np.array(out)


def _truth_in_base(truth, campaign, cal, q):
    base = truth_chain(truth, campaign.point_in_last, cal).base
    inv = np.linalg.inv(base)
    return pinocchio_points(truth, q, campaign.point_in_last) @ inv[:3, :3].T + inv[:3, 3]


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("locks", ["zero", "random"])
def test_round_trip_noise_free(tmp_path, name, locks):
    nominal = robot(name)
    lock = None if locks == "zero" else tuple(np.random.default_rng(7).uniform(nominal.lower, nominal.upper) * 0.7)
    nominal, truth, campaign, cal = _calibrate(name, 0.0, seed=11, lock=lock)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path)
    q = random_configurations(nominal, 1000, np.random.default_rng(12))
    err = np.linalg.norm(_urdf_points(path, nominal, q) - _truth_in_base(truth, campaign, cal, q), axis=1)
    assert err.max() < 1e-9


@pytest.mark.parametrize("name", ROBOTS)
def test_round_trip_noisy_far_better_than_nominal(tmp_path, name):
    nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=21)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path)
    q = random_configurations(nominal, 1000, np.random.default_rng(22))
    truth_pts = _truth_in_base(truth, campaign, cal, q)
    calibrated = np.linalg.norm(_urdf_points(path, nominal, q) - truth_pts, axis=1)
    nominal_err = np.linalg.norm(nominal.chain().points(q, cal.point_in_last) - truth_pts, axis=1)
    rms = lambda e: np.sqrt(np.mean(e**2))  # noqa: E731
    print(f"{name}: nominal RMS {rms(nominal_err) * 1e3:.3f} mm, calibrated RMS {rms(calibrated) * 1e3:.4f} mm")
    assert rms(calibrated) * 20 < rms(nominal_err)


def _elements(tree):
    """Every element as (path, attributes, text) — a comparable snapshot."""
    out = []
    for el in tree.iter():
        if isinstance(el, etree._Comment):
            out.append(("comment", el.text))
            continue
        out.append((tree.getpath(el), dict(el.attrib), (el.text or "").strip()))
    return out


@pytest.mark.parametrize("name", ROBOTS)
def test_only_chain_origins_and_measured_point_change(tmp_path, name):
    nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=31)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path)
    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    before = etree.parse(str(nominal.urdf_path), parser)
    after = etree.parse(str(path), parser)
    chain_origins = {
        before.getpath(j.find("origin")) for j in before.getroot().findall("joint")
        if j.get("name") in nominal.joint_names
    }
    old, new = _elements(before), _elements(after)
    # The new tree is the old one plus the measured_point link and joint at the end.
    added = new[len(old):]
    assert {a[0].rsplit("/", 1)[-1].split("[")[0] for a in added if a[0] != "comment"} == {"link", "joint", "parent", "child", "origin"}
    assert any(a[1].get("name") == MEASURED_POINT for a in added)
    changed = [o[0] for o, n in zip(old, new) if o != n]
    assert set(changed) == chain_origins
    # Chain joints keep their axes, limits, types; no <calibration> tag appears.
    assert after.getroot().findall(".//calibration") == before.getroot().findall(".//calibration")
    # Every written origin translation stays within 2 m.
    for joint in after.getroot().findall("joint"):
        origin = joint.find("origin")
        if origin is not None and origin.get("xyz"):
            assert np.linalg.norm([float(v) for v in origin.get("xyz").split()]) < 2.0


@pytest.mark.parametrize("name", ROBOTS)
def test_meshes_still_resolve(tmp_path, name):
    nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=41)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path)
    model = pin.buildModelFromUrdf(str(path))
    geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL, package_dirs=list(nominal.package_dirs))
    assert geom.ngeoms > 0
    for g in geom.geometryObjects:
        if g.meshPath:
            from pathlib import Path

            assert Path(g.meshPath).is_file(), g.meshPath


@pytest.mark.parametrize("name", ["kr5", "ur5"])
def test_near_parallel_pairs_stay_within_robot_size(name):
    """Realistic perturbations make the nominally parallel axes skew by ~0.1°:
    Hayati rows keep every parameter within the robot's size, and their
    accuracy matches the other rows'."""
    nominal = robot(name)
    size = np.abs(nominal.chain().placements[:, :3, 3]).sum()
    for seed in range(5):
        nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=50 + seed)
        p = cal.identified.params
        assert "hayati" in p.kind
        assert np.all(np.abs(p.b) < size) and np.all(np.abs(p.a) < size)
        ref = truth_chain(truth, campaign.point_in_last, cal).params
        hay = np.array([k == "hayati" for k in p.kind])
        dh_rows = np.array([k == "dh" for k in p.kind])
        err_h = np.abs(p.a - ref.a)[hay].max()
        err_d = np.abs(np.r_[p.a - ref.a, p.b - ref.b][np.r_[dh_rows, dh_rows]]).max()
        assert err_h < 3 * err_d + 1e-5
    # Classic DH on the same axes would put the common normal far away.
    from pincal.dh import extract_chain

    point = cal.identified.frames[-1][:3, 3]
    classic = extract_chain(list(cal.axes), cal.base_plane, point, ["dh"] * (nominal.n_joints - 1),
                            heading_angle=cal.nominal.heading_angle)
    assert np.abs(classic.params.b).max() > np.abs(p.b).max()


def test_identified_dh_of_kr5_are_the_papers():
    """The KR5 URDF's DH parameters are the paper's, up to sign conventions."""
    nominal, truth, campaign, cal = _calibrate("kr5", 0.0, seed=0)
    p = cal.nominal.params
    np.testing.assert_allclose(np.abs(p.b[[0, 3]]) * 1e3, [400, 620], atol=1e-9)
    np.testing.assert_allclose(np.abs(p.a[:3]) * 1e3, [180, 600, 120], atol=1e-9)
    np.testing.assert_allclose(np.abs(p.a[3:5]), 0, atol=1e-12)
    twist = np.rad2deg(np.abs(np.angle(np.exp(1j * p.alpha[:5]))))
    np.testing.assert_allclose(twist, [90, 0, 90, 90, 90], atol=1e-9)
