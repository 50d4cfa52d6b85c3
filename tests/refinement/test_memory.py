"""The refinement's memory: the estimate is the size of the arrays a real fit allocates, and a chain
beyond the machine is refused before any work, naming its length, the memory and the limit."""

from __future__ import annotations

import pytest

from helpers import robot
from helpers.chains import chain_urdf
from pincal.cli import main
from pincal.errors import ChainTooLongError
from pincal.identification.circle_point import identify
from pincal.refinement import refine
from pincal.refinement.memory import check_refinement_memory, information_bytes, memory_limit, refinement_bytes
from pincal.simulation import CampaignPlan, perturb_robot, simulate


@pytest.mark.parametrize("name, targets", [("kr5", 1), ("ur5", 3)])
def test_the_estimate_is_what_a_fit_allocates(name, targets):
    nominal = robot(name)
    meas = simulate(perturb_robot(nominal, seed=1)[0], CampaignPlan(points=12, targets=targets), seed=2).measurements
    fit = refine(identify(meas, nominal), noise=1e-5).refinement.fit
    assert fit.information.nbytes == information_bytes(nominal.n_joints, targets)  # the oracle: the array itself
    assert refinement_bytes(nominal.n_joints, targets) > 2 * fit.information.nbytes


def test_a_chain_beyond_the_limit_is_refused_naming_length_memory_and_limit():
    check_refinement_memory(6, limit=1 << 30)  # a KR5 in a GiB
    with pytest.raises(ChainTooLongError) as err:
        check_refinement_memory(1000, limit=16 << 30)
    e = err.value
    assert (e.n_joints, e.limit) == (1000, 16 << 30) and e.needed == refinement_bytes(1000)
    assert information_bytes(1000) == 8 * 1002 * 4006**2  # one (1002, 4006, 4006) float array: 120 GiB
    assert "1000 joints" in str(e) and "243 GiB" in str(e) and "16 GiB of RAM" in str(e)
    assert 1 << 30 < memory_limit()


@pytest.mark.parametrize("command", [["identify", "MEAS", "--out", "OUT"], ["plan"]])
def test_the_cli_refuses_a_1000_joint_chain_before_reading_anything(command, tmp_path, capsys):
    """Before: identify allocated (1002, 4006, 4006) after 47 s and died of ``Unable to allocate 120. GiB``."""
    urdf = tmp_path / "long.urdf"
    urdf.write_text(chain_urdf(1000))
    meas = tmp_path / "meas.csv"
    meas.write_text("not read\n")
    args = [str(meas) if a == "MEAS" else str(tmp_path / "out") if a == "OUT" else a for a in command]
    assert main([*args, "--urdf", str(urdf), "--tip", "b0_l1000"]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert "error: a chain of 1000 joints: the joint refinement would need about" in line
    assert f"{memory_limit() / 1024**3:.3g} GiB of RAM (the limit)" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.urdf", "meas.csv"]
