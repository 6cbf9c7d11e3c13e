"""Other RL libraries run our envs unchanged: TorchRL and Tianshou, on every version the registry offers.

What they need from an env, and what each test would catch:

- infos with the same keys at reset and at every step, every value a number: TorchRL's
  ``PettingZooWrapper`` builds its info spec from the reset's infos and turns every value into a
  tensor (a string team or a dict of counts stops it; so do step keys the reset did not have);
- ``autoreset_mode`` on the vector env, which TorchRL's ``GymWrapper`` reads as gymnasium's own
  vector envs give it;
- Tianshou's ``PettingZooEnv`` over the AEC env plays whole episodes.

Rollouts are short (the env's ``max_cycles`` is 20), so the file runs in seconds.
"""

from __future__ import annotations

import numbers

import numpy as np
import pytest

from envs import registry

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

#: Every version the registry offers (module names), each once.
VERSIONS = sorted({entry.module for entry in registry.ENVS.values()})
KWARGS = {"max_cycles": 20}


def load(version: str):
    return next(entry for entry in registry.ENVS.values() if entry.module == version).load()


@pytest.mark.parametrize("version", VERSIONS)
def test_infos_hold_the_same_numeric_keys_at_reset_and_at_every_step(version):
    env = load(version).parallel_env(**KWARGS)
    _, infos = env.reset(seed=0)
    keys = {agent: sorted(info) for agent, info in infos.items()}
    while True:
        for agent, info in infos.items():
            assert sorted(info) == keys[agent], f"{agent}: step infos have other keys than reset's"
            for key, value in info.items():
                assert isinstance(value, (numbers.Number, np.ndarray)) and not isinstance(value, complex), (agent, key, value)
        if not env.agents:
            break
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        _, _, _, _, infos = env.step(actions)


@pytest.mark.parametrize("version", VERSIONS)
def test_torchrl_pettingzoo_wrapper_checks_specs_and_rolls_out(version):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    module = load(version)
    env = PettingZooWrapper(module.parallel_env(**KWARGS), use_mask=False, categorical_actions=True, seed=0)
    check_env_specs(env, seed=0)
    rollout = env.rollout(2 * KWARGS["max_cycles"] + 5, break_when_any_done=False)  # across a reset
    group = next(iter(env.group_map))
    info_keys = set(rollout[group]["info"].keys())
    assert info_keys == set(module.parallel_env(**KWARGS).reset(seed=0)[1][env.group_map[group][0]])
    assert rollout.batch_size == torch.Size([2 * KWARGS["max_cycles"] + 5])


@pytest.mark.parametrize("version", VERSIONS)
def test_torchrl_gym_wrapper_runs_the_vector_env(version):
    from torchrl.envs.libs.gym import GymWrapper
    from torchrl.envs.utils import check_env_specs

    vec = load(version).vector_env(num_envs=2, **KWARGS)
    env = GymWrapper(vec)
    check_env_specs(env, seed=0)
    rollout = env.rollout(KWARGS["max_cycles"] + 5, break_when_any_done=False)  # across the auto-reset
    assert rollout.batch_size == torch.Size([vec.num_envs, KWARGS["max_cycles"] + 5])
    assert rollout["next", "truncated"][:, KWARGS["max_cycles"] - 1].all()


@pytest.mark.parametrize("version", VERSIONS)
def test_tianshou_pettingzoo_env_plays_whole_episodes(version):
    from tianshou.env import PettingZooEnv

    module = load(version)
    env = PettingZooEnv(module.env(**KWARGS))
    n = len(env.agents)
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        assert set(obs) >= {"agent_id", "obs"}
        steps, done = 0, False
        while not done:
            obs, rewards, terminated, truncated, info = env.step(env.action_space.sample())
            done, steps = terminated or truncated, steps + 1
        assert steps == n * KWARGS["max_cycles"] and truncated and len(rewards) == n
