"""The colours the figures and the meshcat view share: one definition each."""

from __future__ import annotations

__all__ = [
    "AXIS_COLOR",
    "BASE_COLOR",
    "CALIBRATED_COLOR",
    "NOMINAL_COLOR",
    "SWEEP_COLORS",
    "hex_color",
    "rgba",
]

#: The nominal robot: blue (0xRRGGBB).
NOMINAL_COLOR = 0x4D80FF
#: The calibrated robot: orange.
CALIBRATED_COLOR = 0xFF8000
#: One per sweep: tab10 without its blue, orange and brown, which would read as a robot.
SWEEP_COLORS = (0x2CA02C, 0xD62728, 0x9467BD, 0xE377C2, 0xBCBD22, 0x17BECF, 0x000000, 0x8C8C8C)
#: The base-plane points.
BASE_COLOR = 0x7F7F7F
#: The identified joint axes.
AXIS_COLOR = 0x202020


def hex_color(color: int) -> str:
    """``"#rrggbb"`` of a 0xRRGGBB colour (matplotlib, HTML)."""
    return f"#{color:06x}"


def rgba(color: int, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """(r, g, b, a) in [0, 1] of a 0xRRGGBB colour (Pinocchio's meshcat visualizer)."""
    return ((color >> 16 & 0xFF) / 255, (color >> 8 & 0xFF) / 255, (color & 0xFF) / 255, float(alpha))
