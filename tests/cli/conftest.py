"""Fixtures of the command-line tests."""

from __future__ import annotations

import pytest

from pincal.cli import main


@pytest.fixture(scope="module")
def kr5_files(tmp_path_factory):
    """A simulated KR5 measurement file and its truth."""
    folder = tmp_path_factory.mktemp("kr5")
    meas = folder / "meas.csv"
    status = main(["simulate", "--robot", "kr5", "--out", str(meas), "--truth", str(folder / "truth"),
                   "--noise", "0.01", "--lock", "random", "--seed", "3"])
    assert status == 0
    return meas, folder / "truth"
