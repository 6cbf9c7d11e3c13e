"""What every learner's training run shares: the spec of a run, its learning curve, its TensorBoard writer.

:class:`TrainSpec` is what ``run.json`` records (env, env keywords, algorithm and its
hyper-parameters, budget, seeds); :class:`Curve` collects one record per finished
training episode (agent-steps, mean return per agent, the env's headline figure) and
streams it to TensorBoard. The learners (:mod:`policies.iql`, :mod:`policies.ppo`,
:mod:`policies.rllib_backend`) implement :class:`policies.base.Learner` on top of these;
:mod:`policies.registry` maps algorithm names to them; ``marl/app`` drives the run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from envs import registry as env_registry
from marl.runs import RunDir
from marl.validation import check_integer_at_least

#: The algorithm names a run may name (the registry maps each to its learner and policy).
ALGOS = ("ppo", "iql", "rllib-ppo")  # rllib-ppo: `marl train --backend rllib` (policies.rllib_backend)


@dataclass
class TrainSpec:
    """What to train (everything ``run.json`` records).

    env: registry name (``warehouse``, ``hide_and_seek``).
    env_kwargs: the env as evaluated (``parallel_env`` keywords).
    train_overrides: extra keywords for the training env only (e.g. reward shaping).
    algo: ``ppo`` or ``iql`` (SB3 / our own), or ``rllib-ppo`` (Ray RLlib); algo_config: its
    hyper-parameters (PPOConfig / IQLConfig fields; rllib-ppo adds ``env_runners``, ``envs_per_runner``).
    steps: total agent-steps; checkpoint_every: agent-steps per chunk.
    eval_episodes: episodes per evaluated policy; gif_steps: env steps in the GIF.
    """

    env: str
    env_kwargs: dict
    algo: str
    seed: int = 0
    steps: int = 200_000
    train_overrides: dict = field(default_factory=dict)
    algo_config: dict = field(default_factory=dict)
    checkpoint_every: int = 0
    eval_episodes: int = 5
    gif_steps: int = 200

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo: must be one of {list(ALGOS)}, got {self.algo!r}")
        env_registry.get(self.env)
        for name, value, low in (
            ("steps", self.steps, 1),
            ("seed", self.seed, 0),
            ("checkpoint_every", self.checkpoint_every, 0),
            ("eval_episodes", self.eval_episodes, 1),
            ("gif_steps", self.gif_steps, 0),
        ):
            check_integer_at_least(name, value, low)

    @property
    def chunk(self) -> int:
        """Agent-steps between checkpoints: ``checkpoint_every``, or a tenth of the budget when 0."""
        return self.checkpoint_every or max(1, self.steps // 10)

    @classmethod
    def from_run(cls, run: RunDir) -> "TrainSpec":
        """The spec a run folder's run.json records; a clear error if it is damaged."""
        data = run.read_run()
        try:
            return cls(**data["spec"])
        except (KeyError, TypeError) as error:
            raise ValueError(f"run: {str(run.run_json)!r} does not hold a valid run spec ({error})") from None

    @property
    def entry(self) -> env_registry.EnvEntry:
        return env_registry.get(self.env)

    def env_fn(self, train: bool = False, **extra):
        """A function making the env: as evaluated, or (``train``) with the training overrides."""
        kwargs = {**self.env_kwargs, **(self.train_overrides if train else {}), **extra}
        return partial(self.entry.parallel_env, **kwargs)

    def vector_env_fn(self, train: bool = True):
        """``num_envs -> batched vector env`` of the training env, or None when the env has none
        (then learners step ``parallel_env`` copies through SuperSuit)."""
        if not self.entry.has_vector_env:
            return None
        kwargs = {**self.env_kwargs, **(self.train_overrides if train else {})}
        return partial(self.entry.vector_env, **kwargs)


class Curve:
    """Episode records as training goes: agent-steps, mean return per agent, the env's headline figure.

    ``writer``: an optional ``writer(tag, value, step)`` (see :func:`tensorboard_writer`)
    that receives every figure of every record.
    """

    def __init__(self, env_name: str, records: list[dict] | None = None, writer=None):
        self.report = env_registry.get(env_name).load_report()
        self.records, self.writer = list(records or []), writer

    @property
    def key(self) -> str:
        """The curve key of the env's headline figure (``deliveries``, ``hidden_fraction``)."""
        return self.report.HEADLINE[0]

    def add(self, agent_steps: int, episode_return: float, final_infos: dict) -> None:
        record = {"agent_steps": int(agent_steps), "episode_return": float(episode_return)}
        record[self.key] = self.report.headline(list(final_infos.values()))
        figures = getattr(self.report, "curve_figures", None)  # an env's own figures (hide-and-seek: the hiders' return)
        if figures is not None:
            record.update(figures(list(final_infos.values())))
        self.records.append(record)
        if self.writer is not None:
            for key, value in record.items():
                if key != "agent_steps":
                    self.writer(f"episode/{key}", value, agent_steps)

    def postfix(self) -> dict:
        """The progress bar's live figures: means over the last 10 episodes."""
        recent = self.records[-10:]
        if not recent:
            return {}
        # An env whose team-averaged return means nothing (zero-sum teams) names its own figures.
        keys = getattr(self.report, "PROGRESS", ("episode_return", self.key))
        return {("return" if k == "episode_return" else k): f"{np.mean([r[k] for r in recent if k in r]):.2f}" for k in keys}


def tensorboard_writer(folder: Path):
    """A ``writer(tag, value, step)`` into TensorBoard files in ``folder``, or None without TensorBoard."""
    try:
        from torch.utils.tensorboard import SummaryWriter  # torch is the optional extra 'train'
    except ImportError:
        return None
    writer = SummaryWriter(str(folder))

    def write(tag, value, step):
        writer.add_scalar(tag, value, step)

    write.close = writer.close
    return write
