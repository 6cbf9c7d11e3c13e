"""What plays each env, found in the env's own policy package (``policies/<env>/players.py``).

An env's policy package says, in one :class:`EnvPlayers` named ``PLAYERS``, which envs it
serves (their PettingZoo ``metadata["name"]``) and what the generic learners and the app
need from it: the tabular state encoder, the reference planners an evaluation table sets
beside the trained policy, and the scripted team players (opponents). This module finds
those packages by walking ``policies/`` for subpackages with a ``players`` module, so no
code outside an env's folders names the env or imports its modules; adding an env's
players is one folder.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache

import policies
from marl.discovery import submodules


@dataclass(frozen=True)
class EnvPlayers:
    """envs: the ``metadata["name"]`` of every env these players serve (``"warehouse_v0"``).
    encoder: the tabular state encoder class (``kind``, ``for_env(env, **options)``,
    ``to_dict()``), or None. baselines: evaluation-table row name -> ``env -> policy`` factory
    (each may refuse an env it cannot play through ``applies_to(env)``). opponents: short name
    -> scripted team player (``env -> policy`` with a ``team``). moved_modules: old module path
    -> new one, for files saved before a module moved (pickled class references)."""

    envs: tuple[str, ...]
    encoder: type | None = None
    baselines: Mapping[str, type] = field(default_factory=dict)
    opponents: Mapping[str, type] = field(default_factory=dict)
    moved_modules: Mapping[str, str] = field(default_factory=dict)


@cache
def all_players() -> tuple[EnvPlayers, ...]:
    """Every env policy package's ``PLAYERS``, in package-name order."""
    return tuple(module.PLAYERS for module in submodules(policies, "players"))


def players_of(env) -> EnvPlayers | None:
    """The players of ``env`` (by its ``metadata["name"]``), or None when no package serves it."""
    name = getattr(env, "metadata", {}).get("name")
    for players in all_players():
        if name in players.envs:
            return players
    return None


def encoders() -> dict[str, type]:
    """Every registered tabular encoder class, by its ``kind``."""
    return {players.encoder.kind: players.encoder for players in all_players() if players.encoder is not None}


def moved_modules() -> dict[str, str]:
    """Old module path -> new one, over every env's players."""
    out: dict[str, str] = {}
    for players in all_players():
        out.update(players.moved_modules)
    return out


@contextmanager
def old_module_paths() -> Iterator[None]:
    """While a saved model loads, every moved module answers to its old path too.

    A pickled class is found by its module's path; a policy saved before the module moved
    (:attr:`EnvPlayers.moved_modules`) still loads. The aliases go when the block ends."""
    added = []
    for old, new in moved_modules().items():
        if old not in sys.modules:
            sys.modules[old] = importlib.import_module(new)
            added.append(old)
    try:
        yield
    finally:
        for old in added:
            sys.modules.pop(old, None)
