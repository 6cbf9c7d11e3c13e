"""Hiders vs seekers with walls, boxes, locks, a preparation phase and line of sight; see :mod:`envs.hide_and_seek.hide_and_seek`."""

from envs.hide_and_seek.config import HideAndSeekConfig, HideAndSeekV0Config
from envs.hide_and_seek.hide_and_seek import HideAndSeekEnv, HideAndSeekV0Env, env, parallel_env

__all__ = ["HideAndSeekConfig", "HideAndSeekEnv", "HideAndSeekV0Config", "HideAndSeekV0Env", "env", "parallel_env"]
