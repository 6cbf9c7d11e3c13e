"""Versioned entry point of hide-and-seek v2 (PettingZoo style): ``from envs import hide_and_seek_v2``.

v1's game tuned for learnability (:class:`envs.hide_and_seek.config.HideAndSeekV2Config`):
48 steps of preparation instead of 32, so the fort is a sequence a learner can finish in time
(the scripted fort builders have it standing at the end of preparation in 0.945 of episodes,
against 0.58 on v1). The emergence benchmark's second design trains on it
(``benchmarks/experiments/emergence.py --game v2``).
"""

from envs.base import aec
from envs.hide_and_seek.config import HideAndSeekV2Config
from envs.hide_and_seek.hide_and_seek import HideAndSeekEnv as _HideAndSeekV1Env
from envs.vector import ArenaVectorEnv
from envs.vector import vector_env as _batched


class HideAndSeekEnv(_HideAndSeekV1Env):
    """Hiders vs seekers, v2: v1's code with :class:`HideAndSeekV2Config`'s defaults."""

    config_class = HideAndSeekV2Config
    metadata = {**_HideAndSeekV1Env.metadata, "name": "hide_and_seek_v2"}


def parallel_env(**kwargs) -> HideAndSeekEnv:
    """The parallel (PettingZoo ``ParallelEnv``) hide_and_seek_v2; keywords as in HideAndSeekV2Config."""
    return HideAndSeekEnv(**kwargs)


def env(**kwargs):
    """The AEC version of hide_and_seek_v2, through ``parallel_to_aec``."""
    return aec(parallel_env, **kwargs)


def vector_env(num_envs: int = 16, with_state: bool = False, **kwargs) -> ArenaVectorEnv:
    """``num_envs`` hide_and_seek_v2 games stepped as one batch (:class:`envs.vector.ArenaVectorEnv`)."""
    return _batched(HideAndSeekEnv, num_envs, with_state, **kwargs)


__all__ = ["HideAndSeekEnv", "env", "parallel_env", "vector_env"]
