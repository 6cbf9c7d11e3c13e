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

Arguments
    See :class:`envs.warehouse.config.WarehouseConfig`; every field is a
    keyword of :func:`parallel_env`.

Version History
    v0: initial release; the batch task added later as an option (the default
    continuing task plays the same trajectories as before); continuous actions capped at
    top speed with no catch-up (they let robots into walls and out of the arena before);
    discrete-action trajectories unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from marl import kernels
from marl.arena import Arena
from marl.sensing import RayFan
from envs.warehouse.layouts import DROP, PICKUP
from marl.floorplan import cell_centre
from marl.motion import OFFSET_XY, sample_directions

from envs.base import ArenaEnv, ObservationLayout, aec, needs_reset
from envs.vector import ArenaVectorEnv
from envs.vector import vector_env as batched
from envs.warehouse import drawing
from envs.warehouse import kernels as step_kernels
from envs.warehouse.batch import WarehouseBatch
from envs.warehouse.config import RENDER_MODES, WarehouseConfig
from envs.warehouse.start_state import check_start_options, start_state
from envs.warehouse.stations import delivery_potential


class WarehouseEnv(ArenaEnv):
    """The garment-factory fleet. Build it with :func:`parallel_env` / :func:`env` / :func:`vector_env`."""

    #: How :class:`envs.vector.ArenaVectorEnv` steps many of these at once.
    batch_stepper = WarehouseBatch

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
        self._spec = cfg.agent_spec
        self._scale_xy = np.array([self.plan.width, self.plan.height], dtype=np.float64)
        self._span = float(max(self.plan.width, self.plan.height))
        self._station_tables()
        self._rays = RayFan(cfg.n_robots, cfg.n_rays, cfg.ray_range)
        self._use_compiled = step_kernels.arrivals is not None
        self._layout = self._build_layout()
        self._observation_space = self._build_observation_space()
        if cfg.continuous:
            self._action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        else:
            self._action_space = spaces.Discrete(5)
        self._floor_image = None
        self.arena: Arena | None = None

    @property
    def use_compiled(self) -> bool:
        """Run the step's bookkeeping and observations as compiled kernels (on whenever numba imports).

        The numpy twins are the reference: tests and the benchmark switch this
        off to compare. It cannot be switched on without numba.
        """
        return self._use_compiled

    @use_compiled.setter
    def use_compiled(self, value: bool) -> None:
        if not isinstance(value, bool):
            raise ValueError(f"use_compiled: must be True or False, got {value!r}")
        if value and step_kernels.arrivals is None:
            raise ValueError("use_compiled: the compiled kernels need numba, which cannot be imported here")
        self._use_compiled = value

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

    # --- static tables -----------------------------------------------------------------

    def _station_tables(self) -> None:
        """Per cell: which station it is (if any), and where the nearest of each kind is (by path)."""
        plan = self.plan
        self._station = np.full((plan.height, plan.width), step_kernels.NO_STATION, dtype=np.int64)
        for cell in plan.cells(PICKUP):
            self._station[cell] = step_kernels.PICKUP_STATION
        for cell in plan.cells(DROP):
            self._station[cell] = step_kernels.DROP_STATION
        self._cell_limits = np.array([plan.height - 1, plan.width - 1])
        # nearest[k][r, c] = (x, y, path length) of the nearest station of kind k (0 pickup, 1 drop).
        self._nearest = np.zeros((2, plan.height, plan.width, 3))
        for k, stations in enumerate((plan.cells(PICKUP), plan.cells(DROP))):
            dist = np.stack([plan.distance_map([s]) for s in stations])  # (n_stations, H, W)
            dist_for_min = np.where(dist < 0, np.iinfo(np.int64).max, dist)
            best = dist_for_min.argmin(axis=0)
            for r, c in plan.free_cells:
                sr, sc = stations[best[r, c]]
                self._nearest[k, r, c] = (sc + 0.5, sr + 0.5, dist[best[r, c], r, c])
        self._path_norm = float(plan.width * plan.height)
        self._shaping_potential = delivery_potential(plan)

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
        self.arena = Arena(self.plan, dt=cfg.dt, record_contacts=self.render_mode is not None)
        for cell in cells:
            self.arena.add_agent(cell_centre(cell), self._spec)
        n = cfg.n_robots
        self._cells = np.array(cells, dtype=np.int64).reshape(n, 2)
        self._loaded = np.array(loaded, dtype=bool)
        self._pickup_step = np.where(self._loaded, 0, -1)
        self._deliveries = np.zeros(n, dtype=np.int64)
        self._picked = self._loaded.astype(np.int64)  # a robot that starts loaded holds a part it "picked"
        self._delivery_times: list[int] = []
        self._collisions = np.zeros(n, dtype=np.int64)
        self._delivered = np.zeros(n, dtype=bool)  # scratch for the arrivals kernel, refilled every step
        self._delivery_times_scratch = np.zeros(n, dtype=np.int64)
        self._steps_scratch = np.zeros(1, dtype=np.int64)  # the kernel reads the step count per arena
        self._waiting = np.array([waiting], dtype=np.int64)  # parts in Cutting; -1: never runs out
        self._makespan: int | None = None
        self._step_count = 0
        self.agents = list(self.possible_agents)
        self._read_state()  # the same array layout as after a step, so the kernels compile once
        observations = self._observe()
        # Reset infos carry only the start cell: keys shared with step infos would
        # overwrite a finished episode's totals in auto-resetting vector wrappers.
        infos = {agent: {"start_cell": cell} for agent, cell in zip(self.possible_agents, self.robot_cells)}
        return observations, infos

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
        """One env step: the physics executes the commands, robots arrive, rewards are paid."""
        collisions_before = self.arena.collisions_begun.copy()
        self.arena.clear_events()
        potential_before = self._potential() if self.config.shaping else None
        self._apply_actions(commands)
        self._step_count += 1
        new_collisions = self.arena.collisions_begun - collisions_before
        self._collisions += new_collisions
        delivered = self._arrive()
        return self._rewards(delivered, new_collisions, potential_before)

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

    def _apply_actions(self, commands: np.ndarray) -> None:
        """Let the physics execute the commands, then read where every robot got to."""
        cfg, arena = self.config, self.arena
        if cfg.continuous:
            # A desired velocity longer than top speed is shortened to it; no catching up after a wall.
            speed = self._spec.max_speed / np.maximum(1.0, np.hypot(commands[:, 0], commands[:, 1]))
            arena.drive_with_velocity(commands * speed[:, None], catch_up=False)
            arena.step(cfg.move_substeps + cfg.settle_substeps)
        else:
            directions = sample_directions(commands, cfg.slip, self._rng)
            targets = self._cells[:, ::-1] + OFFSET_XY[directions] + 0.5  # (x, y) of the cells aimed at
            arena.drive_to(targets)
            arena.step(cfg.move_substeps)
            miss = arena.body_states()[0][:, :2] - targets
            reached = np.einsum("ij,ij->i", miss, miss) < cfg.arrival_tolerance**2
            # Settle on the cell aimed at if reached, else back on the cell left.
            arena.drive_to(np.where(reached[:, None], targets, self._cells[:, ::-1] + 0.5))
            arena.step(cfg.settle_substeps)
        self._read_state()

    def _read_state(self) -> None:
        """Robot centres and velocities, in one Pymunk batch read."""
        agents, _ = self.arena.body_states()
        self._positions, self._velocities = agents[:, 0:2], agents[:, 2:4]

    def _arrive(self) -> np.ndarray:
        """Put every robot in the cell its centre is in; pick up / deliver on entering; return who delivered.

        The physics has the last word: a robot shoved across a cell border by
        others is in the cell its centre is in (walls keep centres off wall cells).
        """
        if not self.use_compiled:
            return self._arrive_numpy()
        self._steps_scratch[0] = self._step_count
        count = step_kernels.arrivals(
            self._positions, self._cells, self._loaded, self._station, self._steps_scratch, len(self._cells),
            self._pickup_step, self._deliveries, self._picked, self._delivered, self._delivery_times_scratch,
            self._waiting,
        )  # fmt: skip
        if count:
            self._delivery_times.extend(self._delivery_times_scratch[:count].tolist())
        return self._delivered.copy()

    def _arrive_numpy(self) -> np.ndarray:
        """The numpy twin of :data:`envs.warehouse.kernels.arrivals`."""
        new_cells = np.floor(self._positions[:, ::-1]).astype(np.int64)
        np.clip(new_cells, 0, self._cell_limits, out=new_cells)  # the boundary keeps them on the plan
        entered = np.any(new_cells != self._cells, axis=1)
        self._cells = new_cells
        if not entered.any():
            return entered  # nobody moved: nothing to pick up or deliver
        station = self._station[new_cells[:, 0], new_cells[:, 1]]
        picks = entered & ~self._loaded & (station == step_kernels.PICKUP_STATION)
        if self._waiting[0] >= 0:  # a batch: only as many pickups as parts wait, in robot order
            picks[np.flatnonzero(picks)[self._waiting[0] :]] = False
            self._waiting[0] -= int(picks.sum())
        delivers = entered & self._loaded & (station == step_kernels.DROP_STATION)
        for i in np.flatnonzero(delivers):
            self._delivery_times.append(self._step_count - int(self._pickup_step[i]))
        self._deliveries += delivers
        self._picked += picks
        self._pickup_step = np.where(picks, self._step_count, self._pickup_step)
        self._loaded = (self._loaded | picks) & ~delivers
        return delivers

    def _terminated(self) -> bool:
        """The batch task ends at the step that delivers its last part."""
        if self.config.task != "batch":
            return False
        if self._makespan is None and int(self._deliveries.sum()) == self.config.n_parts:
            self._makespan = self._step_count
        return self._makespan is not None

    def _potential(self) -> np.ndarray:
        """phi(s): minus the path left in each robot's delivery cycle (:func:`envs.warehouse.stations.delivery_potential`)."""
        rows, cols = self._cells[:, 0], self._cells[:, 1]
        return self._shaping_potential[self._loaded.astype(np.int64), rows, cols]

    def _rewards(self, delivered, new_collisions, potential_before=None) -> np.ndarray:
        cfg = self.config
        r = cfg.living_penalty + cfg.delivery_reward * delivered + cfg.collision_penalty * new_collisions
        if potential_before is not None:
            r = r + cfg.shaping * (cfg.shaping_gamma * self._potential() - potential_before)
        return r.astype(np.float64, copy=False)  # floats even for int weights

    # --- observations and infos ----------------------------------------------------------

    def _observe_array(self, out: np.ndarray | None = None) -> np.ndarray:
        obs = np.empty((len(self._positions), self.obs_size), dtype=np.float32) if out is None else out
        if self.use_compiled:
            cfg, pos = self.config, self._positions
            static, robots = self._rays.cast(self.arena, pos, self.arena.radii)
            neighbours = kernels.nearest_neighbours(pos, cfg.n_neighbours, self._span)
            step_kernels.observations(
                pos, self._velocities, self._loaded, self._cells, self._nearest,
                self._scale_xy[0], self._scale_xy[1], self._span, self._path_norm, self._spec.max_speed,
                static, robots, self._rays.max_range, neighbours, cfg.agent_id, len(pos), obs,
            )  # fmt: skip
        else:
            self._observe_numpy(obs)
        return obs

    def _observe_numpy(self, obs: np.ndarray) -> None:
        """The numpy twin of :data:`envs.warehouse.kernels.observations`: fill ``obs`` field by field."""
        cfg = self.config
        pos, vel = self._positions, self._velocities
        rows, cols = self._cells[:, 0], self._cells[:, 1]
        nearest = self._nearest[self._loaded.astype(np.int64), rows, cols]  # (n, 3)
        obs[:, 0:2] = pos / self._scale_xy
        obs[:, 2:4] = np.clip(vel / self._spec.max_speed, -2.0, 2.0)
        obs[:, 4] = self._loaded
        obs[:, 5:7] = (nearest[:, :2] - pos) / self._span
        obs[:, 7] = nearest[:, 2] / self._path_norm
        k = 8
        if cfg.n_rays:
            static, robots = self._rays.cast_numpy(self.arena, pos, self.arena.radii)
            obs[:, k : k + cfg.n_rays] = static / cfg.ray_range
            obs[:, k + cfg.n_rays : k + 2 * cfg.n_rays] = robots / cfg.ray_range
            k += 2 * cfg.n_rays
        if cfg.n_neighbours:
            obs[:, k : k + 3 * cfg.n_neighbours] = self._neighbour_features_numpy(pos)
            k += 3 * cfg.n_neighbours
        if cfg.agent_id:
            obs[:, k:] = np.eye(len(pos), dtype=np.float32)

    def _neighbour_features_numpy(self, pos: np.ndarray) -> np.ndarray:
        """(N, 3k): dx, dy (/ span, clipped) and 1 of each robot's k nearest others (ties to the lower index)."""
        k, n = self.config.n_neighbours, len(pos)
        feats = np.zeros((n, k, 3))
        if n > 1:
            rel = pos[None, :, :] - pos[:, None, :]  # rel[i, j] = pos[j] - pos[i]
            dist = np.einsum("ijk,ijk->ij", rel, rel)
            np.fill_diagonal(dist, np.inf)
            m = min(k, n - 1)
            order = np.argsort(dist, axis=1, kind="stable")[:, :m]
            chosen = rel[np.arange(n)[:, None], order]
            feats[:, :m, :2] = np.clip(chosen / self._span, -1.0, 1.0)
            feats[:, :m, 2] = 1.0
        return feats.reshape(n, 3 * k)

    def _infos(self) -> dict[str, dict]:
        # tolist() turns whole arrays into Python ints and bools at once.
        rows = zip(self._deliveries.tolist(), self._collisions.tolist(), self._loaded.tolist(), self._cells.tolist())
        return {
            agent: {"deliveries": deliveries, "collisions": collisions, "loaded": loaded, "cell": (row, col)}
            for agent, (deliveries, collisions, loaded, (row, col)) in zip(self.possible_agents, rows)
        }

    # --- state for planners, tests and KPIs -------------------------------------------

    @property
    @needs_reset
    def robot_cells(self) -> list[tuple[int, int]]:
        """Each robot's current cell (row, col)."""
        return [(int(r), int(c)) for r, c in self._cells]

    @property
    @needs_reset
    def robot_positions(self) -> np.ndarray:
        """(N, 2) robot centres in metres, a copy."""
        return self._positions.copy()

    @property
    @needs_reset
    def loaded(self) -> list[bool]:
        return [bool(v) for v in self._loaded]

    @property
    @needs_reset
    def parts_picked(self) -> int:
        """Parts picked up this episode (robots that started loaded count theirs): always delivered + carried."""
        return int(self._picked.sum())

    @property
    @needs_reset
    def parts_waiting(self) -> int | None:
        """Parts still waiting in Cutting in the batch task; None in the continuing task (they never run out)."""
        return None if self._waiting[0] < 0 else int(self._waiting[0])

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
        deliveries = int(self._deliveries.sum())
        times = self._delivery_times
        out = {
            "deliveries": deliveries,
            "deliveries_per_100_steps": 100.0 * deliveries / max(self._step_count, 1),
            "mean_delivery_time": float(np.mean(times)) if times else None,
            "worst_delivery_time": int(max(times)) if times else None,
            "collisions": int(self._collisions.sum()),
            "steps": self._step_count,
        }
        if self.config.task == "batch":
            out.update(parts_waiting=self.parts_waiting, makespan=self._makespan)
        return out

    # --- rendering -------------------------------------------------------------------

    def _draw(self) -> np.ndarray:
        if self._floor_image is None:
            self._floor_image = drawing.floor(self.plan)
        return drawing.frame(self._floor_image, self._positions, self.arena.radii, self._loaded, self.arena.contact_points,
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

