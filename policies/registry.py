"""The algorithms a run may name, and the reference policies an evaluation sets beside them.

:data:`ALGORITHMS` maps each algorithm name of :data:`policies.training.ALGOS` to its
:class:`~policies.base.Learner` and its :class:`~policies.base.Policy` class, so the run
orchestration (``marl/app``) knows no algorithm by name: :func:`learner` builds the
learner of a spec, :func:`load_policy` reads back what a run saved.

Each algorithm also names its hyper-parameter dataclass and the CLI options mapped to its
fields (:class:`marl.options.Option`: defaults read from the dataclass), which ``marl train``
offers and turns into the run's ``algo_config`` (:func:`marl.app.options.algo_config`).

The reference planners (:func:`baselines`) an evaluation table shows beside the trained
policy and random play, and the scripted team players (:func:`opponents`), come from the
env's own policy package (:mod:`policies.players`), so no env is named here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from marl.options import FROM_CONFIG, Option, config_default, int_tuple
from policies import players
from policies.iql import IndependentQ, IQLConfig, IQLLearner
from policies.ppo import PPOConfig, PPOLearner, SharedPPO
from policies.training import ALGOS


@dataclass(frozen=True)
class Algorithm:
    """learner / policy: ``"module:Class"`` paths or the classes themselves (Ray's are imported
    only when used: the optional extra 'distributed'); config: its hyper-parameter dataclass;
    options: its CLI options (``marl train --algo NAME``)."""

    name: str
    learner: object
    policy: object
    config: type | None = None
    options: tuple[Option, ...] = ()

    def default(self, option: Option):
        return config_default(self.config, option.field) if option.default is FROM_CONFIG else option.default

    @staticmethod
    def _resolve(target):
        if not isinstance(target, str):
            return target
        module, _, name = target.partition(":")
        return getattr(importlib.import_module(module), name)

    def learner_class(self):
        return self._resolve(self.learner)

    def policy_class(self):
        return self._resolve(self.policy)


ARENAS = Option("--n-envs", "n_envs", "arenas stepped together, one slot per agent each")
GAMMA = Option("--gamma", "gamma", "discount")
ALGORITHMS: dict[str, Algorithm] = {
    "iql": Algorithm("iql", IQLLearner, IndependentQ, IQLConfig, (
        Option("--exploration", "exploration", "epsilon | optimistic | ucb"),
        ARENAS, GAMMA,
        Option("--alpha", "alpha", "learning rate (the floor of the visits schedule)"),
    )),
    "ppo": Algorithm("ppo", PPOLearner, SharedPPO, PPOConfig, (
        ARENAS,
        Option("--n-steps", "n_steps", "env steps per arena per rollout"),
        Option("--batch-size", "batch_size", "minibatch size (samples)"),
        Option("--epochs", "n_epochs", "passes over each rollout"),
        Option("--lr", "learning_rate", "learning rate"),
        GAMMA,
        Option("--ent-coef", "ent_coef", "entropy coefficient"),
        Option("--net-arch", "net_arch", "hidden layer sizes of the policy and value networks", parse=int_tuple),
        Option("--activation", "activation", "hidden layers' activation: tanh | relu"),
    )),
    "rllib-ppo": Algorithm("rllib-ppo", "policies.rllib_backend:RLlibLearner", "policies.rllib_backend:RLlibPPO"),
}  # fmt: skip
assert set(ALGORITHMS) == set(ALGOS), "every algorithm a run may name has a learner and a policy"



def opponents(env) -> dict[str, type]:
    """The scripted team players of ``env``'s players (name -> ``env -> policy`` factory with a ``team``)."""
    found = players.players_of(env)
    return {} if found is None else {name: player for name, player in found.opponents.items() if player.applies_to(env)}


def learner(spec, run, checkpoint: Path | None, **options):
    """The learner of ``spec.algo`` (``options``: run-time keywords such as a Ray ``address``)."""
    return ALGORITHMS[spec.algo].learner_class()(spec, run, checkpoint, **options)


def steps_granularity(spec) -> int:
    """The agent-steps ``spec.algo`` trains in one indivisible piece (a PPO rollout, one env step
    of every agent): budgets are whole multiples of it. 1 for a learner that does not say."""
    rule = getattr(ALGORITHMS[spec.algo].learner_class(), "steps_granularity", None)
    return 1 if rule is None else int(rule(spec))


def budget(spec, steps: int | None = None) -> int:
    """``steps`` (default: the spec's budget) rounded up to whole pieces of :func:`steps_granularity`."""
    steps = spec.steps if steps is None else steps
    piece = steps_granularity(spec)
    return -(-steps // piece) * piece


def load_policy(algo: str, path: Path):
    """The policy saved at ``path`` by a run of ``algo``."""
    if algo not in ALGORITHMS:
        raise ValueError(f"run: unknown algo {algo!r} in run.json; known algos are {list(ALGOS)}")
    return ALGORITHMS[algo].policy_class().load(path)


def baselines(env) -> dict[str, type]:
    """The reference planners of ``env``'s players that accept it (row name -> ``env -> policy`` factory)."""
    found = players.players_of(env)
    return {} if found is None else {name: planner for name, planner in found.baselines.items() if planner.applies_to(env)}
