"""The rank test: the refinement's pivoted QR against SciPy's."""

from __future__ import annotations

import numpy as np
import pytest

from pincal.refinement.linalg import pivoted_qr


def _information(rank: int, p: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    root = rng.standard_normal((rank, p)) * np.logspace(0, -3, p)
    return root.T @ root


@pytest.mark.parametrize("seed", range(6))
def test_pivoted_qr_matches_scipy(seed):
    from scipy.linalg import qr

    rng = np.random.default_rng(seed)
    for a in (rng.standard_normal((30, 30)), rng.standard_normal((40, 12)), rng.standard_normal((8, 15)),
              _information(30, 30, seed)):
        _, r_ref, piv_ref = qr(a, pivoting=True, mode="economic")
        r, piv = pivoted_qr(a)
        assert np.array_equal(piv, piv_ref)
        assert np.allclose(np.abs(r), np.abs(r_ref), rtol=0, atol=1e-12 * np.abs(r_ref).max())
        assert np.allclose(a[:, piv].T @ a[:, piv], r.T @ r, rtol=0, atol=1e-12 * np.abs(a).max() ** 2)


@pytest.mark.parametrize("seed", range(6))
def test_pivoted_qr_finds_the_rank_and_the_columns_scipy_leaves_out(seed):
    from scipy.linalg import qr

    info = _information(24, 30, seed)
    values, vectors = np.linalg.eigh(info)
    root = np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.T
    _, r_ref, piv_ref = qr(root, pivoting=True, mode="economic")
    r, piv = pivoted_qr(root)
    tol = 1e-7 * np.sqrt(values[-1])
    rank_ref, rank = int(np.sum(np.abs(np.diag(r_ref)) > tol)), int(np.sum(np.abs(np.diag(r)) > tol))
    assert rank == rank_ref == 24
    assert np.array_equal(np.sort(piv[rank:]), np.sort(piv_ref[rank_ref:]))
