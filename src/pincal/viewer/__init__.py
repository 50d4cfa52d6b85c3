"""Nominal and calibrated robots side by side in one meshcat scene (meshcat imported lazily).

Modules: ``scene`` (the view and its layers), ``_meshes`` (geometry for
meshcat), ``_recorder`` (the self-contained page), ``_server`` (meshcat on
127.0.0.1 only, for local names only, ending with its parent).
"""

from ._server import LOCALHOST
from .scene import CALIBRATED_COLOR, NOMINAL_COLOR, SideBySide, demo_motion, show_side_by_side

__all__ = ["CALIBRATED_COLOR", "LOCALHOST", "NOMINAL_COLOR", "SideBySide", "demo_motion", "show_side_by_side"]
