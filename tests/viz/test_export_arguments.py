"""Every argument of ``export_html``/``animated_scene``/``show`` is checked before anything is drawn or allocated.

A frame rate of 1e9 once asked for 22.4 GiB of frames; another robot than the results' gave a
raw Pinocchio error; negative repetitions and heights went into the page. Each is a ConfigError
naming the argument, and nothing is written.
"""

from __future__ import annotations

import tracemalloc

import pytest

import cyclic_arm as ca
from cyclic_arm.errors import ConfigError
from cyclic_arm.viz.html import InlineScene, animated_scene, export_html, show

BAD_OPTIONS = [
    ({"fps": 1e9}, "fps"),
    ({"fps": 1e300}, "fps"),
    ({"fps": 5000.0}, "fps"),
    ({"fps": 0.0}, "fps"),
    ({"fps": -30.0}, "fps"),
    ({"fps": float("nan")}, "fps"),
    ({"fps": float("inf")}, "fps"),
    ({"fps": "30"}, "fps"),
    ({"fps": True}, "fps"),
    ({"fps": 900.0, "cycles": [1, 2, 3, 4]}, "fps"),  # 4 x 2701 frames: over the frame limit
    ({"repetitions": -1}, "repetitions"),
    ({"repetitions": 0}, "repetitions"),
    ({"repetitions": 2.5}, "repetitions"),
    ({"repetitions": "3"}, "repetitions"),
    ({"repetitions": 10**9}, "repetitions"),
    ({"repetitions": float("inf")}, "repetitions"),
    ({"cycles": ["1"]}, "cycles"),
    ({"cycles": [1.5]}, "cycles"),
    ({"cycles": "1,2"}, "cycles"),
    ({"cycles": []}, "cycles"),
    ({"cycles": 3}, "cycles"),
    ({"cycles": [True]}, "cycles"),
    ({"ghosts": "yes"}, "ghosts"),
    ({"ghosts": 1}, "ghosts"),
]


@pytest.mark.parametrize(("options", "field"), BAD_OPTIONS, ids=[repr(o) for o, _ in BAD_OPTIONS])
@pytest.mark.hostile_api
def test_a_bad_option_is_refused_naming_it_and_nothing_is_written(tmp_path, two_link_robot, short_run, options, field):
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError) as err:
            export_html(two_link_robot, short_run, tmp_path / "run.html", **options)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert err.value.field == field, err.value
    assert peak < 50 * 1024**2  # refused before the frames are allocated
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def ur5_robot():
    return ca.load_robot("ur5")


@pytest.mark.hostile_api
def test_another_robot_than_the_results_is_refused(tmp_path, ur5_robot, short_run):
    with pytest.raises(ConfigError, match="not of 'ur5'") as err:
        export_html(ur5_robot, short_run, tmp_path / "run.html")
    assert err.value.field == "robot" and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("robot", ["two_link_paper", None, 3])
@pytest.mark.hostile_api
def test_a_robot_that_is_no_robot_is_refused(tmp_path, short_run, robot):
    with pytest.raises(ConfigError) as err:
        animated_scene(robot, short_run)
    assert err.value.field == "robot"


@pytest.mark.parametrize("res", [None, "results", {"robot": "two_link_paper"}])
@pytest.mark.hostile_api
def test_results_that_are_no_results_are_refused(two_link_robot, res):
    with pytest.raises(ConfigError) as err:
        animated_scene(two_link_robot, res)
    assert err.value.field == "results"


@pytest.mark.parametrize("height", [-5, 0, 2.5, "480", None, True, 10**9, float("nan")])
@pytest.mark.hostile_api
def test_a_bad_height_of_the_inline_scene_is_refused(two_link_robot, short_run, height):
    with pytest.raises(ConfigError) as err:
        InlineScene("<html></html>", height=height)
    assert err.value.field == "height"
    with pytest.raises(ConfigError) as err:
        show(two_link_robot, short_run, height=height)
    assert err.value.field == "height"


def test_the_frame_limit_leaves_room_for_every_cycle_of_the_default(two_link_robot, short_run):
    from cyclic_arm.viz.clips import MAX_FRAMES

    scene = animated_scene(two_link_robot, short_run, cycles=[1, 2, 3, 4], fps=30.0)
    assert scene.frames == 4 * 91 <= MAX_FRAMES
