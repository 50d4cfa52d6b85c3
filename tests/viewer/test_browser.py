"""A real browser draws the static page: both robots, each in its colour.

Headless Chromium (Debian's ``chromium``; ``.ci/run`` installs it) renders
the page with WebGL on SwiftShader and takes a screenshot; each robot's
colour must cover a real share of the pixels. Two controls show that the
pixel test tells the cases apart: the same page with the nominal robot
switched off, and with both switched off, fail it.

Without Chromium the test is skipped, unless the environment variable ``CI``
is set: then it fails, so CI cannot pass without the browser.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import rgb_to_hsv
from PIL import Image

from helpers import robot
from pincal import viewer
from pincal.exports.urdf import write_calibrated_urdf
from pincal.identification.circle_point import identify
from pincal.simulation import CampaignPlan, perturb_robot, simulate

#: Each robot's colour must cover at least this share of the screenshot.
MIN_SHARE = 0.005
WINDOW = (1280, 800)
CHROMIUM_FLAGS = (
    "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--no-first-run",
    "--disable-sync", "--hide-scrollbars", "--virtual-time-budget=10000",
)

#: A real browser: ``--quick`` leaves it out.
pytestmark = pytest.mark.browser


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def chromium() -> str:
    path = find_chromium()
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("CI is set but no chromium is installed: .ci/run should install Debian's chromium")
        pytest.skip("no chromium on PATH (apt-get install chromium); set CI=1 to make this a failure")
    return path


def screenshot(chromium: str, page: Path, out: Path, profile: Path) -> subprocess.Popen:
    """Start Chromium taking a screenshot of ``page`` into ``out`` (a fresh profile in ``profile``)."""
    profile.mkdir()
    return subprocess.Popen(
        [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
         f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--screenshot={out}", page.resolve().as_uri()],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=profile,
    )


def colour_shares(png: Path) -> tuple[float, float]:
    """(nominal, calibrated) share of pixels in the robots' colours.

    Calibrated: saturated orange (hue 15–45°). Nominal: its translucent blue
    over the light background (hue 200–240°, saturation ≥ 0.15); grey grid,
    black lines and the white background fall in neither.
    """
    with Image.open(png) as img:
        rgb = np.asarray(img.convert("RGB"), dtype=float) / 255
    hsv = rgb_to_hsv(rgb)
    hue, sat, val = hsv[..., 0] * 360, hsv[..., 1], hsv[..., 2]
    orange = (hue >= 15) & (hue <= 45) & (sat >= 0.5) & (val >= 0.3)
    blue = (hue >= 200) & (hue <= 240) & (sat >= 0.15) & (val >= 0.3)
    return float(blue.mean()), float(orange.mean())


def test_chromium_shows_both_robots(chromium, tmp_path):
    nominal = robot("kr5")
    real, _ = perturb_robot(nominal, seed=7)
    cal = identify(simulate(real, CampaignPlan(points=24), seed=8).measurements, nominal)
    urdf = tmp_path / "kr5_calibrated.urdf"
    write_calibrated_urdf(cal, urdf)
    q = np.deg2rad([0.0, -30.0, 30.0, 0.0, 40.0, 0.0])
    view = viewer.show_side_by_side(nominal, urdf, calibration=cal, q=q, offset=1.0, html=tmp_path / "both.html")
    pages = {"both": tmp_path / "both.html"}
    view.set_layer_visible("nominal", False)
    pages["calibrated only"] = view.save_html(tmp_path / "one.html")
    view.set_layer_visible("calibrated", False)
    pages["blank"] = view.save_html(tmp_path / "blank.html")

    shots = {name: tmp_path / f"{page.stem}.png" for name, page in pages.items()}
    procs = {
        name: screenshot(chromium, page, shots[name], tmp_path / f"profile-{page.stem}")
        for name, page in pages.items()
    }
    for name, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail(f"chromium took over 90 s on the {name!r} page")
        assert shots[name].is_file(), f"no screenshot of the {name!r} page: {err.decode()[-2000:]}"
        with Image.open(shots[name]) as img:
            assert img.size == WINDOW

    blue, orange = colour_shares(shots["both"])
    assert blue >= MIN_SHARE, f"nominal robot (blue) covers only {blue:.2%} of the screenshot"
    assert orange >= MIN_SHARE, f"calibrated robot (orange) covers only {orange:.2%} of the screenshot"

    blue, orange = colour_shares(shots["calibrated only"])
    assert orange >= MIN_SHARE and blue < MIN_SHARE / 5, (blue, orange)
    blue, orange = colour_shares(shots["blank"])
    assert blue < MIN_SHARE / 5 and orange < MIN_SHARE / 5, (blue, orange)
