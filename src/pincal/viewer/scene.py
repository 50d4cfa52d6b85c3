"""Nominal and calibrated robots side by side in one meshcat scene.

One ``pinocchio.visualize.MeshcatVisualizer`` per robot on a shared
``meshcat.Visualizer``, under the root nodes ``nominal`` and ``calibrated``,
both at the same joint readings. With a ``Calibration``, four more layers
(top-level scene nodes, each switchable in meshcat's "Scene" panel or with
``SideBySide.set_layer_visible``), all in the identified base frame B, which
is the calibrated URDF's root:

- ``points``: the measured points, one child node per sweep and one for the
  base plane (``points/base``);
- ``circles``: the fitted circle of each sweep;
- ``axes``: the identified joint axes as line segments through the joint
  frames, moving with the readings;
- ``frames``: the DH frames 1..n+1 as small triads (red x, green y, blue z),
  moving with the readings (frame n+1 sits on the measured point).

Colours. Meshcat ignores material colours on COLLADA (``.dae``) meshes, so a
recoloured visual model would look the same for both robots. The view
therefore draws each robot's **collision geometry** (STL meshes or
primitives, which take colours): the nominal robot translucent blue
(``NOMINAL_COLOR``), the calibrated one orange (``CALIBRATED_COLOR``). A URDF
without collision geometry falls back to its visual geometry, with a
``PincalWarning``. Calibration differences are millimetres, so overlaid
robots look alike: ``offset`` [m] shifts the nominal robot along y to show
both apart.

Serving: a meshcat server in a child process, its web and ZeroMQ sockets
bound to 127.0.0.1 only (meshcat 0.3.2's own server binds its web port to
every interface), answering only requests addressed to 127.0.0.1 or
localhost (DNS rebinding gets 403), and ending with the process that started
it, however that ends (``_server``). With ``html=...`` no server runs at all: the scene is
recorded in memory and written as one self-contained page (three.js viewer
and meshes inlined, about 2 MB for the KR5).

meshcat is imported lazily; without it this module still imports, and the
functions that need it raise ``ImportError`` with the install command.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from ..geometry.spatial import perpendicular_basis, translation
from ..reports import colors
from ..robot.joint_errors import JointErrors
from ..robot.load import load_robot
from ..robot.model import Robot
from ._meshes import robot_geometry, visualizer_class
from ._recorder import SceneRecorder
from ._server import LocalServer, import_meshcat

if TYPE_CHECKING:
    from ..identification.calibration import Calibration

__all__ = ["CALIBRATED_COLOR", "NOMINAL_COLOR", "SideBySide", "demo_motion", "show_side_by_side"]

#: RGBA of the nominal robot: translucent blue.
NOMINAL_COLOR = colors.rgba(colors.NOMINAL_COLOR, 0.45)
#: RGBA of the calibrated robot: opaque orange.
CALIBRATED_COLOR = colors.rgba(colors.CALIBRATED_COLOR)

_ROBOT_LAYERS = ("nominal", "calibrated")
_CALIBRATION_LAYERS = ("points", "circles", "axes", "frames")


def _robot_size(robot: Robot) -> float:
    """Distance [m] from the root to the farthest joint frame at zero readings (at least 0.3)."""
    frames = robot.chain().joint_frames(np.zeros((1, robot.n_joints)))[0]
    return max(0.3, float(np.linalg.norm(frames[:, :3, 3], axis=1).max()))


def _circle_points(center: np.ndarray, normal: np.ndarray, radius: float, count: int = 96) -> np.ndarray:
    """(count, 3) points on a circle [m]."""
    u, v = perpendicular_basis(normal)
    t = 2 * np.pi * np.arange(count) / count
    return center + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)


# --- The view ----------------------------------------------------------------------------------


@dataclass(eq=False)
class SideBySide:
    """A meshcat scene with a nominal and a calibrated robot (see the module docstring).

    Attributes:
        viewer: The shared ``meshcat.Visualizer``.
        nominal: ``MeshcatVisualizer`` of the nominal robot (root node ``nominal``).
        calibrated: ``MeshcatVisualizer`` of the calibrated robot (root node ``calibrated``).
        nominal_robot, calibrated_robot: The two robots (same chain joints).
        calibration: The calibration drawn as layers, or ``None``.
        offset: Shift of the nominal robot along y [m].
        q: (n,) readings shown [rad].
        server: The local meshcat server, or ``None`` for a recorded (static) scene.
        joint_errors: The calibrated model's joint errors (``joint_errors.json``), or ``None``: the
            calibrated robot is shown at its model angles ``q + Δ(q)``, the nominal at the readings.
    """

    viewer: object
    nominal: object
    calibrated: object
    nominal_robot: Robot
    calibrated_robot: Robot
    calibration: Calibration | None
    offset: float
    q: np.ndarray
    server: LocalServer | None = None
    joint_errors: JointErrors | None = None

    @property
    def layer_names(self) -> tuple[str, ...]:
        """Top-level scene nodes the user can switch off."""
        return _ROBOT_LAYERS + (_CALIBRATION_LAYERS if self.calibration is not None else ())

    @property
    def url(self) -> str | None:
        """The web address of the live scene (127.0.0.1), or ``None`` if not served."""
        return None if self.server is None else self.server.web_url

    def set_layer_visible(self, name: str, visible: bool) -> None:
        """Show or hide one layer (``layer_names``)."""
        if name not in self.layer_names:
            raise ValueError(f"unknown layer {name!r}; layers: {', '.join(self.layer_names)}")
        self.viewer[name].set_property("visible", bool(visible))

    def _check_q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        n = self.nominal_robot.n_joints
        if q.shape != (n,):
            raise ValueError(f"expected {n} joint readings, got an array of shape {q.shape}")
        return q

    def _moving_transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Scene path -> (4, 4) transform of every node that moves with the readings."""
        out: dict[str, np.ndarray] = {}
        angles = q if self.joint_errors is None else self.joint_errors.model_angles(q)[0]
        for viz, robot, at in ((self.nominal, self.nominal_robot, q), (self.calibrated, self.calibrated_robot, angles)):
            pin.forwardKinematics(viz.model, viz.data, robot.full_configuration(at))
            pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
            for k, obj in enumerate(viz.visual_model.geometryObjects):
                transform = viz.visual_data.oMg[k].homogeneous.copy()
                transform[:3, :3] = transform[:3, :3] * np.asarray(obj.meshScale)[None, :]
                out[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)] = transform
        cal = self.calibration
        if cal is not None:
            q = cal.model_angles(q)[0]
            joint_frames = cal.chain.joint_frames(q[None])[0]
            for name, frame in zip(cal.robot.joint_names, joint_frames):
                out[f"axes/{name}"] = frame
            for k, frame in enumerate(cal.identified.params.transforms(q), start=1):
                out[f"frames/frame_{k}"] = frame
        return out

    def display(self, q) -> None:
        """Put both robots (and the axes and DH frames) at readings ``q`` (n,) [rad]."""
        self.q = self._check_q(q)
        for path, transform in self._moving_transforms(self.q).items():
            self.viewer[path].set_transform(transform)

    def animate(self, qs, dt: float = 1 / 30, repetitions: int = 1) -> None:
        """Play readings ``qs`` (N, n) [rad], ``dt`` [s] apart, as a meshcat animation.

        The animation is part of the scene: the live page and the static
        page both play it, with meshcat's play / pause / time controls.
        The still pose stays that of the last ``display``.
        """
        from meshcat.animation import Animation

        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        for q in qs:
            self._check_q(q)
        fps = 1.0 / dt
        anim = Animation(default_framerate=fps)
        for i, q in enumerate(qs):
            with anim.at_frame(self.viewer, i) as frame:
                for path, transform in self._moving_transforms(q).items():
                    scale = np.linalg.norm(transform[:3, :3], axis=0)
                    unscaled = transform.copy()
                    unscaled[:3, :3] /= scale[None, :]
                    frame[path].set_transform(unscaled)
                    if not np.allclose(scale, 1.0):
                        frame[path].set_property("scale", "vector3", list(scale))
        self.viewer.set_animation(anim, play=True, repetitions=repetitions)

    def static_html(self) -> str:
        """The scene as one self-contained HTML page (viewer and meshes inlined)."""
        return self.viewer.static_html()

    def save_html(self, path: str | Path) -> Path:
        """Write ``static_html()`` to ``path``; returns the path."""
        path = Path(path)
        path.write_text(self.static_html(), encoding="utf-8")
        return path

    def jupyter_cell(self, height: int = 480):
        """An ``IPython.display.HTML`` iframe holding the static page (no server needed)."""
        from IPython.display import HTML

        page = self.static_html().replace("&", "&amp;").replace('"', "&quot;")
        return HTML(
            f'<div style="height: {height}px; width: 100%; resize: both; overflow: hidden">'
            f'<iframe srcdoc="{page}" style="width: 100%; height: 100%; border: none"></iframe></div>'
        )

    def close(self) -> None:
        """Stop the meshcat server, if one runs."""
        if self.server is not None:
            self.server.close()


def _point_cloud(points: np.ndarray, color: int, size: float):
    """Meshcat points (N, 3) [m] of one colour (meshcat colours points per vertex)."""
    import meshcat.geometry as mg

    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], dtype=np.float32) / 255
    colors = np.tile(rgb[:, None], (1, len(points)))
    return mg.Points(mg.PointsGeometry(points.T.astype(np.float32), colors), mg.PointsMaterial(size=size))


def _draw_calibration(viewer, cal: Calibration) -> None:
    import meshcat.geometry as mg

    to_base = np.linalg.inv(cal.base_in_device)

    def in_base(points: np.ndarray) -> np.ndarray:
        return points @ to_base[:3, :3].T + to_base[:3, 3]

    meas = cal.measurements
    names = cal.robot.joint_names
    reach = float(np.ptp(in_base(meas.points), axis=0).max())
    point_size = max(0.004, 0.006 * reach)
    for k, (name, _, rows, circle) in enumerate(cal.circles()):
        color = colors.SWEEP_COLORS[k % len(colors.SWEEP_COLORS)]
        name = name.replace(" ", "_")
        points = in_base(meas.points[rows])
        viewer[f"points/{name}"].set_object(_point_cloud(points, color, point_size))
        ring = _circle_points(to_base[:3, :3] @ circle.center + to_base[:3, 3],
                              to_base[:3, :3] @ circle.normal, circle.radius)
        viewer[f"circles/{name}"].set_object(
            mg.LineLoop(mg.PointsGeometry(ring.T.astype(np.float32)), mg.LineBasicMaterial(color=color))
        )
    base_points = in_base(meas.points[meas.base_rows()])
    if len(base_points):
        viewer["points/base"].set_object(_point_cloud(base_points, colors.BASE_COLOR, point_size))
    half = 0.25 * max(reach, 0.4)
    for name, axis in zip(names, cal.chain.axes):
        segment = np.array([-half * axis, half * axis], dtype=np.float32)
        viewer[f"axes/{name}"].set_object(
            mg.LineSegments(mg.PointsGeometry(segment.T), mg.LineBasicMaterial(color=colors.AXIS_COLOR))
        )
    for k in range(1, len(names) + 2):
        viewer[f"frames/frame_{k}"].set_object(mg.triad(0.08 * max(reach, 0.5)))


def show_side_by_side(
    nominal_urdf: str | Path | Robot,
    calibrated_urdf: str | Path | Robot,
    package_dirs: Sequence[str] | None = None,
    calibration: Calibration | None = None,
    q: Sequence[float] | None = None,
    offset: float = 0.0,
    html: str | Path | None = None,
    open: bool = False,
    joint_errors: JointErrors | None = None,
) -> SideBySide:
    """Both robots in one meshcat scene.

    Args:
        nominal_urdf: The nominal robot: a URDF path, a robot name or a ``Robot``.
        calibrated_urdf: The calibrated robot (e.g. ``urdf.write_calibrated_urdf``'s
            output), with the same chain joints (a path: its chain ends at the
            nominal robot's tip link).
        package_dirs: Folders where ``package://`` mesh URIs resolve, searched
            before each robot's own (``Robot.package_dirs``).
        calibration: Draw its measured points, circles, axes and DH frames.
        q: (n,) readings to show [rad]; default zero (clipped into the limits).
        offset: Shift of the nominal robot along y [m]; 0 overlays the robots.
        html: Record the scene and write it as a static page to this path;
            no server is started. ``None``: serve it on 127.0.0.1.
        open: Open the live page in a web browser (serving only).
        joint_errors: The calibrated robot's joint errors (``exports.read_joint_errors``): it is shown at
            its model angles.

    Raises:
        RobotModelError: unreadable URDF, missing meshes, different chains.
        ImportError: meshcat is not installed (with the install command).
    """
    import_meshcat()  # fail early, with the install command
    nominal_robot = nominal_urdf if isinstance(nominal_urdf, Robot) else load_robot(nominal_urdf)
    calibrated_robot = (calibrated_urdf if isinstance(calibrated_urdf, Robot)
                        else load_robot(calibrated_urdf, tip=nominal_robot.tip_frame))
    if nominal_robot.joint_names != calibrated_robot.joint_names:
        raise RobotModelError(
            calibrated_robot.urdf_path,
            f"chain joints {list(calibrated_robot.joint_names)} differ from the nominal "
            f"robot's {list(nominal_robot.joint_names)}",
        )
    legend = _legend(offset, joint_errors is not None)
    server = LocalServer() if html is None else None
    try:
        view = _build(nominal_robot, calibrated_robot, package_dirs, calibration, q, offset, legend, server,
                      joint_errors)
    except BaseException:
        if server is not None:
            server.close()
        raise
    if html is not None:
        view.save_html(html)
    elif open:
        view.viewer.open()
    return view


def _legend(offset: float, joint_errors: bool) -> str:
    """The page's legend: which robot is which, the shift, the model angles of a calibration with joint errors."""
    return (
        f'<b style="color:{colors.hex_color(colors.NOMINAL_COLOR)}">nominal</b> (translucent) vs '
        f'<b style="color:{colors.hex_color(colors.CALIBRATED_COLOR)}">calibrated</b>'
        + (" at its model angles (joint errors)" if joint_errors else "")
        + (f" &middot; nominal shifted {offset:+.3g} m along y" if offset else "")
        + " &middot; collision meshes"
    )


def _build(nominal_robot, calibrated_robot, package_dirs, calibration, q, offset, legend, server,
           joint_errors=None) -> SideBySide:
    """The scene of ``show_side_by_side`` on a recording window (forwarding to ``server`` if any)."""
    meshcat = import_meshcat()
    visualizer = visualizer_class()
    window = SceneRecorder(None if server is None else server.window, legend=legend)
    viewer = meshcat.Visualizer(window=window)
    viewer["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    viewer["/Background"].set_property("bottom_color", [0.85, 0.87, 0.9])

    vizs = []
    for robot, root, color in (
        (nominal_robot, "nominal", NOMINAL_COLOR),
        (calibrated_robot, "calibrated", CALIBRATED_COLOR),
    ):
        dirs = [*(package_dirs or ()), *robot.package_dirs]
        geom = robot_geometry(robot, dirs)
        viz = visualizer(robot.model, None, geom)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # e.g. "no get_image" checks
            viz.initViewer(viewer=viewer)
        viz.loadViewerModel(rootNodeName=root, visual_color=list(color), collision_color=list(color))
        vizs.append(viz)
    viewer["nominal"].set_transform(translation(0.0, offset, 0.0))
    if calibration is not None:
        _draw_calibration(viewer, calibration)

    # Camera: both robots in view, from the front-left and a little above.
    size = _robot_size(nominal_robot)
    target = np.array([0.0, offset / 2, 0.4 * size])
    eye = target + (1.0 * size + 0.6 * abs(offset)) * np.array([1.0, -0.9, 0.55])
    viewer["/Cameras/default"].set_transform(translation(*target))
    # The camera's position is in three.js axes (y up) relative to its node.
    rel = eye - target
    viewer["/Cameras/default/rotated/<object>"].set_property("position", [rel[0], rel[2], -rel[1]])

    if q is None:
        q0 = np.clip(np.zeros(nominal_robot.n_joints), nominal_robot.lower, nominal_robot.upper)
    else:
        q0 = np.asarray(q, dtype=float)
    view = SideBySide(viewer, vizs[0], vizs[1], nominal_robot, calibrated_robot, calibration,
                      float(offset), q0, server, joint_errors)
    view.display(q0)
    return view


def demo_motion(robot: Robot, steps: int = 60) -> np.ndarray:
    """(n·steps, n) readings [rad]: each joint in turn swings over half its range and back."""
    n = robot.n_joints
    mid = np.clip(np.zeros(n), robot.lower, robot.upper)
    amplitude = 0.25 * np.minimum(robot.upper - robot.lower, 2 * np.pi)
    s = np.sin(np.linspace(0, 2 * np.pi, steps, endpoint=False))
    out = []
    for j in range(n):
        q = np.tile(mid, (steps, 1))
        q[:, j] = np.clip(mid[j] + amplitude[j] * s, robot.lower[j], robot.upper[j])
        out.append(q)
    return np.vstack(out)
