"""What every marl-arena ParallelEnv shares: named agents with one cached pair of spaces.

Every agent of our envs has the same observation and action space (role or
team is an observation feature), so a subclass builds ``_observation_space``
and ``_action_space`` once in ``__init__`` and this base answers the
per-agent queries, refusing unknown agent names with a clear ValueError.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from marl.validation import check_seed


class SharedSpacesEnv(ParallelEnv):
    """A ParallelEnv whose agents all share ``_observation_space`` and ``_action_space``."""

    _observation_space: spaces.Space
    _action_space: spaces.Space

    @staticmethod
    def _build_config(config_class, kwargs: dict):
        """``config_class(**kwargs)``, with a clear ValueError for an unknown keyword."""
        known = [f.name for f in dataclasses.fields(config_class)]
        unknown = sorted(set(kwargs) - set(known))
        if unknown:
            raise ValueError(f"{unknown[0]}: not a keyword of this env; its keywords are {known}")
        return config_class(**kwargs)

    def _seed_rng(self, seed) -> None:
        """Start the env's one random stream from ``seed``, or keep it going when ``seed`` is None."""
        seed = check_seed(seed)
        if seed is not None or not hasattr(self, "_rng"):
            self._rng = np.random.default_rng(seed)

    def _set_agents(self, names: list[str]) -> None:
        self.possible_agents = list(names)
        self._agent_index = {name: i for i, name in enumerate(self.possible_agents)}
        self.agents: list[str] = []

    def _check_agent(self, agent: str) -> int:
        """The index of ``agent``; a ValueError listing the agents if there is no such agent."""
        try:
            return self._agent_index[agent]
        except (KeyError, TypeError):
            raise ValueError(f"agent: unknown agent {agent!r}; agents are {self.possible_agents}") from None

    def observation_space(self, agent: str) -> spaces.Space:
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Space:
        self._check_agent(agent)
        return self._action_space


def aec(parallel_env_fn, **kwargs):
    """The AEC version of a parallel env, through PettingZoo's ``parallel_to_aec``."""
    from pettingzoo.utils import parallel_to_aec

    return parallel_to_aec(parallel_env_fn(**kwargs))
