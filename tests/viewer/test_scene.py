"""The meshcat side-by-side view: scene content, poses against Pinocchio, layers and animation.

The scene is read back from the static page itself (its commands decoded),
so these tests check what a browser receives. Poses are checked against
Pinocchio's forward kinematics and joint Jacobians of the reloaded
calibrated URDF, not against the viewer's own arithmetic.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import pinocchio_axes, robot
from helpers.viewer import LAYERS, Q, decode_page, objects, transforms
from pincal import viewer
from pincal.errors import RobotModelError
from pincal.exports.urdf import MEASURED_POINT
from pincal.geometry.spatial import translation
from pincal.reports import colors
from pincal.robot.load import load_robot


@pytest.fixture(scope="module")
def static_view(kr5_case, tmp_path_factory):
    nominal, cal, path = kr5_case
    html = tmp_path_factory.mktemp("page") / "view.html"
    view = viewer.show_side_by_side(nominal, path, calibration=cal, q=Q, offset=0.7, html=html)
    return view, html


def test_page_holds_both_robots_and_every_layer(static_view):
    view, html = static_view
    page = html.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in page
    assert "http://" not in page.split("<script>")[0]  # nothing fetched from elsewhere
    assert set(view.layer_names) == LAYERS
    paths = objects(decode_page(page))
    tops = {p.split("/")[2] for p in paths}
    assert LAYERS <= tops
    nominal_meshes = [p for p in paths if p.startswith("/meshcat/nominal/visuals/")]
    calibrated_meshes = [p for p in paths if p.startswith("/meshcat/calibrated/visuals/")]
    assert len(nominal_meshes) == len(calibrated_meshes) == 7  # base_link and link_1..6
    for joint in robot("kr5").joint_names:
        for layer in ("points", "circles", "axes"):
            assert f"/meshcat/{layer}/{joint}" in paths
    assert "/meshcat/points/base" in paths
    assert {f"/meshcat/frames/frame_{k}" for k in range(1, 8)} <= set(paths)


def test_robots_are_coloured_stl_meshes(static_view):
    """Meshcat ignores colours on .dae meshes: both robots must be STL, each in its colour."""
    _, html = static_view
    objs = objects(decode_page(html.read_text(encoding="utf-8")))
    for root, rgba, rgb in (("nominal", viewer.NOMINAL_COLOR, colors.NOMINAL_COLOR),
                           ("calibrated", viewer.CALIBRATED_COLOR, colors.CALIBRATED_COLOR)):
        meshes = [o for p, o in objs.items() if p.startswith(f"/meshcat/{root}/visuals/")]
        for obj in meshes:
            assert all(g.get("format") == "stl" for g in obj["geometries"])
            (material,) = obj["materials"]
            assert material["color"] == rgb
            assert material.get("transparent", False) == (rgba[3] < 1)
            assert material.get("opacity", 1.0) == pytest.approx(rgba[3])
    assert viewer.NOMINAL_COLOR[3] < 1 and viewer.CALIBRATED_COLOR[3] == 1


def test_robots_and_layers_sit_where_pinocchio_puts_them(static_view, kr5_case):
    """Link meshes, axes and the measured-point frame at Q, against the reloaded URDFs."""
    view, html = static_view
    nominal, cal, path = kr5_case
    calibrated = load_robot(path)
    tf = transforms(decode_page(html.read_text(encoding="utf-8")))
    assert np.allclose(tf["/meshcat/nominal"], translation(0, 0.7, 0))

    for rob, root in ((nominal, "nominal"), (calibrated, "calibrated")):
        data = rob.model.createData()
        pin.framesForwardKinematics(rob.model, data, rob.full_configuration(Q))
        link = rob.model.getFrameId("link_6", pin.FrameType.BODY)
        shown = tf[f"/meshcat/{root}/visuals/link_6_0"]
        assert np.allclose(shown, data.oMf[link].homogeneous, atol=1e-12)

    # Axes layer: each segment lies on Pinocchio's joint axis of the calibrated model.
    directions, points = pinocchio_axes(calibrated, Q)
    for name, d, p, local in zip(cal.robot.joint_names, directions, points, cal.chain.axes):
        frame = tf[f"/meshcat/axes/{name}"]
        along = frame[:3, :3] @ local
        assert abs(abs(along @ d) - 1) < 1e-12
        assert np.linalg.norm(np.cross(frame[:3, 3] - p, d)) < 1e-9

    # The last DH frame is on the measured point, which the calibrated URDF carries as a frame.
    data = calibrated.model.createData()
    pin.framesForwardKinematics(calibrated.model, data, calibrated.full_configuration(Q))
    point = data.oMf[calibrated.model.getFrameId(MEASURED_POINT)].translation
    assert np.allclose(tf["/meshcat/frames/frame_7"][:3, 3], point, atol=1e-9)
    assert np.allclose(cal.predict(Q[None])[0], point, atol=1e-9)


def test_measured_points_are_drawn_in_the_base_frame(static_view, kr5_case):
    _, html = static_view
    _, cal, _ = kr5_case
    objs = objects(decode_page(html.read_text(encoding="utf-8")))
    geom = objs["/meshcat/points/joint_a2"]["geometries"][0]["data"]["attributes"]["position"]
    shown = np.frombuffer(geom["array"].data, dtype=np.float32).reshape(-1, 3)
    meas = cal.measurements
    q = meas.q[meas.sweep_rows(1)]
    assert shown.shape == (len(q), 3)
    # The calibration predicts its own sweep points to the noise (10 µm), float32 aside.
    assert np.abs(shown - cal.predict(q)).max() < 1e-4


def test_layers_switch_off_and_displays_move(kr5_case, tmp_path):
    nominal, cal, path = kr5_case
    view = viewer.show_side_by_side(nominal, path, calibration=cal, html=tmp_path / "v.html")
    for name in view.layer_names:
        view.set_layer_visible(name, False)
    view.set_layer_visible("points", True)
    with pytest.raises(ValueError, match="unknown layer"):
        view.set_layer_visible("nope", False)
    view.display(Q)
    with pytest.raises(ValueError, match="6 joint readings"):
        view.display(np.zeros(5))
    commands = decode_page(view.static_html())
    visible = {c["path"]: c["value"] for c in commands if c["type"] == "set_property" and c["property"] == "visible"}
    assert visible["/meshcat/points"] is True
    assert all(visible[f"/meshcat/{n}"] is False for n in LAYERS - {"points"})
    assert np.allclose(view.q, Q)


def test_animation_moves_robots_and_axes_together(kr5_case, tmp_path):
    nominal, cal, path = kr5_case
    view = viewer.show_side_by_side(nominal, path, calibration=cal, html=tmp_path / "v.html")
    qs = viewer.demo_motion(nominal, steps=10)
    assert qs.shape == (60, 6)
    assert np.all(qs >= nominal.lower) and np.all(qs <= nominal.upper)
    view.animate(qs, dt=0.05)
    (anim,) = [c for c in decode_page(view.static_html()) if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    for node in ("/meshcat/nominal/visuals/link_3_0", "/meshcat/calibrated/visuals/link_3_0",
                 "/meshcat/axes/joint_a3", "/meshcat/frames/frame_4"):
        tracks = {t["name"]: t for t in clips[node]["tracks"]}
        assert len(tracks[".position"]["keys"]) == len(qs)
        assert clips[node]["fps"] == pytest.approx(20)


def test_mismatched_chains_are_refused(kr5_case, tmp_path):
    nominal, _, _ = kr5_case
    with pytest.raises(RobotModelError, match="chain joints"):
        viewer.show_side_by_side(nominal, robot("ur5"), html=tmp_path / "v.html")
    assert not (tmp_path / "v.html").exists()
