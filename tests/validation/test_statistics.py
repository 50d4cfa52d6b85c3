"""Position errors summed up (``pincal.validation.statistics``), against Python's own statistics."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest

from pincal.validation import error_statistics, model_errors


@pytest.mark.parametrize("n", [1, 2, 7, 100])
def test_the_figures_are_those_of_pythons_statistics_module(n):
    errors = np.random.default_rng(n).exponential(1e-4, n)
    s = error_statistics(errors)
    values = [float(v) for v in errors]
    assert s.n == n
    assert s.rms == pytest.approx(math.sqrt(statistics.fmean(v * v for v in values)), rel=1e-12)
    assert s.mean == pytest.approx(statistics.fmean(values), rel=1e-12)
    assert s.max == max(values)
    # The 95th percentile by linear interpolation between order statistics ("inclusive").
    p95 = statistics.quantiles(values, n=20, method="inclusive")[-1] if n > 1 else values[0]
    assert s.p95 == pytest.approx(p95, rel=1e-12)
    assert s.as_dict() == {"n": n, "rms_m": s.rms, "mean_m": s.mean, "p95_m": s.p95, "max_m": s.max}


def test_per_target_figures_are_those_of_each_targets_rows():
    rng = np.random.default_rng(3)
    errors, target = rng.uniform(0, 1e-3, 30), rng.integers(0, 2, 30)
    summed = model_errors(errors, target, ("a", "b", "c"))
    assert list(summed.per_target) == ["a", "b"]  # c has no row
    for t, name in enumerate("ab"):
        assert summed.per_target[name] == error_statistics(errors[target == t])
    assert summed.overall == error_statistics(errors)


@pytest.mark.parametrize("bad", [[], [np.nan], [-1e-3, 1e-3], [np.inf]])
def test_no_error_or_a_bad_one_is_refused(bad):
    with pytest.raises(ValueError, match="finite, non-negative"):
        error_statistics(np.array(bad, dtype=float))
