"""warehouse_v0's agents, spaces and observations: robots named by index sharing one pair of spaces,
``agent_id``'s one-hot robot index.

(Metadata, cached spaces, every observation inside its space: the env contract, test_env_contract.py.)
"""

from __future__ import annotations

import numpy as np

from envs import warehouse_v0


def test_robots_are_named_by_index_and_their_spaces_sized_by_the_observation():
    env = warehouse_v0.parallel_env(n_robots=3)
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2"]
    assert env.observation_space("robot_0").shape == (env.obs_size,)
    assert env.action_space("robot_1").n == 5


def test_agent_id_appends_a_one_hot_robot_index():
    plain = warehouse_v0.parallel_env(n_robots=3)
    env = warehouse_v0.parallel_env(n_robots=3, agent_id=True)
    obs, _ = env.reset(seed=0)
    base, _ = plain.reset(seed=0)
    assert env.observation_space("robot_0").shape == (plain.obs_size + 3,)
    for i, agent in enumerate(env.possible_agents):
        assert obs[agent][-3:].tolist() == [float(j == i) for j in range(3)]
        assert np.array_equal(obs[agent][:-3], base[agent])  # nothing else changes
