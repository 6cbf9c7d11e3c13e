"""What a hide-and-seek agent observes: agents named by team, one pair of spaces sized by the team
and box counts, MultiDiscrete actions; the team, preparation and time features of every observation.

(Metadata, cached spaces, every observation inside its space: the env contract, test_env_contract.py.)
"""

from __future__ import annotations

import numpy as np

from envs import hide_and_seek_v0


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
