"""The robots' geometry for meshcat: collision meshes (which take colours), STL normals repaired."""

from __future__ import annotations

import io
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import PincalWarning, RobotModelError
from ..robot.load import parse_urdf_xml
from ..robot.model import Robot
from ..robot.packages import absolute_mesh_uris


def robot_geometry(robot: Robot, package_dirs: Sequence[str]) -> pin.GeometryModel:
    """The robot's collision geometry (its visual geometry if it has none)."""
    dirs = [str(d) for d in package_dirs]
    # package:// resolved by pincal (same folders and ROS_PACKAGE_PATH), naming the missing package.
    xml = etree.tostring(absolute_mesh_uris(parse_urdf_xml(robot.urdf_path), dirs), encoding="unicode")
    try:
        geom = pin.buildGeomFromUrdfString(robot.model, xml, pin.GeometryType.COLLISION, package_dirs=dirs)
        if geom.ngeoms == 0:
            geom = pin.buildGeomFromUrdfString(robot.model, xml, pin.GeometryType.VISUAL, package_dirs=dirs)
            warnings.warn(
                f"{robot.urdf_path}: no collision geometry; showing the visual meshes, whose "
                "colours meshcat ignores if they are .dae files (use --offset to tell the robots apart)",
                PincalWarning, stacklevel=3,
            )
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(robot.urdf_path, f"cannot load its geometry: {exc}") from None
    return geom


_STL_FACET = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])


def _stl_with_normals(path: str | Path) -> bytes:
    """A binary STL's bytes with its facet normals computed where the file leaves them zero.

    three.js shades an STL by its facet normals; some exporters write zeros
    (the UR5's collision meshes), which meshcat draws black whatever the
    colour. ASCII STL and well-formed binaries come back unchanged.
    """
    raw = Path(path).read_bytes()
    if len(raw) < 84:
        return raw
    count = int.from_bytes(raw[80:84], "little")
    if len(raw) != 84 + _STL_FACET.itemsize * count:
        return raw  # ASCII
    facets = np.frombuffer(raw, dtype=_STL_FACET, count=count, offset=84).copy()
    missing = ~np.any(facets["normal"], axis=1)
    if not missing.any():
        return raw
    v = facets["vertices"][missing].astype(float)
    normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    facets["normal"][missing] = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    return raw[:84] + facets.tobytes()


def visualizer_class():
    """``MeshcatVisualizer`` drawing STL meshes with their facet normals (``_stl_with_normals``)."""
    from pinocchio.visualize import MeshcatVisualizer

    class Visualizer(MeshcatVisualizer):
        def loadMeshFromFile(self, geometry_object):
            if Path(geometry_object.meshPath).suffix.lower() == ".stl":
                import meshcat.geometry as mg

                return mg.StlMeshGeometry.from_stream(io.BytesIO(_stl_with_normals(geometry_object.meshPath)))
            return super().loadMeshFromFile(geometry_object)

    return Visualizer
