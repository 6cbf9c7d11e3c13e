"""The envs the ``marl`` command knows, by short name: one :class:`EnvEntry` each.

An entry carries everything the application and the generic learners need from an env, and
each env declares its entries in its own folder (``envs/<env>/registration.py``, a tuple
``ENTRIES``), which this module finds by walking ``envs/``; so adding an env is one folder,
and no code outside it names the env or imports its modules:

- ``module``: the versioned env module (``parallel_env(**kwargs)``, ``env(**kwargs)``, and,
  where the env has one, a batched ``vector_env(num_envs, **kwargs)``), imported only when
  used, so ``marl --help`` stays fast;
- ``config``: its config dataclass (``"package.module:Class"``); CLI defaults are read
  from its fields, never repeated here;
- ``report``: the module that tells how to read and judge an episode (see :class:`Report`);
- ``options``: its CLI options (:class:`marl.options.Option`), each mapped to a config field;
- ``solver``: where the env has an exact solution (``marl solve NAME``), the module with its
  ``solve(**parameters)`` and the ``OPTIONS`` the command offers for them.

What plays an env (its tabular encoder, reference planners, scripted opponents) is the
policy side's and lives in ``policies/<env>/`` (:mod:`policies.players`). An env's
observation layout is the env's own ``observation_layout`` property
(:class:`envs.base.ObservationLayout`).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Protocol

import envs
from marl.discovery import submodules
from marl.options import FROM_CONFIG, LAYOUT, MAX_CYCLES, Option, config_default  # noqa: F401 (LAYOUT, MAX_CYCLES: for entries)


class Report(Protocol):
    """What an env's ``report`` module provides (e.g. :mod:`envs.warehouse.report`).

    ``HEADLINE``: ``(key, axis label)`` of the episode's headline figure (deliveries per
    episode, hidden fraction), shown on the progress bar and the learning curve.
    """

    HEADLINE: tuple[str, str]

    def headline(self, final_infos: list[dict]) -> float:
        """The headline figure of one finished episode, from its agents' final infos."""

    def matchups(self, trained, trained_name: str, random, env) -> dict[str, Any]:
        """The evaluation's rows: a policy (or ``env -> policy`` factory) per row name."""

    def summarise(self, records: list[dict]) -> dict:
        """The figures of one row, from :func:`marl.evaluate.run_episodes` records."""

    def references(self, env_kwargs: dict) -> dict:
        """Exact yardsticks beside the rows (e.g. ``{"upper_reference": {...}}``), or ``{}``."""

    def table(self, rows: dict[str, dict], references: dict) -> str:
        """The evaluation table (markdown)."""

    def curve_references(self, evaluation: dict) -> dict[str, float]:
        """Horizontal reference lines for the learning curve, by label."""

    # Optional: ``traffic_recorder(env)``, a :class:`marl.heatmap.TrafficRecorder` for the env's
    # plan; with it every evaluated row's traffic is recorded and drawn (``traffic.png``).


@dataclass(frozen=True)
class EnvEntry:
    """One env of the registry; see the module docstring."""

    name: str
    module: str
    config: str
    report: str
    options: tuple[Option, ...] = ()
    solver: str | None = None

    def load(self):
        """The versioned env module."""
        return importlib.import_module(self.module)

    def parallel_env(self, **kwargs):
        return self.load().parallel_env(**kwargs)

    @property
    def has_vector_env(self) -> bool:
        """True when the env module offers a batched ``vector_env`` (:class:`envs.vector.ArenaVectorEnv`)."""
        return callable(getattr(self.load(), "vector_env", None))

    def vector_env(self, num_envs: int, **kwargs):
        return self.load().vector_env(num_envs=num_envs, **kwargs)

    def config_class(self) -> type:
        module, _, name = self.config.partition(":")
        return getattr(importlib.import_module(module), name)

    def load_report(self) -> Report:
        return importlib.import_module(self.report)

    def config_default(self, field: str):
        return config_default(self.config_class(), field)

    def default(self, option: Option):
        return self.config_default(option.field) if option.default is FROM_CONFIG else option.default

    def load_solver(self):
        """The module of the env's exact solution (``solve``, ``OPTIONS``), or None."""
        return None if self.solver is None else importlib.import_module(self.solver)


ENVS: dict[str, EnvEntry] = {}


def register(entry: EnvEntry) -> EnvEntry:
    """Add ``entry`` (or replace the entry of the same name); returns it."""
    ENVS[entry.name] = entry
    return entry


def get(name: str) -> EnvEntry:
    if name not in ENVS:
        raise ValueError(f"env: unknown env {name!r}; known envs are {sorted(ENVS)}")
    return ENVS[name]


def make_parallel_env(env_name: str, env_kwargs: dict):
    """One of our PettingZoo ``ParallelEnv``\\ s by registry name (RLlib's env runners build theirs here)."""
    return get(env_name).parallel_env(**env_kwargs)


def _discover() -> None:
    """Register the ``ENTRIES`` of every env package's ``registration`` module, in package-name order."""
    for module in submodules(envs, "registration"):
        for entry in module.ENTRIES:
            register(entry)


_discover()
