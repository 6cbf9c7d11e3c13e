"""What every marl-arena ParallelEnv shares: named agents with one cached pair of spaces, and one step skeleton.

Every agent of our envs has the same observation and action space (role or
team is an observation feature), so a subclass builds ``_observation_space``
and ``_action_space`` once in ``__init__`` and :class:`SharedSpacesEnv`
answers the per-agent queries, refusing unknown agent names with a clear ValueError.

:class:`ArenaEnv` writes ``step`` / ``render`` / ``close`` once (the idea of
MPE2's ``SimpleEnv``): the guards (no step before ``reset`` or after ``close``,
none on a finished episode, an action dict from live agents), the truncation at
``max_cycles`` and the end of the agent list. Each env supplies only its own parts::

    _parse_actions(actions) -> commands     # validate the dict's values (see _check_action_dict)
    _advance(commands) -> rewards            # (N,) floats: actions -> physics -> bookkeeping; counts the step
    _observe_array(out=None) -> (N, D)       # every agent's observation, written into ``out`` if given
    _infos() -> infos
    _terminated() -> bool                    # optional: the whole episode ends by termination
    _draw() -> RGB array                     # render(), once the guards have passed

The same parts serve :class:`envs.vector.ArenaVectorEnv`, which steps K copies of an env with
arrays in and out and no per-agent dicts.

:class:`ObservationLayout` names the fields of an env's flat observation vector, so
learners (tabular encoders, analysis tools) read a field by name, never by offset.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from marl.validation import check_seed
from marl.window import Window

#: The reset option PettingZoo's ``parallel_api_test`` / ``api_test`` pass (``{"options": 1}``)
#: to check that ``reset`` takes ``options``; envs accept and ignore it, and refuse other unknown keys.
PETTINGZOO_PROBE = "options"


@dataclass(frozen=True)
class ObservationLayout:
    """The named fields of a flat observation vector, in order.

    ``fields``: ``(name, start, size)`` triples that tile the vector. A block of repeated
    slots (one per other agent, say) also names its slot's columns in ``slots``:
    ``{"agents": ("team", "visible", ...)}``. Build one with :meth:`of`.
    """

    fields: tuple[tuple[str, int, int], ...]
    slots: tuple[tuple[str, tuple[str, ...]], ...] = ()

    @classmethod
    def of(cls, *blocks) -> "ObservationLayout":
        """From ``(name, size)`` blocks, or ``(name, count, columns)`` blocks of ``count`` slots
        of ``len(columns)`` values each, laid end to end."""
        fields, slots, start = [], [], 0
        for block in blocks:
            if len(block) == 2:
                name, size = block
            else:
                name, count, columns = block
                size = count * len(columns)
                slots.append((name, tuple(columns)))
            fields.append((name, start, int(size)))
            start += int(size)
        return cls(tuple(fields), tuple(slots))

    @property
    def size(self) -> int:
        return sum(size for _, _, size in self.fields)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _, _ in self.fields)

    def _field(self, name: str) -> tuple[int, int]:
        for field, start, size in self.fields:
            if field == name:
                return start, size
        raise ValueError(f"observation field: no field {name!r}; fields are {list(self.names)}")

    def start(self, name: str) -> int:
        return self._field(name)[0]

    def slice(self, name: str) -> slice:
        start, size = self._field(name)
        return slice(start, start + size)

    def columns(self, name: str) -> tuple[str, ...]:
        """The column names of one slot of the repeated block ``name``."""
        for block, columns in self.slots:
            if block == name:
                return columns
        raise ValueError(f"observation field: {name!r} is not a block of slots; blocks are {[b for b, _ in self.slots]}")

    def column(self, name: str, column: str) -> int:
        """The index of ``column`` within one slot of block ``name``."""
        columns = self.columns(name)
        if column not in columns:
            raise ValueError(f"observation field: slots of {name!r} have no column {column!r}; columns are {list(columns)}")
        return columns.index(column)

    def take(self, observations: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of a (batch, size) observation array: (batch, size) for a plain
        field, (batch, count, columns) for a block of slots."""
        obs = np.atleast_2d(observations)[:, self.slice(name)]
        for block, columns in self.slots:
            if block == name:
                return obs.reshape(len(obs), -1, len(columns))
        return obs


class SharedSpacesEnv(ParallelEnv):
    """A ParallelEnv whose agents all share ``_observation_space`` and ``_action_space``."""

    _observation_space: spaces.Space
    _action_space: spaces.Space

    @staticmethod
    def _build_config(config_class, kwargs: dict):
        """``config_class(**kwargs)``, with a clear ValueError for an unknown keyword."""
        known = [f.name for f in dataclasses.fields(config_class)]
        unknown = sorted(set(kwargs) - set(known))
        if unknown:
            raise ValueError(f"{unknown[0]}: not a keyword of this env; its keywords are {known}")
        return config_class(**kwargs)

    #: The keys ``reset(options=...)`` understands; a subclass lists its own.
    reset_options: tuple[str, ...] = ()

    @classmethod
    def _options_dict(cls, options) -> dict:
        """A copy of ``reset``'s ``options`` (``{}`` for None); a ValueError for anything but a
        dict, or for a key the env does not list in ``reset_options`` (a typo must not leave an
        option unset silently). The one exception is PettingZoo's API-test probe
        ``{"options": 1}`` (:data:`PETTINGZOO_PROBE`), which every env must accept and ignore."""
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise ValueError(f"options: must be a dict (or None), got {type(options).__name__} {options!r}")
        for key in options:
            if key not in cls.reset_options and key != PETTINGZOO_PROBE:
                raise ValueError(f"options: {key!r} is not an option of this env; its options are {list(cls.reset_options)}")
        return dict(options)

    def _check_options(self, options) -> dict:
        """``options`` checked whole (keys and values) without changing the env: what ``reset``
        and :meth:`envs.vector.ArenaVectorEnv.set_options` call before anything else. A
        subclass extends it with the checks of its values."""
        return self._options_dict(options)

    def _checked_knob(self, name: str, value):
        """``value`` for the curriculum knob ``name`` (one the env lists in ``knobs``), checked
        without setting it, so that :meth:`envs.vector.ArenaVectorEnv.set_knobs` can check
        every value before it sets any. An env with knobs overrides it."""
        return value

    def _seed_rng(self, seed) -> None:
        """Start the env's one random stream from ``seed``, or keep it going when ``seed`` is None."""
        seed = check_seed(seed)
        if seed is not None or not hasattr(self, "_rng"):
            self._rng = np.random.default_rng(seed)

    def _set_agents(self, names: list[str]) -> None:
        self.possible_agents = list(names)
        self._agent_index = {name: i for i, name in enumerate(self.possible_agents)}
        self.agents: list[str] = []

    def _check_agent(self, agent: str) -> int:
        """The index of ``agent``; a ValueError listing the agents if there is no such agent."""
        try:
            return self._agent_index[agent]
        except (KeyError, TypeError):
            raise ValueError(f"agent: unknown agent {agent!r}; agents are {self.possible_agents}") from None

    def observation_space(self, agent: str) -> spaces.Space:
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Space:
        self._check_agent(agent)
        return self._action_space


class BatchSlot:
    """An env that is one arena of a batch: slot ``_slot`` of ``_batch`` (the warehouse's
    :class:`envs.warehouse.fleet.WarehouseFleet`, hide-and-seek's
    :class:`envs.hide_and_seek.arenas.HideAndSeekArenas`), whose arrays hold every arena's state
    with the arena as their first dimension, so one step pipeline serves the parallel env (a batch
    of one, made at ``__init__``) and the vector env (K envs joined into one batch by the batch's
    ``join``). The batch keeps each slot's Pymunk arena in ``arenas``; ``_started`` says whether
    this env's slot has an episode (reset, not yet closed). Put it before :class:`ArenaEnv` in the
    bases: its ``arena`` is the batch's."""

    _started = False

    def attach(self, batch, k: int) -> None:
        """Be arena ``k`` of ``batch`` from now on (the batch's ``join``, before any reset)."""
        if self._started:
            raise ValueError("batch: an env joins a batch before its first reset")
        self._batch, self._slot = batch, k

    @property
    def arena(self):
        """This env's Pymunk arena (None before reset and after close)."""
        return self._batch.arenas[self._slot] if self._started else None

    @arena.setter
    def arena(self, value) -> None:
        if value is not None:
            raise ValueError("arena: an env builds its own arena at reset; it can only be closed (set to None)")
        self._started = False


class ArenaEnv(SharedSpacesEnv):
    """The step skeleton of an env on a :class:`marl.arena.Arena` (see the module docstring).

    A subclass sets ``config`` (with ``max_cycles`` and ``render_mode``), ``arena``
    (None until ``reset``) and ``_step_count`` (env steps taken this episode, which its
    ``_advance`` increments).
    """

    arena = None
    render_mode: str | None = None
    _step_count: int = 0

    def step(self, actions: dict):
        self._require_reset("step()")
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        if not isinstance(actions, dict):
            raise ValueError(f"actions: must be a dict from agent name to action, got {type(actions).__name__}")
        rewards = dict(zip(self.possible_agents, self._advance(self._parse_actions(actions)).tolist()))
        observations = self._observe()
        terminated = self._terminated()
        truncated = self._step_count >= self.config.max_cycles
        terminations = dict.fromkeys(self.possible_agents, terminated)
        truncations = dict.fromkeys(self.possible_agents, truncated)
        infos = self._infos()
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()  # a window shows every step, as Gymnasium's human mode does
        return observations, rewards, terminations, truncations, infos

    def _check_action_dict(self, actions: dict) -> None:
        """Every key an agent of this env, every live agent present: a ValueError naming the offender."""
        for agent in actions:
            self._check_agent(agent)
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: missing an action for {missing}; every live agent must act")

    def _observe(self) -> dict[str, np.ndarray]:
        """Every agent's observation, by agent name (rows of :meth:`_observe_array`)."""
        return dict(zip(self.possible_agents, self._observe_array()))

    def _terminated(self) -> bool:
        """True when the step just taken ended the episode by termination (default: never)."""
        return False

    def render(self):
        """An RGB array (H, W, 3) of the current state, drawn headless; None without a render mode.
        ``render_mode="human"`` shows the frame in a window (:mod:`marl.window`) and returns None."""
        if self.render_mode is None:
            return None
        self._require_reset("render()")
        frame = self._draw()
        if self.render_mode != "human":
            return frame
        if getattr(self, "_window", None) is None:
            self._window = Window(self.metadata["name"], self.metadata.get("render_fps", 10))
        self._window.show(frame)
        return None

    def _require_reset(self, what: str) -> None:
        """A RuntimeError saying to call reset() first, while there is no episode (before any reset, after close)."""
        if self.arena is None:
            raise RuntimeError(f"{what} called before reset() (or after close()); call reset() first")

    def close(self) -> None:
        self.arena = None
        if getattr(self, "_window", None) is not None:
            self._window.close()
            self._window = None

    # --- what each env supplies ---------------------------------------------------------

    def _parse_actions(self, actions: dict):
        raise NotImplementedError

    def _advance(self, commands) -> np.ndarray:
        raise NotImplementedError

    def _observe_array(self, out: np.ndarray | None = None) -> np.ndarray:
        raise NotImplementedError

    def _infos(self) -> dict[str, dict]:
        raise NotImplementedError

    def _draw(self) -> np.ndarray:
        raise NotImplementedError


def needs_reset(method):
    """Guard an :class:`ArenaEnv` method or property that reads the episode's state:
    before ``reset()`` or after ``close()`` it raises the same RuntimeError as ``step()``."""
    what = f"{method.__name__}()" if method.__name__ == "kpis" else method.__name__

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        self._require_reset(what)
        return method(self, *args, **kwargs)

    return guarded


def aec(parallel_env_fn, **kwargs):
    """The AEC version of a parallel env, through PettingZoo's ``parallel_to_aec``."""
    from pettingzoo.utils import parallel_to_aec

    return parallel_to_aec(parallel_env_fn(**kwargs))
