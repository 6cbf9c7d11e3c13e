"""The two small interfaces of this package: a :class:`Policy` acts, a :class:`Learner` trains one.

A policy acts for *all* agents of an env at once — ``act(observations)``
takes the env's observation dict and returns an action dict — and can be
saved to and loaded from one file. A learner trains a policy in chunks, so
that the run orchestration (``marl/app``) can checkpoint between them. The
training and evaluation code, the ``marl`` command and the benchmarks only
ever talk to these interfaces.
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, Protocol


class Policy(ABC):
    """Acts for every agent of an env; saves to / loads from one file."""

    #: Short name written into run folders (``"ppo"``, ``"iql"``, ...).
    algo: str = "policy"

    @abstractmethod
    def act(self, observations: dict[str, Any], deterministic: bool = True) -> dict[str, Any]:
        """Actions for the agents in ``observations`` (the keys of the result match)."""

    @abstractmethod
    def save(self, path: str | os.PathLike) -> Path:
        """Write the policy to ``path`` atomically; return the path written."""

    @classmethod
    @abstractmethod
    def load(cls, path: str | os.PathLike, **kwargs) -> "Policy":
        """Read a policy written by :meth:`save`; a clear ValueError if the file is missing or corrupt."""

    def mismatch(self, env) -> str | None:
        """Why this policy cannot act in ``env`` (other agents, spaces or state encoding), or None if it can."""
        return None


def check_policy_file(path: str | os.PathLike, what: str) -> Path:
    """The path of an existing file, or a ValueError saying what was expected there."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what}: no file at {str(path)!r}")
    return path


class Learner(Protocol):
    """Trains a policy chunk by chunk (see :func:`policies.registry.learner`).

    Built as ``Learner(spec, run, checkpoint, **options)`` from a
    :class:`policies.training.TrainSpec`, a :class:`marl.runs.RunDir` and the policy file to
    resume from (None for a fresh start). ``policy``: the policy trained so far (what is
    checkpointed and saved); ``agent_steps``: agent-steps trained so far; ``writer``: a
    TensorBoard ``writer(tag, value, step)`` for the episode curve, or None.
    """

    policy: Policy
    writer: Any

    @property
    def agent_steps(self) -> int: ...

    def train_chunk(self, agent_steps: int, curve, bar) -> None:
        """Train about ``agent_steps`` more agent-steps, adding finished episodes to ``curve``
        (a :class:`policies.training.Curve`) and advancing the progress ``bar``."""

    def close(self) -> None: ...
