"""RandomPolicy: seeded, in the action space, independent of the env's own spaces."""

import numpy as np

from envs import hide_and_seek_v0, warehouse_v0
from policies.random_policy import RandomPolicy


def test_same_seed_same_actions_and_every_action_valid():
    for env in (warehouse_v0.parallel_env(n_robots=3), warehouse_v0.parallel_env(continuous=True), hide_and_seek_v0.parallel_env()):
        obs, _ = env.reset(seed=0)
        a, b = RandomPolicy(env, seed=5), RandomPolicy(env, seed=5)
        for _ in range(20):
            x, y = a.act(obs), b.act(obs)
            assert all(np.array_equal(x[k], y[k]) for k in x)
            assert all(env.action_space(k).contains(x[k]) for k in x)


def test_two_random_policies_do_not_disturb_each_other():
    env = warehouse_v0.parallel_env(n_robots=4)
    obs, _ = env.reset(seed=0)
    alone = [RandomPolicy(env, seed=1).act(obs) for _ in range(1)][0]
    first = RandomPolicy(env, seed=1)
    RandomPolicy(env, seed=2).act(obs)  # another policy on the same env draws in between
    assert first.act(obs) == alone
    # Agents get different draws, not one shared stream reseeded per agent.
    many = [RandomPolicy(env, seed=3).act(obs) for _ in range(1)][0]
    assert len(set(many.values())) > 1 or len(obs) == 1
