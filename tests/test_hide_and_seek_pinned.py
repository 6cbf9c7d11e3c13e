"""Behaviour of hide_and_seek_v1 that the mutation benchmark (benchmarks/mutation.py) found unpinned:
rewards and infos through preparation and play, turning and diagonal drives, options and actions
refused with their messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.hide_and_seek.hide_and_seek import parallel_env

IDLE = np.array([1, 1, 1, 0, 0])

# quadrant (12 x 12): the hiders' room is the top left (walls along column 5 and row 5, one door each)


def duel(seeker_heading: float, prep_fraction: float = 0.25, max_cycles: int = 8):
    """One hider and one seeker in the room, 3 m apart on a row, the hider facing the seeker."""
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=prep_fraction, max_cycles=max_cycles)
    obs, infos = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (1.5, 1.5), "seeker_0": (4.5, 1.5)},
        "agent_headings": {"hider_0": 0.0, "seeker_0": seeker_heading},
    })
    return env, obs, infos


def test_preparation_pays_nothing_then_a_seen_hider_loses_a_point_a_step():
    env, _, infos = duel(math.pi)  # the seeker faces the hider
    expected_reset = {
        "team": "hider", "preparation": True, "hider_seen": True, "hidden_fraction": 0.0, "chase_share": 0.0,
        "play_steps": 0, "box_movement_prep": 0.0, "grabs": {"hider": 0, "seeker": 0}, "locks": {"hider": 0, "seeker": 0},
        "unlocks": {"hider": 0, "seeker": 0}, "locked_boxes": {"hider": 0, "seeker": 0}, "fort": False, "fort_now": False,
        "team_return": {"hider": 0.0, "seeker": 0.0}, "seen": True, "holding": -1, "out_of_play_area": False,
    }
    assert infos["hider_0"] == expected_reset
    assert infos["seeker_0"] == {**expected_reset, "team": "seeker"}
    for step in range(2):  # two preparation steps (0.25 of 8): nothing is paid
        _, rewards, terms, truncs, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
        assert rewards == {"hider_0": 0.0, "seeker_0": 0.0} and infos["hider_0"]["preparation"] is True
        assert infos["hider_0"]["play_steps"] == 0
    for step in range(1, 3):
        _, rewards, terms, truncs, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
        assert rewards == {"hider_0": -1.0, "seeker_0": 1.0}
        assert infos["hider_0"]["preparation"] is False and infos["seeker_0"]["preparation"] is False
        assert infos["hider_0"]["play_steps"] == step and infos["seeker_0"]["play_steps"] == step
        assert infos["hider_0"]["hidden_fraction"] == 0.0 and infos["hider_0"]["chase_share"] == 1.0
        assert infos["hider_0"]["team_return"] == {"hider": -1.0 * step, "seeker": 1.0 * step}
        assert infos["hider_0"]["seen"] is True and infos["seeker_0"]["seen"] is True  # seen / sees a hider
        assert terms == {"hider_0": False, "seeker_0": False} and truncs == {"hider_0": False, "seeker_0": False}


def test_an_unseen_hider_gains_a_point_a_step():
    env, _, infos = duel(0.0, prep_fraction=0.0)  # the seeker looks east, away from the hider
    assert infos["hider_0"]["hider_seen"] is False and infos["hider_0"]["preparation"] is False
    for step in range(1, 4):
        _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
        assert rewards == {"hider_0": 1.0, "seeker_0": -1.0}
        assert infos["hider_0"]["hidden_fraction"] == 1.0 and infos["hider_0"]["chase_share"] == 0.0
        assert infos["seeker_0"]["team_return"] == {"hider": float(step), "seeker": -float(step)}
        assert infos["hider_0"]["seen"] is False and infos["seeker_0"]["seen"] is False


def test_turning_and_a_diagonal_drive_read_back_in_the_observation():
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=0.0, max_cycles=20)
    env.reset(seed=0, options={"agent_positions": {"hider_0": (7.0, 8.0), "seeker_0": (10.5, 2.5)},
                               "agent_headings": {"hider_0": 0.0, "seeker_0": math.pi / 2}})
    layout = env.observation_layout
    step = env.config.turn_step
    for k in range(1, 4):
        # the hider drives east and south at once and turns counter-clockwise; the seeker turns clockwise
        obs, *_ = env.step({"hider_0": np.array([2, 2, 2, 0, 0]), "seeker_0": np.array([1, 1, 0, 0, 0])})
        np.testing.assert_allclose(obs["hider_0"][layout.slice("heading")], [math.cos(k * step), math.sin(k * step)], atol=1e-6)
        a = math.pi / 2 - k * step
        np.testing.assert_allclose(obs["seeker_0"][layout.slice("heading")], [math.cos(a), math.sin(a)], atol=1e-6)
    # a diagonal drive is shortened to top speed: x and y each at 1 / sqrt(2) of it
    np.testing.assert_allclose(obs["hider_0"][layout.slice("velocity")], [math.sqrt(0.5), math.sqrt(0.5)], atol=2e-3)
    np.testing.assert_allclose(obs["seeker_0"][layout.slice("velocity")], [0.0, 0.0], atol=1e-6)  # no drive: braked
