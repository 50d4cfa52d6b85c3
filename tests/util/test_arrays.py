"""``distinct``, ``median`` and ``rows_by_value`` give numpy's answers."""

from __future__ import annotations

import numpy as np
import pytest

from pincal.util.arrays import distinct, median, rows_by_value


@pytest.mark.parametrize("seed", range(4))
def test_distinct_and_median_are_numpys(seed):
    rng = np.random.default_rng(seed)
    for n in (0, 1, 2, 3, 10, 11, 1000):
        values = rng.normal(size=n)
        if n:
            assert median(values) == np.median(values)
            assert np.isnan(median(np.append(values, np.nan)))
        labels = rng.integers(-2, 6, (n, 2))
        np.testing.assert_array_equal(distinct(labels), np.unique(labels))
    assert np.isnan(median([]))
    for values in (rng.integers(-2, 5, 300), np.repeat(rng.permutation(6) - 1, rng.integers(1, 9, 6)),
                   np.zeros(0, dtype=int)):
        spans = rows_by_value(values, skip=-1)
        assert sorted(spans) == [v for v in distinct(values).tolist() if v != -1]
        for v, rows in spans.items():
            np.testing.assert_array_equal(np.arange(len(values))[rows], np.flatnonzero(values == v))
