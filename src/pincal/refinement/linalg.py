"""The refinement's small dense linear algebra: Jacobi scaling, and QR with column pivoting in
numpy (the rank test without importing SciPy).

``scipy.linalg.qr(a, pivoting=True)`` costs about 0.2 s to import (``scipy.linalg``
pulls in ``numpy.testing`` and much else), more than the whole calibration of
a small campaign; the refinement needs it only on its (p, p) information
matrix, p about 30. This is the same algorithm as LAPACK's ``dgeqp3``
(Businger–Golub): at each step the remaining column of largest norm is
swapped in front and reduced by a Householder reflection; the norms of the
remaining columns are recomputed, not downdated.
"""

from __future__ import annotations

import numpy as np

__all__ = ["jacobi_scaled", "pivoted_qr"]


def pivoted_qr(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R and the column order of ``a P = Q R`` (economic), as ``scipy.linalg.qr(a, pivoting=True,
    mode="economic")[1:]``.

    Args:
        a: (m, p) matrix.

    Returns:
        (R (k, p) upper triangular, k = min(m, p), with ``|R[0, 0]| ≥ |R[1, 1]| ≥ …``;
        piv (p,) int, the columns of ``a`` in the order R holds them).
    """
    work = np.array(a, dtype=float, copy=True)
    m, p = work.shape
    k = min(m, p)
    piv = np.arange(p)
    for j in range(k):
        norms = np.einsum("ij,ij->j", work[j:, j:], work[j:, j:])
        best = j + int(np.argmax(norms))
        if best != j:
            work[:, [j, best]] = work[:, [best, j]]
            piv[[j, best]] = piv[[best, j]]
        column = work[j:, j]
        alpha = float(np.sqrt(norms[best - j]))
        if alpha == 0.0:
            continue
        if column[0] > 0:
            alpha = -alpha
        v = column.copy()
        v[0] -= alpha
        vv = float(v @ v)
        if vv > 0.0:
            trailing = work[j:, j + 1:]
            trailing -= np.outer(v, (2.0 / vv) * (v @ trailing))
        work[j, j] = alpha
        work[j + 1:, j] = 0.0
    return np.triu(work[:k]), piv


def jacobi_scaled(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jacobi scaling: (D⁻¹ A D⁻¹, D) with D = √diag(A) (1 where zero)."""
    d = np.sqrt(np.clip(np.diag(matrix), 0.0, None))
    d[d == 0] = 1.0
    return matrix / np.outer(d, d), d
