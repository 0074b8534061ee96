"""The exported HTML in real headless Chromium: the arm is drawn, and it moves."""

import numpy as np
import pytest
from PIL import Image

from cyclic_arm.viz.browser import check_page, find_chromium, screenshot
from cyclic_arm.viz.html import animated_scene

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(find_chromium() is None,
                       reason="no chromium executable (Debian: apt-get install chromium; .ci/run installs it)"),
]

SIZE = (640, 480)


def _png(path):
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


def _changed(a, b, tol=24):
    """Pixels whose colour differs by more than ``tol`` in some channel."""
    return np.abs(a - b).max(axis=2) > tol


@pytest.fixture(scope="module")
def shots(tmp_path_factory, two_link_robot, short_run, two_link_scenario):
    """Screenshots at 1.0 s and 2.2 s of page time, and a background one (arm hidden)."""
    d = tmp_path_factory.mktemp("browser")
    scene = animated_scene(two_link_robot, short_run, repetitions=1)
    (d / "run.html").write_text(scene.html())
    scene.vis["cyclic_arm/arm"].set_property("visible", False)  # same page, arm hidden
    (d / "background.html").write_text(scene.html())
    return {
        "page": d / "run.html",
        "early": _png(screenshot(d / "run.html", d / "early.png", virtual_time_ms=1000, size=SIZE)),
        "late": _png(screenshot(d / "run.html", d / "late.png", virtual_time_ms=2200, size=SIZE)),
        "background": _png(screenshot(d / "background.html", d / "bg.png", virtual_time_ms=1000, size=SIZE)),
    }


def test_the_arm_is_drawn(shots):
    assert shots["early"].shape == (SIZE[1], SIZE[0], 3)
    for key in ("early", "late"):
        arm = _changed(shots[key], shots["background"])
        # the two links, joints and tip cover thousands of pixels at this size
        assert arm.sum() > 2000, f"{key}: only {arm.sum()} pixels differ from the background"


def test_the_animation_moves(shots):
    arm = _changed(shots["early"], shots["background"]) | _changed(shots["late"], shots["background"])
    rows, cols = np.nonzero(arm)
    region = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    moved = _changed(shots["early"][region], shots["late"][region])
    assert moved.sum() > 1000, f"only {moved.sum()} pixels of the arm's region changed between 1.0 s and 2.2 s"
    # outside the arm's region nothing but the arm moves: the corners stay the same
    corner = (slice(0, 40), slice(0, 40))
    assert _changed(shots["early"][corner], shots["late"][corner]).sum() == 0


def test_the_page_runs_without_an_uncaught_exception_or_a_console_error(shots):
    report = check_page(shots["page"], virtual_time_ms=2200, size=SIZE)
    assert report.ok, report.summary()
