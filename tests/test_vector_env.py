"""The batched vector envs: each arena plays the parallel env's episode to the bit, slots in SuperSuit's order."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from envs import hide_and_seek_v0, hide_and_seek_v1, warehouse_v0

CASES = [
    pytest.param(warehouse_v0, {"layout": "garment", "n_robots": 4, "max_cycles": 25}, id="warehouse"),
    pytest.param(warehouse_v0, {"layout": "tiny", "n_robots": 2, "max_cycles": 15, "continuous": True}, id="warehouse-continuous"),
    pytest.param(warehouse_v0, {"layout": "garment", "n_robots": 3, "max_cycles": 20, "shaping": 0.02, "agent_id": True}, id="warehouse-shaped"),
    pytest.param(hide_and_seek_v0, {"layout": "quadrant", "max_cycles": 20, "prep_fraction": 0.3}, id="hide_and_seek"),
    pytest.param(hide_and_seek_v1, {"max_cycles": 20, "random_doors": True}, id="hide_and_seek_v1"),
    pytest.param(hide_and_seek_v0, {"layout": "rooms", "n_hiders": 1, "n_seekers": 2, "n_boxes": 3, "max_cycles": 12}, id="hide_and_seek-rooms"),
]


def _random_actions(space, rng, n):
    return np.stack([space.sample() for _ in range(n)])


@pytest.mark.parametrize("module, kwargs", CASES)
def test_each_arena_plays_the_parallel_envs_episodes_to_the_bit(module, kwargs):
    K, seed = 3, 40
    vec = module.vector_env(num_envs=K, **kwargs)
    singles = [module.parallel_env(**kwargs) for _ in range(K)]
    N = len(singles[0].possible_agents)
    assert vec.num_envs == K * N and vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs, _ = vec.reset(seed=seed)
    single_obs = [env.reset(seed=seed + k)[0] for k, env in enumerate(singles)]
    for k, env in enumerate(singles):
        expected = np.stack([single_obs[k][a] for a in env.possible_agents])
        assert obs[k * N : (k + 1) * N].tobytes() == expected.tobytes()
    space = singles[0].action_space(singles[0].possible_agents[0])
    space.seed(7)
    episode_ends = 0
    for t in range(2 * kwargs["max_cycles"] + 3):  # across an autoreset into a second episode
        actions = _random_actions(space, None, K * N)
        obs, rewards, terms, truncs, infos = vec.step(actions)
        for k, env in enumerate(singles):
            slots = slice(k * N, (k + 1) * N)
            o, r, te, tr, inf = env.step({a: actions[k * N + i] for i, a in enumerate(env.possible_agents)})
            assert rewards[slots].tolist() == [r[a] for a in env.possible_agents]
            assert terms[slots].tolist() == [te[a] for a in env.possible_agents]
            assert truncs[slots].tolist() == [tr[a] for a in env.possible_agents]
            final = np.stack([o[a] for a in env.possible_agents])
            if not env.agents:  # the vector env has auto-reset this arena: final obs and infos in infos
                episode_ends += 1
                assert infos["_final_obs"][slots].all()
                assert np.stack(infos["final_obs"][slots]).tobytes() == final.tobytes()
                for i, agent in enumerate(env.possible_agents):
                    info = infos["final_info"][k * N + i]
                    assert {key: info[key] for key in inf[agent]} == inf[agent]
                    assert info["episode_length"] == kwargs["max_cycles"]
                    if hasattr(env, "kpis"):
                        assert info["kpis"] == env.kpis()
                reset_obs, _ = env.reset()  # the next episode continues the arena's own stream
                final = np.stack([reset_obs[a] for a in env.possible_agents])
            assert obs[slots].tobytes() == final.tobytes()
    assert episode_ends == 2 * K


def test_slot_order_is_superSuits_and_the_spaces_are_the_envs():
    vec = warehouse_v0.vector_env(num_envs=2, layout="garment", n_robots=4)
    env = warehouse_v0.parallel_env(layout="garment", n_robots=4)
    assert vec.single_observation_space == env.observation_space("robot_0")
    assert vec.single_action_space == env.action_space("robot_0")
    assert vec.observation_space.shape == (8, env.obs_size)
    obs, _ = vec.reset(seed=0)
    first, _ = env.reset(seed=0)
    assert obs[1].tobytes() == first["robot_1"].tobytes()  # slot k*N + i = agent i of arena k


def test_bad_actions_and_arguments_get_clear_errors():
    vec = warehouse_v0.vector_env(num_envs=2, layout="tiny", n_robots=2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions: must be 4 integers"):
        vec.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match=r"actions: every action must lie in \[0, 4\]"):
        vec.step(np.array([0, 1, 5, 0]))
    with pytest.raises(ValueError, match="num_envs"):
        warehouse_v0.vector_env(num_envs=0)
    with pytest.raises(ValueError, match="seed: need one seed per arena"):
        vec.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="render_mode"):
        warehouse_v0.vector_env(num_envs=1, render_mode="rgb_array")
    hs = hide_and_seek_v0.vector_env(num_envs=1, max_cycles=5)
    hs.reset(seed=0)
    with pytest.raises(ValueError, match=r"MultiDiscrete\(\[3, 3, 3, 2, 2\]\)"):
        hs.step(np.array([[0, 0, 0, 0, 2]] * 4))
    cont = warehouse_v0.vector_env(num_envs=1, layout="tiny", n_robots=1, continuous=True)
    cont.reset(seed=0)
    with pytest.raises(ValueError, match="finite and lie in"):
        cont.step(np.array([[2.0, 0.0]]))


def test_accepted_actions_move_the_robots():
    vec = warehouse_v0.vector_env(num_envs=2, layout="tiny", n_robots=1, slip=0.0)
    obs, _ = vec.reset(seed=0)
    before = obs[:, 0:2].copy()
    obs, *_ = vec.step(np.array([4, 0]))  # arena 0 east, arena 1 stays
    assert obs[0, 0] > before[0, 0] and obs[1, 0] == pytest.approx(before[1, 0], abs=1e-3)
