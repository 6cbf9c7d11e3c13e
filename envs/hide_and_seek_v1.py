"""Versioned entry point of hide-and-seek v1 (PettingZoo style): ``from envs import hide_and_seek_v1``.

The game where forts can emerge: thin walls with doors a plank covers, planks in the
hiders' room, hiders anywhere, a lock random play does not undo (see
:mod:`envs.hide_and_seek.hide_and_seek`). ``marl train hide_and_seek`` trains on this version.
"""

from envs.hide_and_seek.hide_and_seek import HideAndSeekEnv, env, parallel_env, vector_env

__all__ = ["HideAndSeekEnv", "env", "parallel_env", "vector_env"]
