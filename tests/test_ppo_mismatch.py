"""SharedPPO.mismatch: which space of an env differs from the policy's, named in its message (marl eval and
--resume refuse an env that does not fit with it)."""

from functools import partial

import numpy as np

from envs import warehouse_v0
from policies.ppo import PPOConfig, SharedPPO

TINY_PPO = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=1, net_arch=(16,))


def test_mismatch_names_the_space_that_differs():
    from gymnasium import spaces

    env_fn = partial(warehouse_v0.parallel_env, layout="tiny", n_robots=2, max_cycles=20)
    policy = SharedPPO.create(env_fn, TINY_PPO, seed=0)
    env = env_fn()
    assert policy.mismatch(env) is None and policy.mismatch(env_fn()) is None
    observation, action = env.observation_space("robot_0"), env.action_space("robot_0")

    class Fake:  # an env whose spaces are given
        possible_agents = ["a"]

        def __init__(self, obs, act):
            self._obs, self._act = obs, act

        def observation_space(self, agent):
            return self._obs

        def action_space(self, agent):
            return self._act

    assert policy.mismatch(Fake(observation, action)) is None
    wider = spaces.Box(-np.inf, np.inf, (observation.shape[0] + 1,), dtype=observation.dtype)
    assert policy.mismatch(Fake(wider, action)) == f"the policy's observation space is {policy.model.observation_space}, the env's {wider}"
    more = spaces.Discrete(action.n + 1)
    assert policy.mismatch(Fake(observation, more)) == f"the policy's action space is {policy.model.action_space}, the env's {more}"
    other_kind = spaces.MultiDiscrete([action.n])  # the shape (1,) differs from Discrete's ()
    assert policy.mismatch(Fake(observation, other_kind)).startswith("the policy's action space is Discrete(")
    same_shape = spaces.Box(0.0, 1.0, (), dtype=np.float32)  # Discrete's shape (), another type
    assert policy.mismatch(Fake(observation, same_shape)) == f"the policy's action space is {policy.model.action_space}, the env's {same_shape}"
    # the warehouse's observation has one size on every layout and fleet: another layout fits
    assert policy.mismatch(warehouse_v0.parallel_env(layout="garment", n_robots=4)) is None
