"""The envs the ``marl`` command knows, by short name: one :class:`EnvEntry` each.

An entry carries everything the application needs from an env, and the env supplies it
from its own package, so adding an env is one folder plus one :func:`register` call:

- ``module``: the versioned env module (``parallel_env(**kwargs)``, ``env(**kwargs)``, and,
  where the env has one, a batched ``vector_env(num_envs, **kwargs)``), imported only when
  used, so ``marl --help`` stays fast;
- ``config``: its config dataclass (``"package.module:Class"``); CLI defaults are read
  from its fields, never repeated here;
- ``report``: the module that tells how to read and judge an episode (see :class:`Report`);
- ``options``: its CLI options (:class:`marl.options.Option`), each mapped to a config field.

An env's observation layout is the env's own ``observation_layout`` property
(:class:`envs.base.ObservationLayout`).
"""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from marl import floorplan
from marl.options import FROM_CONFIG, Option, config_default, flag_named
from marl.options import add_options as add_option_groups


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

    def check_kwargs(self, kwargs: dict) -> None:
        """Build the config of ``kwargs`` once, so a bad value is refused before anything runs, and in
        the words the user typed: a config field that a CLI option sets is named by its flag
        (``--robots: must lie in ...``, not ``n_robots: ...``)."""
        try:
            self.config_class()(**kwargs)
        except ValueError as error:
            raise ValueError(self.in_flag_words(str(error))) from None

    def in_flag_words(self, message: str) -> str:
        """``message`` with the config fields the CLI options set named by their flags."""
        return flag_named(message, self.options)

    def kwargs(self, args: argparse.Namespace, train: bool = False) -> dict:
        """The ``parallel_env`` keywords of parsed CLI arguments: the evaluated env's, or
        (``train=True``) the training-only overrides."""
        out = {}
        for option in self.options:
            if option.train_only != train:
                continue
            value = getattr(args, option.dest, None)
            default = self.default(option)
            if value is None:
                value = default
            if isinstance(default, bool) and not value:
                continue  # flags are recorded only when given
            if option.train_only and value == self.config_default(option.field):
                continue  # a training override equal to the env's own value changes nothing
            if isinstance(value, str) and option.parse is not None:
                value = option.parse(value)
            out[option.field] = value
        return out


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


def add_options(parser: argparse.ArgumentParser, train: bool = False) -> None:
    """Every registered env's CLI options (training-only ones too when ``train``), each flag once."""
    add_option_groups(parser, ENVS.values(), "options of every env", keep=lambda option: train or not option.train_only)


def layout_argument(value: str):
    """A built-in layout name, or the path of a text file holding a floor plan (returned as its rows).

    Rows, not text, so that a one-row plan is never mistaken for a layout name
    and run.json can record the plan itself.
    """
    path = Path(value)
    if path.suffix == ".txt" or path.is_file():
        if not path.is_file():
            raise ValueError(f"--layout: no such floor-plan file {value!r}")
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"--layout: cannot read floor-plan file {value!r} ({error})") from None
        return list(floorplan.parse(text, name=path.stem, extra_chars="").rows)
    return value


def _integer(flag: str, value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"{flag}: must be an integer, got {value!r}") from None


LAYOUT = Option("--layout", "layout", "built-in layout or a plan file", parse=layout_argument)
MAX_CYCLES = Option("--max-cycles", "max_cycles", "steps per episode")

register(EnvEntry(
    name="warehouse",
    module="envs.warehouse_v0",
    config="envs.warehouse.config:WarehouseConfig",
    report="envs.warehouse.report",
    options=(
        LAYOUT,
        Option("--robots", "n_robots", "fleet size"),
        MAX_CYCLES,
        Option("--slip", "slip", "probability of veering to each side"),
        Option("--agent-id", "agent_id", "observations end with a one-hot robot id (for a shared policy)"),
        Option("--task", "task", "continuing (parts never run out) or batch (--parts parts; the episode ends when all are delivered)"),
        Option("--parts", "n_parts", "parts in the batch (--task batch only)", parse=lambda value: _integer("--parts", value)),
        Option("--shaping", "shaping", "potential-based shaping while training, 0 = off", train_only=True, default=0.02),
    ),
))  # fmt: skip
HIDE_AND_SEEK_OPTIONS = (
    LAYOUT,
    Option("--hiders", "n_hiders", "hider team size"),
    Option("--seekers", "n_seekers", "seeker team size"),
    Option("--boxes", "n_boxes", "movable boxes"),
    MAX_CYCLES,
    Option("--prep-fraction", "prep_fraction", "share of the episode seekers are frozen"),
    Option("--rays", "n_rays", "range-finder rays per agent"),
)
# `marl train hide_and_seek` is v1, the game where forts can emerge; v0 stays for its old runs.
register(EnvEntry(
    name="hide_and_seek",
    module="envs.hide_and_seek_v1",
    config="envs.hide_and_seek.config:HideAndSeekConfig",
    report="envs.hide_and_seek.report",
    options=(*HIDE_AND_SEEK_OPTIONS, Option("--random-doors", "random_doors", "redraw the room's doors (1 or 2) at every reset")),
))  # fmt: skip
register(EnvEntry(
    name="hide_and_seek_v0",
    module="envs.hide_and_seek_v0",
    config="envs.hide_and_seek.config:HideAndSeekV0Config",
    report="envs.hide_and_seek.report",
    options=HIDE_AND_SEEK_OPTIONS,
))  # fmt: skip
