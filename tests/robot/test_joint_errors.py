"""Joint error model: gravity torques against Pinocchio's potential energy, the inertia-free basis
against the real gravity, and the refusal of bad terms and payloads."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import robot
from pincal.robot.joint_errors import (
    JointErrorTerms,
    Payload,
    error_basis,
    gravity_torques,
    has_inertials,
    parse_joint_errors,
)

#: A payload point in the tip frame [m], and a point in the last joint frame (a measured point) [m].
TIP_POINT = (0.03, -0.02, 0.06)
MEASURED = np.array([0.04, 0.05, 0.12])


def _configurations(nominal, count: int, seed: int) -> np.ndarray:
    """(count, n) readings drawn in the limits (±π at most) [rad]."""
    rng = np.random.default_rng(seed)
    return rng.uniform(np.maximum(nominal.lower, -np.pi), np.minimum(nominal.upper, np.pi),
                       (count, nominal.n_joints))


def _potential(nominal, q: np.ndarray, mass: float, lever_of) -> float:
    """Potential energy [J] at readings ``q`` (n,): Pinocchio's of the URDF's inertials, plus a point
    ``mass`` [kg] at ``lever_of(data)`` (its world position, from the forward kinematics) [m]."""
    model, data = nominal.model, nominal.model.createData()
    full = nominal.full_configuration(q)
    energy = pin.computePotentialEnergy(model, data, full)
    if mass:
        pin.framesForwardKinematics(model, data, full)
        energy -= mass * float(model.gravity.linear @ lever_of(data))
    return energy


def _energy_gradient(nominal, q: np.ndarray, mass: float = 0.0, lever_of=None, h: float = 1e-6) -> np.ndarray:
    """(n,) ∂V/∂q by central differences [Nm]: the gravity torque of the oracle."""
    out = np.empty(nominal.n_joints)
    for j in range(nominal.n_joints):
        step = np.zeros(nominal.n_joints)
        step[j] = h
        up, down = _potential(nominal, q + step, mass, lever_of), _potential(nominal, q - step, mass, lever_of)
        out[j] = (up - down) / (2 * h)
    return out


@pytest.mark.parametrize("name", ["kr5", "ur5"])
@pytest.mark.parametrize("where", ["none", "tip point", "measured point"])
def test_gravity_torques_are_the_gradient_of_the_potential_energy(name, where):
    nominal = robot(name)
    last, tip = nominal.joint_ids[-1], nominal.tip_frame_id
    payload, point = {"none": (None, None), "tip point": (Payload(2.0, TIP_POINT), None),
                      "measured point": (Payload(2.0), MEASURED)}[where]

    def lever_of(data):  # the payload's world position [m]: the tip frame's point, or the joint frame's
        return data.oMf[tip].act(np.array(TIP_POINT)) if point is None else data.oMi[last].act(point)
    q = _configurations(nominal, 8, seed=1)
    torques = gravity_torques(nominal, q, payload, point)
    assert torques.shape == (8, nominal.n_joints)
    mass = 0.0 if payload is None else payload.mass
    oracle = np.array([_energy_gradient(nominal, row, mass, lever_of) for row in q])
    assert np.abs(torques - oracle).max() < 1e-6 * np.abs(oracle).max()
    if payload is not None:  # the payload is felt: 2 kg move the torques by up to ~2 kg · g · reach
        assert np.abs(torques - gravity_torques(nominal, q)).max() > 1.0


@pytest.mark.parametrize("name", ["kr5", "ur5"])
def test_the_inertia_free_basis_spans_the_real_gravity(name):
    """Each joint's inertia-free columns fit c_j τ_j (URDF inertials + a payload) at random
    configurations other than the basis's own, to rounding."""
    nominal = robot(name)
    basis = error_basis(nominal, JointErrorTerms("free"))
    assert basis.terms.compliance == "free" and {k[0] for k in basis.kinds} == {"gravity"}
    q = _configurations(nominal, 200, seed=9)
    values = basis.evaluate(q)
    compliance = np.array([0.0, 2e-5, 3e-5, 1.5e-5, 1e-5, 5e-6])  # [rad/Nm]
    target = compliance * gravity_torques(nominal, q, Payload(2.0, TIP_POINT))  # (N, n) [rad]
    owner = basis.owner
    for j in range(nominal.n_joints):
        cols = values[:, owner == j]
        if not cols.shape[1]:
            assert np.ptp(target[:, j]) < 1e-12  # a vertical first axis: no torque, no column
            continue
        coef = np.linalg.lstsq(cols, target[:, j], rcond=None)[0]
        residual = np.abs(cols @ coef - target[:, j]).max()
        assert residual < 1e-10 * max(np.abs(target[:, j]).max(), 1e-300), basis.robot.joint_names[j]
    # and the fit is not trivial: fewer columns than the 4 n per joint of the raw regressor
    assert np.bincount(owner, minlength=nominal.n_joints).max() < 4 * nominal.n_joints


def test_a_urdf_without_inertials_takes_the_free_form(random_chain):
    chain = random_chain(3)
    basis = error_basis(chain, JointErrorTerms("inertials", 1))
    assert basis.terms.compliance == "free"
    assert {k[0] for k in basis.kinds} == {"gravity", "harmonic sin", "harmonic cos"}
    assert any("gravity" in n for n in basis.names)
    with pytest.raises(ValueError, match="has no inertials"):
        error_basis(chain, JointErrorTerms("inertials"), Payload(1.0, TIP_POINT))


@pytest.mark.parametrize("text, cause", [
    ("compliance,gears", "unknown joint error term 'gears'"),
    ("compliance,compliance:free", "compliance given twice"),
    ("harmonics,harmonics:2", "harmonics given twice"),
    ("harmonics:9", "K not in 1..8"),
    ("harmonics:0", "K not in 1..8"),
])
def test_bad_joint_error_terms_are_refused_naming_the_cause(text, cause):
    with pytest.raises(ValueError, match=cause):
        parse_joint_errors(text)


def test_joint_error_terms_are_parsed():
    assert parse_joint_errors("auto") == "auto"
    assert parse_joint_errors("none").none
    assert parse_joint_errors("compliance, harmonics:3") == JointErrorTerms("inertials", 3)
    assert parse_joint_errors("compliance:free") == JointErrorTerms("free", 0)
    assert str(JointErrorTerms("inertials", 2)) == "compliance,harmonics:2"


@pytest.mark.parametrize("text, cause", [
    ("0", "mass must be a positive"),
    ("-2", "mass must be a positive"),
    ("nan", "mass must be a positive"),
    ("two", "is not KG or KG@X,Y,Z"),
    ("2@0.1,0.2", "point must be three finite numbers"),
    ("2@0.1,0.2,inf", "point must be three finite numbers"),
    ("2@a,b,c", "is not KG or KG@X,Y,Z"),
])
def test_bad_payloads_are_refused_naming_the_cause(text, cause):
    with pytest.raises(ValueError, match=cause):
        Payload.parse(text)


def test_payloads_are_parsed():
    assert Payload.parse("2.5") == Payload(2.5, None)
    assert Payload.parse("2@0.1,0,-0.05") == Payload(2.0, (0.1, 0.0, -0.05))


def test_a_payload_needs_compliance_on_the_urdf_inertials():
    nominal = robot("ur5")
    payload = Payload(2.0, TIP_POINT)
    for terms in (JointErrorTerms(None, 1), JointErrorTerms("free")):
        with pytest.raises(ValueError, match="--payload is used by compliance with the URDF's inertials"):
            error_basis(nominal, terms, payload)
    with pytest.raises(ValueError, match="needs the measured point"):
        error_basis(nominal, JointErrorTerms("inertials"), Payload(2.0))


def test_a_dh_table_robot_has_placeholder_inertials_not_inertials(tmp_path):
    """The URDF a DH table builds carries small placeholder masses (Pinocchio needs some): compliance on them
    would be a torque of nothing, so it takes the inertia-free form, even once that URDF file is gone."""
    from pincal.robot.dh_table import load_robot_from_dh

    table = tmp_path / "arm.csv"
    table.write_text("joint,d,theta,a,alpha\nj1,0.4,0,0.1,1.5707963\nj2,0,0,0.5,0\nj3,0,0,0.1,1.5707963\n")
    arm = load_robot_from_dh(table, out_urdf=tmp_path / "arm.urdf")
    assert any(arm.model.inertias[j].mass > 0 for j in arm.joint_ids)  # the placeholders
    (tmp_path / "arm.urdf").unlink()
    assert not has_inertials(arm)
    assert error_basis(arm, JointErrorTerms("inertials")).terms.compliance == "free"
