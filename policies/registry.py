"""The algorithms a run may name, and the reference policies an evaluation sets beside them.

:data:`ALGORITHMS` maps each algorithm name of :data:`policies.training.ALGOS` to its
:class:`~policies.base.Learner` and its :class:`~policies.base.Policy` class, so the run
orchestration (``marl/app``) knows no algorithm by name: :func:`learner` builds the
learner of a spec, :func:`load_policy` reads back what a run saved.

:data:`BASELINES` are the reference planners an evaluation table shows beside the
trained policy and random play; each says for itself which envs it serves
(``applies_to(env)``), so no env is named here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from policies.iql import IndependentQ, IQLLearner
from policies.planner import ValueIterationPolicy
from policies.ppo import PPOLearner, SharedPPO
from policies.scripted import ChasingSeekers, FortBuildingHiders, HidingHiders, RaidingSeekers
from policies.training import ALGOS


@dataclass(frozen=True)
class Algorithm:
    """learner / policy: ``"module:Class"`` paths or the classes themselves (Ray's are imported
    only when used: the optional extra 'distributed')."""

    learner: object
    policy: object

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


ALGORITHMS: dict[str, Algorithm] = {
    "iql": Algorithm(IQLLearner, IndependentQ),
    "ppo": Algorithm(PPOLearner, SharedPPO),
    "rllib-ppo": Algorithm("policies.rllib_backend:RLlibLearner", "policies.rllib_backend:RLlibPPO"),
}
assert set(ALGORITHMS) == set(ALGOS), "every algorithm a run may name has a learner and a policy"

#: Reference planners, by evaluation-table row name.
BASELINES: dict[str, type] = {
    # Each robot follows the exact single-robot optimum and ignores the others: the cost of congestion.
    "value iteration (each robot alone)": ValueIterationPolicy,
}


#: Scripted team players (hide-and-seek's reference opponents), by short name; each plays
#: one team (its ``team``) and says which envs it serves (``applies_to(env)``).
OPPONENTS: dict[str, type] = {
    "chasing": ChasingSeekers,
    "raiding": RaidingSeekers,
    "hiding": HidingHiders,
    "fort-building": FortBuildingHiders,
}


def opponents(env) -> dict[str, type]:
    """The scripted team players that serve ``env`` (name -> ``env -> policy`` factory with a ``team``)."""
    return {name: player for name, player in OPPONENTS.items() if player.applies_to(env)}


def learner(spec, run, checkpoint: Path | None, **options):
    """The learner of ``spec.algo`` (``options``: run-time keywords such as a Ray ``address``)."""
    return ALGORITHMS[spec.algo].learner_class()(spec, run, checkpoint, **options)


def load_policy(algo: str, path: Path):
    """The policy saved at ``path`` by a run of ``algo``."""
    if algo not in ALGORITHMS:
        raise ValueError(f"run: unknown algo {algo!r} in run.json; known algos are {list(ALGOS)}")
    return ALGORITHMS[algo].policy_class().load(path)


def baselines(env) -> dict[str, type]:
    """The reference planners that serve ``env`` (row name -> ``env -> policy`` factory)."""
    return {name: planner for name, planner in BASELINES.items() if planner.applies_to(env)}
