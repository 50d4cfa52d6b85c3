"""The device noise model: uniform (± half-width, as in the paper) or Gaussian (σ), per coordinate."""

from __future__ import annotations

import numpy as np

__all__ = ["NOISE_KINDS", "check_noise_kind", "noise_sigma", "sample_noise"]

#: Device noise models: ``uniform`` (± half-width) or ``gaussian`` (σ).
NOISE_KINDS = ("uniform", "gaussian")


def check_noise_kind(kind: str) -> str:
    """``kind`` if it is one of ``NOISE_KINDS``; ValueError otherwise."""
    if kind not in NOISE_KINDS:
        raise ValueError(f"unknown noise kind {kind!r}; use one of {NOISE_KINDS}")
    return kind


def noise_sigma(noise: float, kind: str = "uniform") -> float:
    """σ per coordinate [m] of device noise ``noise`` [m]: a half-width
    (uniform, σ = noise/√3) or σ itself (gaussian)."""
    if check_noise_kind(kind) == "uniform":
        return float(noise) / np.sqrt(3.0)
    return float(noise)


def sample_noise(rng: np.random.Generator, shape: tuple[int, ...], noise: float, kind: str) -> np.ndarray:
    """Noise of ``shape`` [m]: uniform in ±``noise`` or Gaussian with σ = ``noise``."""
    if check_noise_kind(kind) == "uniform":
        return rng.uniform(-noise, noise, shape)
    return rng.normal(0.0, noise, shape)
