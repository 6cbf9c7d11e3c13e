"""Shared-policy PPO (SB3 + SuperSuit): trains on both envs; save -> load gives identical actions."""

from functools import partial

import numpy as np
import pytest

from envs import hide_and_seek_v0, warehouse_v0
from marl.evaluate import run_episodes
from policies.ppo import PPOConfig, SharedPPO
from policies.random_policy import RandomPolicy

SMALL = PPOConfig(n_envs=1, n_steps=128, batch_size=128, n_epochs=2, net_arch=(32, 32))

ENVS = {
    "warehouse": partial(warehouse_v0.parallel_env, layout="garment", n_robots=4, max_cycles=100, shaping=0.02),
    "hide_and_seek": partial(hide_and_seek_v0.parallel_env, max_cycles=60),
}


@pytest.mark.parametrize("name", sorted(ENVS))
def test_smoke_train_save_load_identical_actions(name, tmp_path):
    env_fn = ENVS[name]
    policy = SharedPPO.create(env_fn, SMALL, seed=0)
    before = [p.detach().clone() for p in policy.model.policy.parameters()]
    policy.learn(2_000)
    assert policy.agent_steps >= 2_000
    assert any(not (a == b.detach()).all() for a, b in zip(before, policy.model.policy.parameters()))  # it trained (that it learns: below)

    env = env_fn()
    observations, _ = env.reset(seed=4)
    path = policy.save(tmp_path / "ppo.zip")
    loaded = SharedPPO.load(path)
    for _ in range(5):
        a, b = policy.act(observations), loaded.act(observations)
        assert a.keys() == b.keys() == set(env.agents)
        for agent in a:
            assert np.array_equal(a[agent], b[agent])
        observations, *_ = env.step(a)


def test_same_seed_same_training():
    runs = []
    for _ in range(2):
        policy = SharedPPO.create(ENVS["warehouse"], SMALL, seed=7)
        policy.learn(1_000)
        runs.append(np.concatenate([p.detach().numpy().ravel() for p in policy.model.policy.parameters()]))
    assert np.array_equal(runs[0], runs[1])


def test_corrupt_model_file_gives_a_clear_error(tmp_path):
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"garbage")
    with pytest.raises(ValueError, match="is not a readable PPO model"):
        SharedPPO.load(bad)
    with pytest.raises(ValueError, match="policy: no file at"):
        SharedPPO.load(tmp_path / "nothing.zip")


def test_finished_episodes_report_their_own_final_infos_through_supersuit():
    from policies.ppo import make_vec_env

    vec = make_vec_env(partial(hide_and_seek_v0.parallel_env, max_cycles=10, prep_fraction=0.4), n_envs=1, seed=0)
    vec.reset()
    for _ in range(10):
        _, _, dones, infos = vec.step(np.array([vec.action_space.sample() for _ in range(vec.num_envs)]))
    assert dones.all()
    # The final step's totals, not the next episode's reset infos (6 play steps after 4 of preparation).
    assert all(info["play_steps"] == 6 for info in infos)


TINY_PPO = PPOConfig(n_envs=2, n_steps=128, batch_size=128, n_epochs=4, net_arch=(32, 32), learning_rate=1e-3)


def test_ppo_act_samples_unless_deterministic():
    env_fn = partial(warehouse_v0.parallel_env, layout="tiny", n_robots=1, max_cycles=50)
    policy = SharedPPO.create(env_fn, TINY_PPO, seed=0)  # untrained: every action has a fair chance
    observations, _ = env_fn().reset(seed=0)
    sampled = {policy.act(observations, deterministic=False)["robot_0"] for _ in range(60)}
    greedy = {policy.act(observations)["robot_0"] for _ in range(20)}
    assert len(greedy) == 1
    assert len(sampled) >= 4  # of the 5 actions


def test_ppo_beats_random_play_on_a_tiny_budget():
    train_fn = partial(warehouse_v0.parallel_env, layout="tiny", n_robots=1, max_cycles=50, shaping=0.05)
    eval_fn = partial(warehouse_v0.parallel_env, layout="tiny", n_robots=1, max_cycles=50)
    policy = SharedPPO.create(train_fn, TINY_PPO, seed=0)
    policy.learn(4096)
    trained = np.mean([r["deliveries"] for r in run_episodes(policy, eval_fn, 5, seed=100)])
    random = np.mean([r["deliveries"] for r in run_episodes(RandomPolicy(eval_fn(), seed=0), eval_fn, 5, seed=100)])
    assert random < 0.5 and trained >= 1.0  # (measured: 0.2 and 1.2)

