"""Versioned entry point of the hide-and-seek env (PettingZoo style): ``from envs import hide_and_seek_v0``."""

from envs.hide_and_seek.hide_and_seek import HideAndSeekEnv, env, parallel_env, vector_env

__all__ = ["HideAndSeekEnv", "env", "parallel_env", "vector_env"]
