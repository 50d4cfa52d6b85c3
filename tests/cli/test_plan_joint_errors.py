"""``pincal plan --joint-errors --payload``: the larger model planned for, refusals in one line."""

from __future__ import annotations

import pytest

from pincal.cli import main

PLAN = ["plan", "--robot", "kr5", "--points", "12", "--base-points", "12"]


@pytest.mark.parametrize("extra, words", [
    (["--joint-errors", "bogus"], "unknown joint error term"),
    (["--joint-errors", "compliance", "--payload", "-1"], "--payload"),
    (["--joint-errors", "auto"], "a plan has no data"),
    (["--payload", "2"], "--payload"),
])
def test_bad_joint_error_options_are_one_line_and_write_nothing(tmp_path, capsys, extra, words):
    joints = tmp_path / "joints.csv"
    assert main([*PLAN, *extra, "--write-joints", str(joints)]) == 2
    out, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1 and words in err
    assert out == "" and not joints.exists()


def test_default_output_has_no_joint_error_lines(capsys):
    assert main(PLAN) == 0
    default = capsys.readouterr().out
    assert main([*PLAN, "--joint-errors", "none"]) == 0
    assert capsys.readouterr().out == default
    assert "joint error" not in default and "compliance" not in default


def test_compliance_plan_names_the_joints_whose_torque_barely_varies(capsys):
    assert main([*PLAN, "--joint-errors", "compliance", "--payload", "2", "--arc", "10"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("joint errors planned for: compliance, payload 2 kg at the measured point (5 coefficients)")
    line = next(t for t in out.splitlines() if t.startswith("torque varied too little"))
    assert "joint_a2" in line and " Nm over the rows" in line


def test_compliance_campaign_chooses_and_predicts_with_the_larger_model(tmp_path, capsys):
    joints = tmp_path / "joints.csv"
    args = [*PLAN, "--poses", "4", "--candidates", "40", "--no-pose-table", "--write-joints", str(joints)]
    assert main(args) == 0
    rigid = capsys.readouterr().out
    assert main([*args, "--joint-errors", "compliance", "--payload", "2", "--force"]) == 0
    out = capsys.readouterr().out
    assert joints.exists() and "predicted std of the joint error coefficients" in out

    def rms(text):
        line = next(t for t in text.splitlines() if t.startswith("predicted RMS error:"))
        return float(line.split()[3])

    assert rms(out) >= rms(rigid)
