"""What a hide-and-seek agent observes: agents named by team, one pair of spaces sized by the team
and box counts, MultiDiscrete actions; the team, preparation and time features of every observation,
a plank's half-turn-symmetric angle. The entry points of both versions (parallel, AEC, vector: their
names, keywords and defaults) and the fort test that needs a reset.

(Metadata, cached spaces, every observation inside its space: the env contract, test_env_contract.py.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1

IDLE = np.array([1, 1, 1, 0, 0])


def test_agents_spaces_and_their_sizes():
    env = hide_and_seek_v0.parallel_env(n_hiders=2, n_seekers=3, n_boxes=2)
    assert env.possible_agents == ["hider_0", "hider_1", "seeker_0", "seeker_1", "seeker_2"]
    assert env.observation_space("seeker_2") is env.observation_space("hider_0")
    # 11 own features, 6 per other agent, 9 per box, 30 rays.
    assert env.observation_space("hider_0").shape == (11 + 6 * 4 + 9 * 2 + 30,)
    assert env.observation_space("hider_0").dtype == np.float32
    assert env.action_space("seeker_0").nvec.tolist() == [3, 3, 3, 2, 2]


def test_team_prep_and_time_features_in_every_observation():
    env = hide_and_seek_v0.parallel_env(max_cycles=10, prep_fraction=0.2)  # 2 preparation steps
    obs, _ = env.reset(seed=0)
    assert [obs[a][0] for a in env.possible_agents] == [1.0, 1.0, 0.0, 0.0]
    idle = np.array([1, 1, 1, 0, 0])
    flags = []
    for _ in range(4):
        flags.append((obs["hider_0"][1], obs["hider_0"][2]))
        obs, *_ = env.step({a: idle for a in env.agents})
    assert flags == [(1.0, 0.0), (1.0, np.float32(0.1)), (0.0, np.float32(0.2)), (0.0, np.float32(0.3))]


def test_a_plank_reads_its_half_turn_symmetric_angle_and_one_preparation_step_counts():
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.1, max_cycles=10)  # one preparation step
    obs, infos = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (2.0, 2.0), "seeker_0": (10.0, 10.0)},
        "agent_headings": {"hider_0": 0.0, "seeker_0": 0.0}, "box_positions": [[3.5, 2.0]], "box_angles": [math.pi / 4]})
    layout = env.observation_layout
    assert layout.columns("boxes")[5:7] == ("cos_2b", "sin_2b")
    box = obs["hider_0"][layout.slice("boxes")]
    np.testing.assert_allclose(box[:7], [1, 1.5 / 12, 0, 0, 0, 0, 1], atol=1e-6)  # a plank at 45 degrees: 2b = 90 degrees
    assert infos["hider_0"]["preparation"] is True and obs["hider_0"][layout.slice("preparation")][0] == 1.0
    _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
    assert rewards == {"hider_0": 0.0, "seeker_0": 0.0} and infos["hider_0"]["preparation"] is True
    _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
    assert infos["hider_0"]["preparation"] is False


# --- the entry points of both versions ---------------------------------------------------------------


def test_fort_needs_a_reset_and_the_versions_and_wrappers():
    from envs.hide_and_seek.hide_and_seek import env as aec_env
    from envs.hide_and_seek.hide_and_seek import env_v0, parallel_env, parallel_env_v0, vector_env, vector_env_v0

    fresh = parallel_env()  # (state() before reset: the env contract's)
    with pytest.raises(RuntimeError, match=r"called before reset\(\) \(or after close\(\)\); call reset\(\) first$"):
        fresh.fort_now
    assert parallel_env().metadata["name"] == "hide_and_seek_v1"
    assert parallel_env_v0().metadata["name"] == "hide_and_seek_v0"
    for make in (vector_env, vector_env_v0):
        vec = make()
        assert vec.num_envs == 16 * 4  # 16 arenas of 2 hiders and 2 seekers by default
        vec.close()
    for make, name in ((aec_env, "hide_and_seek_v1"), (env_v0, "hide_and_seek_v0")):
        aec = make(n_hiders=1, n_seekers=1, n_boxes=0)
        aec.reset(seed=0)
        assert aec.possible_agents == ["hider_0", "seeker_0"] and aec.metadata["name"] == name
    small = vector_env(num_envs=2, n_hiders=1, n_seekers=1, n_boxes=0)
    assert small.num_envs == 4
    small.close()


def test_the_v0_vector_env_takes_the_keywords():
    from envs.hide_and_seek.hide_and_seek import vector_env_v0

    vec = vector_env_v0(num_envs=2, n_hiders=1, n_seekers=1, n_boxes=0)
    assert vec.num_envs == 4
    vec.close()
