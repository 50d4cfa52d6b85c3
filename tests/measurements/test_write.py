"""Writing the measurement file: write -> read round trip, exact on every fast path; the writer's refusals."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import BACKENDS, numbers_by
from helpers.measurements import assert_same_rows, fast_path_only, read, simulated, slow_path_only
from pincal.measurements import write_measurements


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", [0, 1])
def test_round_trip_is_exact(tmp_path, seed, backend):
    meas = simulated(np.random.default_rng(seed))
    path = tmp_path / "m.csv"
    write_measurements(meas, path, comments=("written by a test",))
    with fast_path_only(), numbers_by(backend):
        back = read(path)
    np.testing.assert_array_equal(back.kind, meas.kind)
    np.testing.assert_array_equal(back.q, meas.q)
    np.testing.assert_array_equal(back.points, meas.points)
    # After the version line, 2 comments and the header:
    np.testing.assert_array_equal(back.source_lines, np.arange(len(meas)) + 5)
    assert back.comments == ("robot: kr5", "written by a test")
    assert back.source == str(path)
    with slow_path_only():
        assert_same_rows(read(path), back)


def test_writer_refuses_a_comment_with_a_line_break(tmp_path):
    with pytest.raises(ValueError, match="line break"):
        write_measurements(simulated(np.random.default_rng(0)), tmp_path / "m.csv", ("a\nb",))
