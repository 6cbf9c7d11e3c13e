"""Seeded uniformly random actions: the floor every learner must beat."""

from __future__ import annotations

import json
import os
from pathlib import Path

from marl.files import write_atomic
from policies.base import Policy, check_policy_file


class RandomPolicy(Policy):
    """Samples each agent's action space; seeded, so evaluations repeat exactly."""

    algo = "random"

    def __init__(self, env, seed: int = 0):
        self.spaces = {agent: env.action_space(agent) for agent in env.possible_agents}
        self.seed = seed
        for i, agent in enumerate(env.possible_agents):
            self.spaces[agent].seed(seed + i)

    def act(self, observations, deterministic: bool = True):
        return {agent: self.spaces[agent].sample() for agent in observations}

    def save(self, path: str | os.PathLike) -> Path:
        return write_atomic(path, lambda tmp: Path(tmp).write_text(json.dumps({"algo": "random", "seed": self.seed})))

    @classmethod
    def load(cls, path: str | os.PathLike, env=None, **kwargs) -> "RandomPolicy":
        if env is None:
            raise ValueError("env: RandomPolicy.load needs the env whose action spaces it samples")
        data = json.loads(check_policy_file(path, "policy").read_text())
        return cls(env, seed=int(data["seed"]))
