"""warehouse_v0: a fleet of robots carries garment parts from Cutting to Makeup.

Description
    A PettingZoo ``ParallelEnv`` on a Pymunk arena built from a text floor
    plan. Robots are dynamic circles driven by a pivot joint; walls, racks and
    other robots stop them by real collisions. An empty robot that *enters* a
    Cutting cell (``C``) picks up a garment part; a loaded robot that enters a
    Makeup cell (``M``) delivers it. The goal: as many deliveries as possible,
    as fast as possible.

Action Space
    ``Discrete(5)`` (default): 0 stay, 1 north, 2 south, 3 west, 4 east. One
    env step is one grid move executed by the physics: the shared motion model
    (:mod:`marl.motion`) picks the actual direction (intended with probability
    ``1 - 2*slip``, each side with ``slip``), the robot is driven to that
    neighbour's centre for ``move_substeps`` substeps, and counts as having
    moved only if it got within ``arrival_tolerance`` of it; then it settles
    on its (new or old) cell's centre for ``settle_substeps``. A move into a
    wall, a rack, or a robot that does not give way leaves it in its cell.
    A robot's cell is always the cell its centre is in: one shoved across a
    border by others has changed cell (and may pick up or deliver there).

    ``continuous=True``: ``Box(-1, 1, (2,))``, the desired velocity (x east,
    y south) as a fraction of top speed, held for the whole env step; a
    vector longer than 1 (a diagonal) is shortened to top speed, and a robot
    a wall held back does not race to catch up afterwards.

Observation Space
    ``Box(float32, (obs_size,))``, the same for every robot, built from state:

    ====================  ======  ====================================================
    field                 size    meaning
    ====================  ======  ====================================================
    position              2       own centre, x / width and y / height, in [0, 1]
    velocity              2       own velocity / top speed, clipped to [-2, 2]
    loaded                1       1 when carrying a part
    target vector         2       to the nearest target station's centre (Cutting
                                  when empty, Makeup when loaded, nearest by path),
                                  divided by max(width, height)
    target path length    1       path length to it in cells / (width * height)
    rays: static          n_rays  distance to the nearest wall/rack / ray_range
    rays: robots          n_rays  distance to the nearest other robot / ray_range
    neighbours            3 * k   k nearest other robots: dx, dy (divided by
                                  max(width, height)) and 1 if present (else 0, 0, 0)
    robot id              N       only with ``agent_id=True``: one-hot of the robot's
                                  index, so one shared network can tell robots apart
    ====================  ======  ====================================================

    Rays are cast from the robot's centre in world directions
    ``2*pi*i/n_rays`` (0 = east, then towards north).

Rewards
    Per robot, per step: ``living_penalty`` + ``delivery_reward`` per part
    delivered + ``collision_penalty`` per collision begun (robot-wall or
    robot-robot). Learners may opt in to potential-based ``shaping``
    (0 by default; see the config).

Episode End
    ``task="continuing"`` (default): Cutting never runs out and there is no
    terminal state: the factory runs until ``max_cycles`` steps, which
    truncates every robot at once.

    ``task="batch"``: ``n_parts`` parts wait in Cutting; a pickup takes one
    (robots entering Cutting in the same step take them in robot order; with
    none left, entering Cutting picks nothing up) and a robot that starts
    loaded carries one of them. Delivering the last part *terminates* every
    robot at that step; ``max_cycles`` still truncates a batch not yet done.
    The makespan is the step of the last delivery (:meth:`WarehouseEnv.kpis`).

Infos
    The same keys at reset and after every step, all numbers (what TorchRL, Tianshou and
    loggers read): ``deliveries`` and ``collisions`` (the robot's totals this episode),
    ``loaded`` (carrying a part), ``cell_row`` / ``cell_col`` (its cell).

Arguments
    See :class:`envs.warehouse.config.WarehouseConfig`; every field is a
    keyword of :func:`parallel_env`.

Version History
    v0: initial release; the batch task added later as an option (the default
    continuing task plays the same trajectories as before); continuous actions capped at
    top speed with no catch-up (they let robots into walls and out of the arena before);
    discrete-action trajectories unchanged. Infos: the same numeric keys at reset and every
    step (``cell`` became ``cell_row`` / ``cell_col``; reset's ``start_cell`` went), trajectories
    unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from marl.arena import Arena
from marl.floorplan import cell_centre

from envs.base import ArenaEnv, BatchSlot, ObservationLayout, aec, needs_reset
from envs.vector import ArenaVectorEnv
from envs.vector import vector_env as batched
from envs.warehouse import drawing
from envs.warehouse import kernels as step_kernels
from envs.warehouse.config import RENDER_MODES, WarehouseConfig
from envs.warehouse.fleet import WarehouseFleet
from envs.warehouse.start_state import check_start_options, start_state


class WarehouseEnv(BatchSlot, ArenaEnv):
    """The garment-factory fleet. Build it with :func:`parallel_env` / :func:`env` / :func:`vector_env`."""

    #: How :class:`envs.vector.ArenaVectorEnv` steps many of these at once: one fleet of K arenas.
    batch_stepper = WarehouseFleet

    #: The keys of ``reset(options=...)`` (see :meth:`reset`).
    reset_options = ("start_cells", "loaded")

    metadata = {
        "name": "warehouse_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 8,
        "is_parallelizable": True,
    }

    def __init__(self, **kwargs):
        self.config = self._build_config(WarehouseConfig, kwargs)
        cfg = self.config
        self.plan = cfg.plan
        self.render_mode = cfg.render_mode
        self._set_agents([f"robot_{i}" for i in range(cfg.n_robots)])
        self._batch, self._slot = WarehouseFleet(cfg), 0  # a fleet of one arena until a vector env joins it
        self._layout = self._build_layout()
        self._observation_space = self._build_observation_space()
        if cfg.continuous:
            self._action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        else:
            self._action_space = spaces.Discrete(5)
        self._floor_image = None
        self._started = False  # an episode started (reset) in this env's arena

    @property
    def _rows(self) -> slice:
        return self._batch.rows(self._slot)

    @property
    def _step_count(self) -> int:
        return int(self._batch.steps[self._slot])

    @property
    def use_compiled(self) -> bool:
        """Run the step's bookkeeping and observations as compiled kernels (on whenever numba imports).

        The numpy twins are the reference: tests and the benchmark switch this
        off to compare. It cannot be switched on without numba.
        """
        return self._batch.use_compiled

    @use_compiled.setter
    def use_compiled(self, value: bool) -> None:
        if not isinstance(value, bool):
            raise ValueError(f"use_compiled: must be True or False, got {value!r}")
        if value and step_kernels.arrivals is None:
            raise ValueError("use_compiled: the compiled kernels need numba, which cannot be imported here")
        self._batch.use_compiled = value

    # --- spaces ----------------------------------------------------------------------

    @property
    def obs_size(self) -> int:
        return self._layout.size

    @property
    def observation_layout(self) -> ObservationLayout:
        """The observation's fields by name (the table of the module docstring)."""
        return self._layout

    def _build_layout(self) -> ObservationLayout:
        cfg = self.config
        return ObservationLayout.of(
            ("position", 2), ("velocity", 2), ("loaded", 1), ("target_vector", 2), ("target_path", 1),
            ("rays_static", cfg.n_rays), ("rays_robots", cfg.n_rays),
            ("neighbours", cfg.n_neighbours, ("dx", "dy", "present")),
            ("robot_id", cfg.n_robots if cfg.agent_id else 0),
        )  # fmt: skip

    def _build_observation_space(self) -> spaces.Box:
        cfg = self.config
        ids = cfg.n_robots if cfg.agent_id else 0
        low = np.concatenate(
            [[0, 0], [-2, -2], [0], [-1, -1], [0], np.zeros(2 * cfg.n_rays), np.tile([-1, -1, 0], cfg.n_neighbours), np.zeros(ids)]
        ).astype(np.float32)
        high = np.concatenate(
            [[1, 1], [2, 2], [1], [1, 1], [1], np.ones(2 * cfg.n_rays), np.tile([1, 1, 1], cfg.n_neighbours), np.ones(ids)]
        ).astype(np.float32)
        return spaces.Box(low, high, dtype=np.float32)

    # --- reset -------------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start a new episode.

        ``options`` may hold ``"start_cells"`` (one (row, col) per robot) and
        ``"loaded"`` (one bool per robot) to start from a chosen state, e.g. to
        sample the dynamics of every state; otherwise robots start on the
        plan's ``R`` cells (then other free cells) in a seeded random order, empty.
        Any other key is refused (PettingZoo's API-test probe ``"options"`` aside), and
        so are bad values, before the env changes.
        """
        options = self._check_options(options)
        self._seed_rng(seed)
        cfg = self.config
        cells, loaded = start_state(options, self.plan, cfg.n_robots, self._rng)
        waiting = self._parts_at_start(np.array(loaded, dtype=bool))
        arena = Arena(self.plan, dt=cfg.dt, record_contacts=self.render_mode is not None)
        for cell in cells:
            arena.add_agent(cell_centre(cell), cfg.agent_spec)
        self._batch.start(self._slot, arena, cells, loaded, waiting, self._rng)
        self._started = True
        self.agents = list(self.possible_agents)
        observations = self._observe()
        return observations, self._infos()

    def _check_options(self, options) -> dict:
        """``reset``'s options checked whole (keys, cells, flags, the batch's parts) with the env unchanged."""
        options = check_start_options(self._options_dict(options), self.plan, self.config.n_robots)
        if "loaded" in options:
            self._parts_at_start(np.array(options["loaded"], dtype=bool))
        return options

    def _parts_at_start(self, loaded: np.ndarray) -> int:
        """Parts waiting in Cutting at the start: the batch less those robots start with; -1 if continuing."""
        cfg = self.config
        if cfg.task != "batch":
            return -1
        carried = int(loaded.sum())
        if carried > cfg.n_parts:
            raise ValueError(f"options['loaded']: {carried} robots start loaded, but the batch has only n_parts={cfg.n_parts} parts")
        return cfg.n_parts - carried

    # --- step: a short pipeline of named steps -------------------------------------------

    def _advance(self, commands: np.ndarray) -> np.ndarray:
        """One env step of this env's fleet of one (:meth:`WarehouseFleet.advance`)."""
        if self._batch.n_arenas != 1:
            raise ValueError("step: this env is an arena of a vector env; step the vector env")
        self.arena.clear_events()
        return self._batch.advance(commands)

    def _parse_actions(self, actions: dict) -> np.ndarray:
        """Validate the action dict and return one row per robot (in agent order)."""
        self._check_action_dict(actions)
        if self.config.continuous:
            commands = np.zeros((len(self.possible_agents), 2))
            for agent, action in actions.items():
                a = np.asarray(action, dtype=np.float64) if _is_numeric(action) else None
                if a is None or a.shape != (2,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1.0):
                    raise ValueError(
                        f"actions[{agent!r}]: a continuous action must be 2 finite numbers in "
                        f"[-1, 1] (desired velocity / top speed), got {action!r}"
                    )
                commands[self._agent_index[agent]] = a
            return commands
        commands = np.zeros(len(self.possible_agents), dtype=np.int64)
        for agent, action in actions.items():
            value = _as_discrete(action)
            if value is None or not 0 <= value < 5:
                raise ValueError(
                    f"actions[{agent!r}]: must be an integer in {{0, 1, 2, 3, 4}} "
                    f"(stay, north, south, west, east), got {action!r}"
                )
            commands[self._agent_index[agent]] = value
        return commands

    def _terminated(self) -> bool:
        """The batch task ends at the step that delivers its last part."""
        return bool(self._batch.terminated()[self._slot])

    # --- observations and infos ----------------------------------------------------------

    def _observe_array(self, out: np.ndarray | None = None) -> np.ndarray:
        obs = np.empty((self.config.n_robots, self.obs_size), dtype=np.float32) if out is None else out
        self._batch.observe(obs, self._slot)
        return obs

    def _infos(self) -> dict[str, dict]:
        # The same numeric keys at reset and every step (TorchRL builds its spec from the reset's).
        # tolist() turns whole arrays into Python ints and bools at once.
        fleet, s = self._batch, self._rows
        rows = zip(fleet.deliveries[s].tolist(), fleet.collisions[s].tolist(), fleet.loaded[s].tolist(), fleet.cells[s].tolist())
        return {
            agent: {"deliveries": deliveries, "collisions": collisions, "loaded": loaded, "cell_row": row, "cell_col": col}
            for agent, (deliveries, collisions, loaded, (row, col)) in zip(self.possible_agents, rows)
        }

    # --- state for planners, tests and KPIs -------------------------------------------

    @property
    @needs_reset
    def robot_cells(self) -> list[tuple[int, int]]:
        """Each robot's current cell (row, col)."""
        return [(int(r), int(c)) for r, c in self._batch.cells[self._rows]]

    @property
    @needs_reset
    def robot_positions(self) -> np.ndarray:
        """(N, 2) robot centres in metres, a copy."""
        return self._batch.positions[self._rows].copy()

    @property
    @needs_reset
    def loaded(self) -> list[bool]:
        return [bool(v) for v in self._batch.loaded[self._rows]]

    @property
    @needs_reset
    def delivery_times(self) -> list[int]:
        """Each delivery's env steps from pickup to delivery this episode, in delivery order (a copy)."""
        return list(self._batch.delivery_times[self._slot])

    @property
    @needs_reset
    def parts_picked(self) -> int:
        """Parts picked up this episode (robots that started loaded count theirs): always delivered + carried."""
        return int(self._batch.picked[self._rows].sum())

    @property
    @needs_reset
    def parts_waiting(self) -> int | None:
        """Parts still waiting in Cutting in the batch task; None in the continuing task (they never run out)."""
        waiting = int(self._batch.waiting[self._slot])
        return None if waiting < 0 else waiting

    @needs_reset
    def kpis(self) -> dict[str, float | int | None]:
        """Fleet key figures so far this episode.

        deliveries: parts delivered; deliveries_per_100_steps: throughput;
        mean_delivery_time / worst_delivery_time: mean and longest env steps from pickup
        to delivery (None before the first delivery); collisions: collisions begun (a
        robot-robot collision counts once for each robot); steps: env steps taken.
        The batch task adds parts_waiting (still in Cutting) and makespan (the step of
        the last delivery; None while parts remain).
        """
        fleet, s = self._batch, self._rows
        deliveries = int(fleet.deliveries[s].sum())
        times = fleet.delivery_times[self._slot]
        out = {
            "deliveries": deliveries,
            "deliveries_per_100_steps": 100.0 * deliveries / max(self._step_count, 1),
            "mean_delivery_time": float(np.mean(times)) if times else None,
            "worst_delivery_time": int(max(times)) if times else None,
            "collisions": int(fleet.collisions[s].sum()),
            "steps": self._step_count,
        }
        if self.config.task == "batch":
            out.update(parts_waiting=self.parts_waiting, makespan=fleet.makespan[self._slot])
        return out

    # --- rendering -------------------------------------------------------------------

    def _draw(self) -> np.ndarray:
        if self._floor_image is None:
            self._floor_image = drawing.floor(self.plan)
        fleet, s = self._batch, self._rows
        return drawing.frame(self._floor_image, fleet.positions[s], self.arena.radii, fleet.loaded[s], self.arena.contact_points,
                             self._step_count, self.config.max_cycles, self.kpis())  # fmt: skip


def _is_numeric(action) -> bool:
    """True for numbers and arrays of numbers (integer or float dtype): never strings, booleans or objects."""
    try:
        kind = np.asarray(action).dtype.kind
    except (TypeError, ValueError):
        return False
    return kind in "iuf"


def _as_discrete(action) -> int | None:
    """An int from an int-like action (Python or numpy integer, 0-d or 1-element array); else None."""
    if isinstance(action, (bool, np.bool_)):
        return None
    if isinstance(action, (int, np.integer)):
        return int(action)
    if isinstance(action, np.ndarray) and action.size == 1 and np.issubdtype(action.dtype, np.integer):
        return int(action.reshape(()))
    if isinstance(action, (float, np.floating)) and math.isfinite(action) and float(action).is_integer():
        return int(action)
    return None


def parallel_env(**kwargs) -> WarehouseEnv:
    """The parallel (PettingZoo ``ParallelEnv``) warehouse; keywords as in WarehouseConfig."""
    return WarehouseEnv(**kwargs)


def env(**kwargs):
    """The AEC version of the warehouse, through ``parallel_to_aec``."""
    return aec(parallel_env, **kwargs)


def vector_env(num_envs: int = 16, **kwargs) -> ArenaVectorEnv:
    """``num_envs`` warehouses stepped as one batch, one slot per robot (:class:`envs.vector.ArenaVectorEnv`)."""
    return batched(WarehouseEnv, num_envs, **kwargs)

