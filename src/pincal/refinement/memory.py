"""The memory the joint refinement needs, and the chains refused for it before any work.

The refinement keeps its normal equations per group of rows (base, one per sweep, poses):
``information`` is (G, p, p) with G = n + 2 groups and p = 4n + 3T + 3 parameters (n joints,
T targets), and Levenberg–Marquardt holds two of them (the model and its trial step). That is
the peak: ``2 · 8 · (n + 2) · p²`` bytes, cubic in the chain length (113 KiB for a KR5, 1 GiB
at 160 joints, 239 GiB at 1000). Less, and smaller: the uncertainty's central differences
(2p + 1 models, each a chain of n DH frames) and the workspace sample's Jacobians (p, 3, 1000).

:func:`check_refinement_memory` refuses a chain whose refinement would need more than the
machine has: its total RAM (``os.sysconf``), or less where the process's cgroup says so
(``memory.max``); 16 GiB when neither can be read.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ChainTooLongError

__all__ = ["check_refinement_memory", "information_bytes", "memory_limit", "refinement_bytes"]

#: The limit when the system does not tell its memory [bytes].
DEFAULT_LIMIT = 16 * 1024**3
#: Configurations of the workspace sample the predictions use (``uncertainty``).
_WORKSPACE = 1000
_FLOAT = 8
#: The cgroup v2 memory limit of this process's group, when there is one.
_CGROUP_MAX = Path("/sys/fs/cgroup/memory.max")


def information_bytes(n_joints: int, n_targets: int = 1) -> int:
    """Size of one (G, p, p) information array of the refinement [bytes]."""
    p = 4 * n_joints + 3 * n_targets + 3
    return _FLOAT * (n_joints + 2) * p * p


def refinement_bytes(n_joints: int, n_targets: int = 1) -> int:
    """Memory the joint refinement of a chain of ``n_joints`` joints and ``n_targets`` targets
    needs at its peak [bytes] (module docstring)."""
    p = 4 * n_joints + 3 * n_targets + 3
    models = 2 * p + 1
    differences = models * ((5 * n_joints + 2) + 3 * 16 * n_joints)  # DH vectors, frames of every model
    workspace = 6 * p * _WORKSPACE                                     # point Jacobians and their images
    return 2 * information_bytes(n_joints, n_targets) + _FLOAT * (4 * p * p + differences + workspace)


def memory_limit() -> int:
    """The memory the refinement may use [bytes]: total RAM, or the cgroup's limit if lower."""
    try:
        limit = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError):
        limit = DEFAULT_LIMIT
    try:
        text = _CGROUP_MAX.read_text().strip()
    except OSError:
        text = "max"
    if text.isdigit():
        limit = min(limit, int(text))
    return int(limit) if limit > 0 else DEFAULT_LIMIT


def check_refinement_memory(n_joints: int, n_targets: int = 1, limit: int | None = None) -> None:
    """Refuse a chain whose refinement needs more memory than ``limit`` (default :func:`memory_limit`).

    Raises:
        ChainTooLongError: naming the chain length, the memory needed and the limit.
    """
    limit = memory_limit() if limit is None else int(limit)
    needed = refinement_bytes(n_joints, n_targets)
    if needed > limit:
        raise ChainTooLongError(n_joints, needed, limit)
