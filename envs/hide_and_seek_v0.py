"""Versioned entry point of hide-and-seek v0 (PettingZoo style): ``from envs import hide_and_seek_v0``.

The same code as v1 with v0's config (:class:`envs.hide_and_seek.config.HideAndSeekV0Config`):
it replays v0's trajectories seed for seed.
"""

from envs.hide_and_seek.hide_and_seek import HideAndSeekV0Env as HideAndSeekEnv
from envs.hide_and_seek.hide_and_seek import env_v0 as env
from envs.hide_and_seek.hide_and_seek import parallel_env_v0 as parallel_env
from envs.hide_and_seek.hide_and_seek import vector_env_v0 as vector_env

__all__ = ["HideAndSeekEnv", "env", "parallel_env", "vector_env"]
