"""warehouse_v0 against PettingZoo's own API tests, for every built-in layout and both action kinds."""

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test

from envs import warehouse_v0

ENV_KWARGS = [
    pytest.param({"layout": "tiny", "n_robots": 1}, id="tiny-1"),
    pytest.param({"layout": "garment"}, id="garment-4"),
    pytest.param({"layout": "large", "n_robots": 32, "max_cycles": 60}, id="large-32"),
    pytest.param({"layout": "garment", "n_robots": 3, "continuous": True}, id="garment-continuous"),
    pytest.param({"layout": "garment", "n_robots": 3, "agent_id": True}, id="garment-agent-id"),
]


@pytest.mark.parametrize("kwargs", ENV_KWARGS)
def test_parallel_api(kwargs):
    parallel_api_test(warehouse_v0.parallel_env(**kwargs), num_cycles=200)


@pytest.mark.parametrize("kwargs", ENV_KWARGS)
def test_aec_api(kwargs):
    api_test(warehouse_v0.env(**kwargs), num_cycles=50)


def test_metadata_and_agents():
    env = warehouse_v0.parallel_env(n_robots=3)
    assert env.metadata["name"] == "warehouse_v0"
    assert env.metadata["is_parallelizable"] is True
    assert env.metadata["render_modes"] == ["rgb_array"]
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2"]


def test_spaces_are_cached_and_shared_by_every_agent():
    env = warehouse_v0.parallel_env(n_robots=3)
    spaces = {id(env.observation_space(a)) for a in env.possible_agents}
    assert len(spaces) == 1 and env.observation_space("robot_0") is env.observation_space("robot_0")
    assert env.observation_space("robot_0").shape == (env.obs_size,)
    assert env.action_space("robot_1").n == 5


def test_time_limit_is_a_truncation_never_a_termination():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, max_cycles=5)
    env.reset(seed=0)
    for t in range(5):
        _, _, terms, truncs, _ = env.step({"robot_0": 1})
        assert terms == {"robot_0": False}
        assert truncs == {"robot_0": t == 4}
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"robot_0": 0})


def test_observations_lie_in_the_space_over_a_busy_episode():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=8, max_cycles=300)
    obs, _ = env.reset(seed=3)
    space = env.observation_space("robot_0")
    rng = np.random.default_rng(3)
    while env.agents:
        for o in obs.values():
            assert space.contains(o)
        obs, *_ = env.step({a: int(rng.integers(5)) for a in env.agents})


def test_agent_id_appends_a_one_hot_robot_index():
    plain = warehouse_v0.parallel_env(n_robots=3)
    env = warehouse_v0.parallel_env(n_robots=3, agent_id=True)
    obs, _ = env.reset(seed=0)
    base, _ = plain.reset(seed=0)
    assert env.observation_space("robot_0").shape == (plain.obs_size + 3,)
    for i, agent in enumerate(env.possible_agents):
        assert obs[agent][-3:].tolist() == [float(j == i) for j in range(3)]
        assert np.array_equal(obs[agent][:-3], base[agent])  # nothing else changes
