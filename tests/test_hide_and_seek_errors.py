"""Bad config and actions of hide-and-seek raise a ValueError that names the field and what is allowed
(v1's lock value 2, hold to unlock, is v0's error); the accepted forms of an action (lists, whole
floats, arrays) act alike."""

import math

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1

IDLE = np.array([1, 1, 1, 0, 0])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_hiders": 0}, r"n_hiders: must lie in \[1, "),
        ({"n_seekers": 0}, r"n_seekers: must lie in \[1, "),
        ({"n_hiders": 2.5}, r"n_hiders: must be an integer"),
        ({"n_boxes": -1}, r"n_boxes: must lie in \[0, "),
        ({"n_hiders": 5}, r"n_hiders: layout 'quadrant' has 4 'H' cells, so n_hiders must lie in \[1, 4\], got 5"),
        ({"n_boxes": 5}, r"n_boxes: layout 'quadrant' has 4 'B' cells"),
        ({"layout": ["H.S", "..."], "n_hiders": 1, "n_seekers": 1, "n_boxes": 5}, r"has 6 free cells, so at most 6"),
        ({"prep_fraction": 1.0}, r"prep_fraction: must lie in \[0, 1\)"),
        ({"prep_fraction": -0.1}, r"prep_fraction: must lie in \[0, 1\)"),
        ({"prep_fraction": math.nan}, r"prep_fraction: must be a number"),
        ({"prep_fraction": "0.4"}, r"prep_fraction: must be a number"),
        ({"layout": "nowhere"}, r"layout: unknown layout 'nowhere'; layouts are \['rooms', .*'quadrant'"),
        ({"layout": ["H.S", "..X"]}, r"layout: unknown cell character 'X'"),
        ({"max_cycles": 0}, r"max_cycles: must lie in \[1, "),
        ({"vision_half_angle": 4.0}, r"vision_half_angle: must lie in"),
        ({"vision_range": -1.0}, r"vision_range: must lie in"),
        ({"agent_radius": 0.5}, r"agent_radius: must lie in \(0, 0.5\)"),
        ({"box_size": 1.2}, r"box_size: must lie in \(0, 1\)"),
        ({"render_mode": "ansi"}, r"render_mode: must be None or one of \['rgb_array', 'human'\]"),
    ],
)
def test_bad_config_raises_a_clear_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        hide_and_seek_v0.parallel_env(**kwargs)


@pytest.fixture
def env():
    env = hide_and_seek_v0.parallel_env()
    env.reset(seed=0)
    return env


@pytest.mark.parametrize(
    "bad",
    [
        np.array([1, 1, 1, 0]),  # too short
        np.array([3, 1, 1, 0, 0]),  # drive out of range
        np.array([1, 1, 1, 2, 0]),  # grab out of range
        np.array([1, 1, 1, 0, -1]),
        np.array([1.5, 1, 1, 0, 0]),  # not an integer
        np.array([True, True, True, False, False]),
        "north",
        3,
        None,
        [[1, 1, 1, 0, 0]],
    ],
    ids=repr,
)
def test_malformed_action_raises(env, bad):
    actions = {a: IDLE for a in env.agents}
    actions["seeker_1"] = bad
    with pytest.raises(ValueError, match=r"actions\['seeker_1'\]: must be 5 integers in MultiDiscrete\(\[3, 3, 3, 2, 2\]\)"):
        env.step(actions)


def test_integral_lists_and_floats_are_accepted(env):
    actions = {a: IDLE for a in env.agents}
    actions["hider_0"] = [1, 1, 1, 0, 0]
    actions["hider_1"] = np.array([2.0, 1.0, 0.0, 0.0, 1.0])
    env.step(actions)


@pytest.mark.parametrize("action", [[1, 1, 1, 0, 3], "a", [1, 1, 1, 0], [1, 1, 1, 2, 0]])
def test_bad_actions_are_named(action):
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    env.reset(seed=0)
    with pytest.raises(ValueError) as error:
        env.step({"hider_0": action, "seeker_0": IDLE})
    assert str(error.value) == (f"actions['hider_0']: must be 5 integers in MultiDiscrete([3, 3, 3, 2, 3]) "
                                f"(drive x, drive y, turn, grab, lock), got {action!r}")


@pytest.mark.parametrize("bad", [np.array([1.5, 1, 1, 0, 0]), np.array([1, 1, 1, 0, 0, 0]), np.array([1, 1, 1, 0, 3])])
def test_arrays_for_every_agent_are_checked_too(bad):
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    env.reset(seed=0)
    with pytest.raises(ValueError) as error:
        env.step({"hider_0": bad, "seeker_0": bad.copy()})
    assert str(error.value).startswith("actions['hider_0']: must be 5 integers in MultiDiscrete([3, 3, 3, 2, 3])")


def test_v0_refuses_v1_s_unlock_value():
    env = hide_and_seek_v0.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    env.reset(seed=0)
    with pytest.raises(ValueError) as error:
        env.step({"hider_0": [1, 1, 1, 0, 2], "seeker_0": [1, 1, 1, 0, 0]})
    assert str(error.value) == ("actions['hider_0']: must be 5 integers in MultiDiscrete([3, 3, 3, 2, 2]) "
                                "(drive x, drive y, turn, grab, lock), got [1, 1, 1, 0, 2]")


def test_a_list_action_and_an_array_action_do_the_same():
    rows = []
    for make in (list, np.array):
        env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=0.0)
        env.reset(seed=3)
        obs, *_ = env.step({"hider_0": make([2, 0, 2, 0, 0]), "seeker_0": make([0, 2, 0, 0, 0])})
        rows.append(np.concatenate([obs["hider_0"], obs["seeker_0"]]))
    np.testing.assert_array_equal(rows[0], rows[1])


def test_v1_takes_the_unlock_value_as_a_list():
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    env.reset(seed=0)
    env.step({"hider_0": [1, 1, 1, 0, 2], "seeker_0": [1, 1, 1, 0, 0]})  # 2 (hold to unlock) is a v1 lock value
