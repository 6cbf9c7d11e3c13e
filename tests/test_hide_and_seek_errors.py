"""Bad input to hide_and_seek_v0 raises a ValueError that names the field and what is allowed."""

import math

import numpy as np
import pytest

from envs import hide_and_seek_v0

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
        ({"render_mode": "human"}, r"render_mode: must be None or one of \['rgb_array'\]"),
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


@pytest.mark.parametrize(
    "options, message",
    [
        ({"agent_positions": {"hider_7": (1.0, 1.0)}}, r"options\['agent_positions'\]: unknown agent 'hider_7'"),
        ({"agent_positions": {"hider_0": (1.0, math.inf)}}, r"options\['agent_positions'\]\['hider_0'\]: must be a finite \(x, y\) pair"),
        ({"agent_positions": [(1.0, 1.0)]}, r"options\['agent_positions'\]: must be a dict"),
        ({"agent_headings": {"seeker_0": "east"}}, r"options\['agent_headings'\]\['seeker_0'\]: must be a finite number"),
        ({"box_positions": [(1.0, 1.0)]}, r"options\['box_positions'\]: must be finite numbers of shape \(2, 2\)"),
        ({"box_angles": [0.0, 0.0, 0.0]}, r"options\['box_angles'\]: must be finite numbers of shape \(2,\)"),
    ],
)
def test_bad_reset_options_raise(options, message):
    env = hide_and_seek_v0.parallel_env()
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)
