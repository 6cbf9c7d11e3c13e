"""Our PettingZoo ParallelEnvs as RLlib ``MultiAgentEnv``\\ s, and the per-episode figures.

This module imports Ray at the top: only :mod:`policies.rllib_backend` imports it, and only
once Ray is known to be installed. It is part of the installed package on purpose: RLlib
pickles ``ArenaMultiAgentEnv`` and ``on_episode_end`` by reference, so every env runner, on
any node of the cluster, imports them from here (identical venvs on every node).

Why not RLlib's ``ParallelPettingZooEnv``: it builds its agent list from a set (the order
changes from process to process), never shrinks ``agents`` when an episode ends, and its
``render()`` raises.
"""

from __future__ import annotations

import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from envs.registry import make_parallel_env

EPISODES_KEY = "marl_episodes"


class ArenaMultiAgentEnv(MultiAgentEnv):
    """RLlib ``MultiAgentEnv`` over one of our ParallelEnvs.

    ``config`` (RLlib's ``env_config``): ``{"env": registry name, "env_kwargs": parallel_env
    keywords}``. Agent order is the env's ``possible_agents`` order, the same in every process;
    ``agents`` is the env's live list, empty once the episode has ended. Spaces are the env's
    cached space objects (every agent has the same ones).
    """

    def __init__(self, config: dict | None = None):
        super().__init__()
        import torch

        torch.set_num_threads(1)  # every env runner builds its env (and its module) in-process
        config = dict(config or {})
        self.par_env = make_parallel_env(config["env"], config.get("env_kwargs", {}))
        self.possible_agents = list(self.par_env.possible_agents)
        self.agents = []
        self.observation_spaces = {a: self.par_env.observation_space(a) for a in self.possible_agents}
        self.action_spaces = {a: self.par_env.action_space(a) for a in self.possible_agents}
        self.render_mode = getattr(self.par_env, "render_mode", None)
        self.metadata = dict(getattr(self.par_env, "metadata", {}))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        observations, infos = self.par_env.reset(seed=seed, options=options)
        self.agents = list(self.par_env.agents)
        return observations, {a: infos.get(a, {}) for a in observations}

    def step(self, action_dict: dict):
        observations, rewards, terminations, truncations, infos = self.par_env.step(action_dict)
        self.agents = list(self.par_env.agents)
        terminations, truncations = dict(terminations), dict(truncations)
        # The episode is over once no agent is left; a time limit (truncation) ends it for all.
        over = not self.agents
        terminations["__all__"] = over and all(terminations.values())
        truncations["__all__"] = over and not terminations["__all__"]
        return observations, rewards, terminations, truncations, infos

    def render(self):
        return self.par_env.render()

    def close(self):
        self.par_env.close()


def on_episode_end(*, episode, metrics_logger=None, **kwargs) -> None:
    """One record per finished episode, gathered on the env runners: the mean return per agent
    and every agent's final info (the run's :class:`policies.training.Curve` reads the env's headline from them)."""
    if metrics_logger is None:
        return
    returns, final_infos = [], {}
    for agent, agent_episode in episode.agent_episodes.items():
        returns.append(float(agent_episode.get_return()))
        info = agent_episode.get_infos(-1)
        final_infos[str(agent)] = _plain(info) if info else {}
    record = {"episode_return": float(np.mean(returns)) if returns else 0.0, "final_infos": final_infos}
    metrics_logger.log_value(EPISODES_KEY, record, reduce="item_series")


def _plain(value):
    """Infos as plain Python (numbers, lists, dicts), so they travel between processes as they are."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value
