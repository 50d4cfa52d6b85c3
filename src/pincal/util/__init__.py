"""Helpers every layer may use: distinct values and medians, work on every core, units, numbers as
written, the device noise model, atomic outputs."""

from .arrays import distinct, median, rows_by_value
from .noise import NOISE_KINDS, check_noise_kind, noise_sigma, sample_noise
from .numbers import format_number, yaml_number
from .output import atomic_file, check_writable, current_umask, staged_directory
from .parallel import Background, map_blocks, worker_count
from .units import ANGLE_UNITS, LENGTH_UNITS, NUMBER, parse_number, parse_units

__all__ = [
    "ANGLE_UNITS",
    "atomic_file",
    "Background",
    "check_noise_kind",
    "check_writable",
    "current_umask",
    "distinct",
    "format_number",
    "LENGTH_UNITS",
    "map_blocks",
    "median",
    "NOISE_KINDS",
    "noise_sigma",
    "NUMBER",
    "parse_number",
    "parse_units",
    "rows_by_value",
    "sample_noise",
    "staged_directory",
    "worker_count",
    "yaml_number",
]
