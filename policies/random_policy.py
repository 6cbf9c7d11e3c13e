"""Seeded uniformly random actions: the floor every learner must beat."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from gymnasium import spaces

from marl.files import write_atomic
from policies.base import Policy, check_policy_file


class RandomPolicy(Policy):
    """Uniform actions from each agent's action space, drawn from the policy's own seeded stream.

    The env's action-space objects are only read (their bounds), never reseeded or
    sampled, so two random policies on one env do not disturb each other or the env.
    """

    algo = "random"

    def __init__(self, env, seed: int = 0):
        self.spaces = {agent: env.action_space(agent) for agent in env.possible_agents}
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def restart(self) -> None:
        """Start the stream again from ``seed`` (an evaluation does, before each row it plays)."""
        self.rng = np.random.default_rng(self.seed)

    def _sample(self, space):
        if isinstance(space, spaces.Discrete):
            return int(space.start + self.rng.integers(space.n))
        if isinstance(space, spaces.MultiDiscrete):
            return (space.start + self.rng.integers(0, space.nvec)).astype(space.dtype)
        if isinstance(space, spaces.Box):
            return self.rng.uniform(space.low, space.high).astype(space.dtype)
        raise ValueError(f"env: RandomPolicy samples Discrete, MultiDiscrete or Box actions, not {space}")

    def act(self, observations, deterministic: bool = True):
        return {agent: self._sample(self.spaces[agent]) for agent in observations}

    def save(self, path: str | os.PathLike) -> Path:
        return write_atomic(path, lambda tmp: Path(tmp).write_text(json.dumps({"algo": "random", "seed": self.seed})))

    @classmethod
    def load(cls, path: str | os.PathLike, env=None, **kwargs) -> "RandomPolicy":
        if env is None:
            raise ValueError("env: RandomPolicy.load needs the env whose action spaces it samples")
        data = json.loads(check_policy_file(path, "policy").read_text())
        return cls(env, seed=int(data["seed"]))
