"""K copies of an env stepped as one batch: a ``gymnasium.vector.VectorEnv`` whose slots are the agents.

:class:`ArenaVectorEnv` holds K :class:`envs.base.ArenaEnv` arenas and drives their
array-level parts (``_advance``, ``_observe_array``) directly, so a step takes one
(K*N,) or (K*N, d) action array and gives (K*N, D) observations and (K*N,) rewards,
terminations and truncations, with no per-agent dicts and no PettingZoo / SuperSuit
wrappers on the hot path. Slot ``k * N + i`` is agent ``possible_agents[i]`` of arena
``k``: the order SuperSuit's ``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(env), K)``
gives, so a policy trained on either reads the same slots.

An env class may name a ``batch_stepper`` (the warehouse's :class:`envs.warehouse.fleet.
WarehouseFleet`, hide-and-seek's :class:`envs.hide_and_seek.arenas.HideAndSeekArenas`): its
``join(envs)`` makes the K envs the arenas of one batch, which then steps them together
through the same code a single env's step runs (a single env is a batch of one); other envs
are stepped arena by arena through the same ``_advance`` / ``_observe_array`` their ``step`` uses. Each arena keeps its own Pymunk
space: K arenas in one space would have to be offset from each other so that they cannot
touch, and an offset changes the floating-point rounding of every coordinate, so the batch
would no longer play the parallel env's trajectories to the bit.

- **Seeding**: ``reset(seed=s)`` resets arena k with seed ``s + k`` (a list gives each its
  own); given the same actions, arena k then plays exactly the episode of
  ``parallel_env(...).reset(seed=s + k)``; later episodes continue each arena's own
  random stream, as a parallel env reset without a seed does.
- **Autoreset** (``autoreset_mode`` and ``metadata["autoreset_mode"]`` are ``SAME_STEP``, as
  SB3 and SuperSuit expect): when an arena's episode ends, the step returns the first observation of its
  next episode in its slots, and ``infos`` carries ``final_obs`` / ``final_info`` (with the
  masks ``_final_obs`` / ``_final_info``) for those slots: the episode's last observation
  and each agent's final info, which holds the env's KPIs (``kpis``, where the env has
  them) and, for every agent of the arena, the whole arena's ``episode_return`` (mean
  over its agents) and ``episode_length``.
- **Episode-level options** go through ``set_options``: the options every later reset of
  every arena passes to the env. **Curriculum knobs** (attributes an env names in its
  ``knobs``, such as hide-and-seek's ``box_at_door_probability``) go through ``set_knobs``,
  for every arena or each its own value; they apply from each arena's next episode, and a
  finished episode's final info carries the values it was played with (``knobs``).
- **with_state**: each slot's observation is the agent's observation followed by the env's
  ``state()`` (the same for every agent of the arena), for a critic that reads the whole
  state (:mod:`policies.hide_and_seek.selfplay`); ``actor_size`` is where the state begins. It is the
  vector :func:`policies.hide_and_seek.selfplay.StateObservations` gives through SuperSuit, value for value.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from marl.validation import check_integer_at_least, check_seed, is_number


class ArenaVectorEnv(VectorEnv):
    """``num_envs`` arenas of ``env_fn()`` as one vector env of ``num_envs * n_agents`` slots."""

    def __init__(self, env_fn, num_envs: int, with_state: bool = False):
        check_integer_at_least("num_envs", num_envs, 1)
        if not isinstance(with_state, (bool, np.bool_)):
            raise ValueError(f"with_state: must be True or False, got {with_state!r}")
        self.envs = [env_fn() for _ in range(num_envs)]
        first = self.envs[0]
        if first.render_mode is not None:
            raise ValueError(f"render_mode: a vector env does not render, got {first.render_mode!r}; render a parallel_env")
        self.possible_agents = list(first.possible_agents)
        self.num_arenas, self.agents_per_arena = num_envs, len(self.possible_agents)
        self.num_envs = num_envs * self.agents_per_arena
        agent = self.possible_agents[0]
        self.single_observation_space = first.observation_space(agent)
        self.actor_size = int(self.single_observation_space.shape[0])
        self.with_state = bool(with_state)
        if self.with_state:
            state = getattr(first, "state_space", None)
            if not isinstance(state, spaces.Box) or not isinstance(self.single_observation_space, spaces.Box):
                raise ValueError(f"with_state: needs an env with Box observations and a Box state_space (state()), got {type(first).__name__}")
            own = self.single_observation_space
            self.single_observation_space = spaces.Box(
                np.concatenate([own.low, state.low]), np.concatenate([own.high, state.high]), dtype=np.float32
            )
        self.single_action_space = first.action_space(agent)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**first.metadata, "autoreset_mode": AutoresetMode.SAME_STEP}
        self.autoreset_mode = AutoresetMode.SAME_STEP  # where gymnasium's own vector envs say it (TorchRL reads it)
        self.render_mode = None
        self._obs = np.zeros((self.num_envs, *self.single_observation_space.shape), dtype=self.single_observation_space.dtype)
        self._rewards = np.zeros(self.num_envs)
        self._returns = np.zeros(num_envs)  # running mean return per agent of each arena's episode
        self._lengths = np.zeros(num_envs, dtype=np.int64)
        self._options: dict | None = None
        self._knob_names = tuple(getattr(first, "knobs", ()))
        self._episode_knobs: list[dict] = [{} for _ in range(num_envs)]  # each arena's knobs at its last reset
        self._commands = _action_checker(self.single_action_space, self.num_envs, self.agents_per_arena)
        stepper = getattr(type(first), "batch_stepper", None)
        self._batch = None if stepper is None else stepper.join(self.envs)  # the envs are the batch's arenas
        self.closed = False

    @property
    def config(self):
        """The config every arena was built with."""
        return self.envs[0].config

    def set_options(self, options: dict | None) -> None:
        """The ``options`` every later reset of every arena passes to the env (None: none).
        They are checked here, whole, by the env's own ``_check_options`` (the same errors as
        its ``reset``): a bad key or value raises and leaves the options as they were."""
        self._options = None if options is None else self.envs[0]._check_options(options)

    def _slots(self, k: int) -> slice:
        n = self.agents_per_arena
        return slice(k * n, (k + 1) * n)

    def reset(self, *, seed=None, options=None):
        """Reset every arena: arena k with seed ``seed + k`` (or ``seed[k]``; None continues its stream)."""
        seeds = self._seeds(seed)
        if options is not None:
            self.set_options(options)  # (checked before any arena changes)
        for k, env in enumerate(self.envs):
            self._reset_arena(k, env, seeds[k])
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return self._obs.copy(), {}

    def _seeds(self, seed) -> list:
        """One seed (or None) per arena from ``reset``'s ``seed``: None, an int >= 0, or a list /
        tuple / 1-d integer array of one such seed per arena; anything else (a float, a str)
        a ValueError naming ``seed``."""
        what = f"None, an integer >= 0, or a sequence of {self.num_arenas} such seeds (one per arena)"
        if seed is None or is_number(seed, integer=True):
            if seed is not None and seed < 0:
                raise ValueError(f"seed: must be {what}, got {seed!r}")
            return [None if seed is None else int(seed) + k for k in range(self.num_arenas)]
        if not isinstance(seed, (list, tuple, np.ndarray)) or np.ndim(seed) != 1:
            raise ValueError(f"seed: must be {what}, got {type(seed).__name__} {seed!r}")
        seeds = list(seed)
        if len(seeds) != self.num_arenas:
            raise ValueError(f"seed: need one seed per arena ({self.num_arenas}), got {len(seeds)}")
        return [check_seed(s, name=f"seed[{k}]") for k, s in enumerate(seeds)]

    def set_knobs(self, knobs: dict, arenas=None) -> None:
        """Set curriculum knobs (names the env lists in ``knobs``) on every arena, or on ``arenas``
        (indices); a value may be one number for all or a sequence of one per arena chosen.
        Each applies from that arena's next episode (its next reset)."""
        if not isinstance(knobs, dict):
            raise ValueError(f"knobs: must be a dict from knob name to value, got {type(knobs).__name__}")
        allowed = self._knob_names
        chosen = self._arena_indices(arenas)
        plan = []  # (arena, knob, value): every value checked before any arena changes
        for name, value in knobs.items():
            if name not in allowed:
                raise ValueError(f"knobs: {name!r} is not a knob of this env; its knobs are {list(allowed)}")
            values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value] * len(chosen)
            if len(values) != len(chosen):
                raise ValueError(f"knobs[{name!r}]: need one value per arena chosen ({len(chosen)}), got {len(values)}")
            plan += [(k, name, v) for k, v in zip(chosen, values)]
        checked = [(k, name, self.envs[k]._checked_knob(name, v)) for k, name, v in plan]
        for k, name, v in checked:
            setattr(self.envs[k], name, v)

    def _arena_indices(self, arenas) -> list[int]:
        """``set_knobs``'s ``arenas`` (None: all) as a list of arena indices, each an integer in range."""
        if arenas is None:
            return list(range(self.num_arenas))
        last = self.num_arenas - 1
        if not isinstance(arenas, (list, tuple, range, np.ndarray)) or np.ndim(arenas) != 1:
            raise ValueError(f"arenas: must be None or a sequence of arena indices (integers in [0, {last}]), got {arenas!r}")
        for k in arenas:
            if not is_number(k, integer=True) or not 0 <= k <= last:
                raise ValueError(f"arenas: every index must be an integer in [0, {last}], got {k!r}")
        return [int(k) for k in arenas]

    def knob_values(self, name: str) -> list:
        """The knob ``name`` of every arena, in arena order."""
        if name not in self._knob_names:
            raise ValueError(f"name: {name!r} is not a knob of this env; its knobs are {list(self._knob_names)}")
        return [getattr(env, name) for env in self.envs]

    def _reset_arena(self, k: int, env, seed) -> None:
        env.reset(seed=seed, options=self._options)
        if self._knob_names:
            self._episode_knobs[k] = {name: getattr(env, name) for name in self._knob_names}
        slots = self._slots(k)
        env._observe_array(self._obs[slots, : self.actor_size])
        if self.with_state:
            self._obs[slots, self.actor_size :] = env.state()

    def step(self, actions):
        commands = self._commands(actions)
        n = self.agents_per_arena
        if self._batch is not None:
            self._rewards[:] = self._batch.advance(commands)
            self._batch.observe(self._obs[:, : self.actor_size])
            if self.with_state:
                self._batch.state(self._obs[:, self.actor_size :])
            truncated = self._batch.truncated()
            terminated = self._batch.terminated()
        else:
            terminated = np.zeros(self.num_arenas, dtype=bool)
            truncated = np.zeros(self.num_arenas, dtype=bool)
            for k, env in enumerate(self.envs):
                slots = self._slots(k)
                self._rewards[slots] = env._advance(commands[slots].copy())
                env._observe_array(self._obs[slots, : self.actor_size])
                if self.with_state:
                    self._obs[slots, self.actor_size :] = env.state()
                terminated[k] = env._terminated()
                truncated[k] = env._step_count >= env.config.max_cycles
        self._returns += self._rewards.reshape(self.num_arenas, n).mean(axis=1)
        self._lengths += 1
        ended = np.flatnonzero(terminated | truncated).tolist()
        infos = self._finish(ended) if ended else {}
        return self._obs.copy(), self._rewards.copy(), np.repeat(terminated, n), np.repeat(truncated, n), infos

    def _finish(self, ended: list[int]) -> dict:
        """Final observations and infos of the arenas whose episode just ended; reset them."""
        final_obs = np.empty(self.num_envs, dtype=object)
        final_info = np.empty(self.num_envs, dtype=object)
        mask = np.zeros(self.num_envs, dtype=bool)
        for k in ended:
            env = self.envs[k]
            slots = self._slots(k)
            episode = {"episode_return": float(self._returns[k]), "episode_length": int(self._lengths[k])}
            if hasattr(env, "kpis"):
                episode["kpis"] = env.kpis()
            if self._knob_names:
                episode["knobs"] = dict(self._episode_knobs[k])
            infos = env._infos()
            for slot, agent in zip(range(slots.start, slots.stop), self.possible_agents):
                final_obs[slot] = self._obs[slot].copy()
                final_info[slot] = {**infos[agent], **episode}
            mask[slots] = True
            self._returns[k], self._lengths[k] = 0.0, 0
            self._reset_arena(k, env, None)
        return {"final_obs": final_obs, "_final_obs": mask, "final_info": final_info, "_final_info": mask}

    def __getstate__(self) -> dict:
        # The action checker is a closure (it does not pickle): made anew from the space on unpickling.
        return {name: value for name, value in self.__dict__.items() if name != "_commands"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._commands = _action_checker(self.single_action_space, self.num_envs, self.agents_per_arena)

    def close_extras(self, **kwargs) -> None:
        for env in getattr(self, "envs", ()):  # (none when construction failed)
            env.close()


def _action_checker(space: spaces.Space, num_slots: int, per_arena: int):
    """A function from the user's actions to a validated (num_slots, ...) command array for ``space``."""
    if isinstance(space, spaces.Discrete):
        low, high = int(space.start), int(space.start + space.n)

        def check(actions):
            a = np.asarray(actions)
            if a.shape != (num_slots,) or a.dtype.kind not in "iu":
                if a.shape == (num_slots,) and a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
                    a = a.astype(np.int64)
                else:
                    raise ValueError(f"actions: must be {num_slots} integers (one per slot), got shape {a.shape} of {a.dtype}")
            if a.size and (a.min() < low or a.max() >= high):
                raise ValueError(f"actions: every action must lie in [{low}, {high - 1}], got values from {a.min()} to {a.max()}")
            return a.astype(np.int64, copy=False) - low

        return check
    if isinstance(space, spaces.MultiDiscrete):
        nvec, start = np.asarray(space.nvec, dtype=np.int64), np.asarray(space.start, dtype=np.int64)
        shape = (num_slots, *nvec.shape)

        def check(actions):
            a = np.asarray(actions)
            if a.shape != shape or a.dtype.kind not in "iu":
                raise ValueError(f"actions: must be integers of shape {shape}, got shape {a.shape} of {a.dtype}")
            rel = a.astype(np.int64) - start
            if np.count_nonzero((rel < 0) | (rel >= nvec)):
                raise ValueError(f"actions: every row must lie in MultiDiscrete({nvec.tolist()})")
            return rel

        return check
    if isinstance(space, spaces.Box):
        shape = (num_slots, *space.shape)
        low, high = space.low.astype(np.float64), space.high.astype(np.float64)

        def check(actions):
            a = np.asarray(actions)
            if a.shape != shape or a.dtype.kind not in "iuf":
                raise ValueError(f"actions: must be numbers of shape {shape}, got shape {a.shape} of {a.dtype}")
            a = a.astype(np.float64)
            if not np.all(np.isfinite(a)) or np.any(a < low) or np.any(a > high):
                raise ValueError(f"actions: every action must be finite and lie in [{space.low.min()}, {space.high.max()}]")
            return a

        return check
    raise ValueError(f"env: a vector env needs Discrete, MultiDiscrete or Box actions, the env has {space}")


def vector_env(env_class, num_envs: int = 16, with_state: bool = False, **env_kwargs) -> ArenaVectorEnv:
    """``num_envs`` arenas of ``env_class(**env_kwargs)`` as an :class:`ArenaVectorEnv`."""
    return ArenaVectorEnv(lambda: env_class(**env_kwargs), num_envs, with_state)
