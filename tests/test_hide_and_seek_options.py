"""hide-and-seek's reset options: agents and boxes placed where asked, the curriculum's probability
set for the episode (and settable between episodes); unknown keys and bad options refused,
naming the option, the agent and what is allowed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1


def test_options_place_agents_and_boxes_and_set_the_curriculum():
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1)
    env.reset(seed=0, options={"agent_positions": {"seeker_0": (8.5, 9.5)}, "agent_headings": {"seeker_0": 1.0},
                               "box_positions": [[9.0, 3.0]], "box_angles": [0.5], "box_at_door_probability": 0.75,
                               "options": 1})  # PettingZoo's API-test probe, accepted and ignored
    np.testing.assert_allclose(env.agent_positions[1], [8.5, 9.5], atol=1e-9)
    np.testing.assert_allclose(env.agent_headings[1], 1.0)
    np.testing.assert_allclose(env.box_positions[0], [9.0, 3.0], atol=1e-9)
    np.testing.assert_allclose(env.box_angles[0], 0.5, atol=1e-9)
    assert env.box_at_door_probability == 0.75
    env.box_at_door_probability = 0.25
    assert env.box_at_door_probability == 0.25 and type(env.box_at_door_probability) is float
    with pytest.raises(ValueError) as error:
        env.box_at_door_probability = 1.5
    assert str(error.value) == "box_at_door_probability: must lie in [0.0, 1.0], got 1.5"


@pytest.mark.parametrize("options, message", [
    ("x", "options: must be a dict (or None), got str 'x'"),
    ({"box_at_door_probabilty": 0.5}, "options: 'box_at_door_probabilty' is not an option of this env; its options are "
     "['agent_positions', 'agent_headings', 'box_positions', 'box_angles', 'box_at_door_probability', 'hider_room_probability', "
     "'fort_bonus', 'box_door_distance', 'box_door_min_distance', 'door_shaping', 'hider_behind_box_probability', 'room_shaping']"),
    ({"agent_positions": 3}, "options['agent_positions']: must be a dict from agent name to a value, got 3"),
    ({"agent_headings": [0.0]}, "options['agent_headings']: must be a dict from agent name to a value, got [0.0]"),
    ({"agent_positions": {"nobody": (1, 1)}}, "options['agent_positions']: unknown agent 'nobody'; agents are ['hider_0', 'seeker_0']"),
    ({"agent_headings": {"nobody": 1.0}}, "options['agent_headings']: unknown agent 'nobody'; agents are ['hider_0', 'seeker_0']"),
    ({"agent_positions": {"hider_0": (1, np.nan)}}, "options['agent_positions']['hider_0']: must be a finite (x, y) pair, got (1, nan)"),
    ({"agent_headings": {"hider_0": "a"}}, "options['agent_headings']['hider_0']: must be a finite number, got 'a'"),
    ({"box_positions": [[1, 2, 3]]}, "options['box_positions']: must be finite numbers of shape (1, 2), got [[1, 2, 3]]"),
    ({"box_angles": [1, 2]}, "options['box_angles']: must be finite numbers of shape (1,), got [1, 2]"),
    ({"box_at_door_probability": 2}, "options['box_at_door_probability']: must lie in [0.0, 1.0], got 2"),
])
def test_bad_options_are_named(options, message):
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1)
    with pytest.raises(ValueError) as error:
        env.reset(seed=0, options=options)
    assert str(error.value) == message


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
