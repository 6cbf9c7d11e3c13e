"""The state and the step of K warehouse arenas: the one step pipeline of ``warehouse_v0``.

A :class:`WarehouseFleet` holds, for K arenas of N robots, every array an episode changes
(cells, loads, pickup steps, counters, positions, velocities, step counts, parts waiting),
each with the arena as its leading dimension: robot ``k * N + i`` is robot i of arena k
(VMAS's shape). The parallel env is a fleet of one arena; ``warehouse_v0.vector_env``
gives its K envs one fleet of K (:meth:`WarehouseFleet.join`), so one env step and one
vector step run the same code, and arena k of the vector env plays the parallel env's
trajectory to the bit (``tests/test_env_contract.py``).

What can be done for all K*N robots at once is done once: the executed directions, the
targets, who reached them, the settle points, the physics of every arena
(:class:`marl.batch_physics.BatchPhysics`: one C loop per phase over all spaces), the
arrivals bookkeeping, rewards and shaping, and the observations (one compiled call each
for the ray fans, the neighbours and the observation array). What belongs to one arena
stays its own: its random stream (the draws :func:`marl.motion.sample_directions` makes,
in the same order), its Pymunk space and collision counters, and its delivery times.

``use_compiled=False`` runs the numpy twins of the compiled kernels (:data:`envs.warehouse.
kernels.arrivals`, :data:`envs.warehouse.kernels.observations`): the tests' reference, and
the path where numba cannot be imported.
"""

from __future__ import annotations

import numpy as np

from envs.warehouse import kernels as step_kernels
from envs.warehouse.layouts import DROP, PICKUP
from envs.warehouse.stations import delivery_potential
from marl import kernels
from marl.arena import Arena
from marl.batch_physics import BatchPhysics
from marl.motion import OFFSET_XY, executed_directions
from marl.sensing import RayFan


class WarehouseFleet:
    """K warehouse arenas of one config, stepped together (see the module docstring)."""

    def __init__(self, config, n_arenas: int = 1):
        cfg = self.config = config
        self.n_arenas, self.n_robots = int(n_arenas), int(cfg.n_robots)
        self.spec = cfg.agent_spec
        self.use_compiled = step_kernels.arrivals is not None
        self._station_tables(cfg.plan)
        self.rays = RayFan(self.n_robots, cfg.n_rays, cfg.ray_range)
        self.physics = BatchPhysics(self.n_arenas, self.n_robots)
        K, N = self.n_arenas, self.n_robots
        total = K * N
        self.cells = np.zeros((total, 2), dtype=np.int64)
        self.loaded = np.zeros(total, dtype=bool)
        self.pickup_step = np.zeros(total, dtype=np.int64)
        self.deliveries = np.zeros(total, dtype=np.int64)
        self.picked = np.zeros(total, dtype=np.int64)
        self.collisions = np.zeros(total, dtype=np.int64)
        self.collisions_begun = np.zeros(total, dtype=np.int64)  # every arena's counters (Arena.count_collisions_into)
        self.positions = np.zeros((total, 2))
        self.velocities = np.zeros((total, 2))
        self.steps = np.zeros(K, dtype=np.int64)
        self.waiting = np.full(K, -1, dtype=np.int64)  # parts in each arena's Cutting; -1: never run out
        self.makespan: list[int | None] = [None] * K
        self.delivery_times: list[list[int]] = [[] for _ in range(K)]
        self.arenas: list[Arena | None] = [None] * K
        self.rngs: list[np.random.Generator | None] = [None] * K
        self.radii = np.full(total, self.spec.radius)
        self._delivered = np.zeros(total, dtype=bool)  # who delivered this step (the kernel's output)
        self._times = np.zeros(total, dtype=np.int64)  # scratch: this step's delivery times, robot order
        self._static = np.empty((total, cfg.n_rays))
        self._robots = np.empty((total, cfg.n_rays))
        self._neighbours = np.empty((total, 3 * cfg.n_neighbours))

    @classmethod
    def join(cls, envs: list) -> "WarehouseFleet":
        """One fleet for the arenas of ``envs`` (same config, none reset yet): env k becomes arena k."""
        fleet = cls(envs[0].config, len(envs))
        for k, env in enumerate(envs):
            env.attach(fleet, k)
        return fleet

    def __setstate__(self, state: dict) -> None:
        # Pickling copies every array apart: make each arena count into its rows again.
        self.__dict__.update(state)
        for k, arena in enumerate(self.arenas):
            if arena is not None:
                arena.count_collisions_into(self.collisions_begun[self.rows(k)])

    def rows(self, k: int) -> slice:
        """Arena k's robots."""
        return slice(k * self.n_robots, (k + 1) * self.n_robots)

    # --- static tables -------------------------------------------------------------------

    def _station_tables(self, plan) -> None:
        """Per cell: which station it is (if any), and where the nearest of each kind is (by path)."""
        self.station = np.full((plan.height, plan.width), step_kernels.NO_STATION, dtype=np.int64)
        for cell in plan.cells(PICKUP):
            self.station[cell] = step_kernels.PICKUP_STATION
        for cell in plan.cells(DROP):
            self.station[cell] = step_kernels.DROP_STATION
        self.cell_limits = np.array([plan.height - 1, plan.width - 1])
        # nearest[kind][r, c] = (x, y, path length) of the nearest station of that kind (0 pickup, 1 drop).
        self.nearest = np.zeros((2, plan.height, plan.width, 3))
        for kind, stations in enumerate((plan.cells(PICKUP), plan.cells(DROP))):
            dist = np.stack([plan.distance_map([s]) for s in stations])  # (n_stations, H, W)
            best = np.where(dist < 0, np.iinfo(np.int64).max, dist).argmin(axis=0)
            for r, c in plan.free_cells:
                sr, sc = stations[best[r, c]]
                self.nearest[kind, r, c] = (sc + 0.5, sr + 0.5, dist[best[r, c], r, c])
        self.scale_xy = np.array([plan.width, plan.height], dtype=np.float64)
        self.span = float(max(plan.width, plan.height))
        self.path_norm = float(plan.width * plan.height)
        self.shaping_potential = delivery_potential(plan)

    # --- episodes ------------------------------------------------------------------------

    def start(self, k: int, arena: Arena, cells, loaded, waiting: int, rng: np.random.Generator) -> None:
        """Arena k starts an episode in ``arena`` (its robots on ``cells``, ``loaded`` or not, ``waiting``
        parts in Cutting, -1 for never running out), drawing its slips from ``rng``."""
        s = self.rows(k)
        self.arenas[k], self.rngs[k] = arena, rng
        self.physics.bind(k, arena)
        arena.count_collisions_into(self.collisions_begun[s])
        self.cells[s] = np.asarray(cells, dtype=np.int64).reshape(self.n_robots, 2)
        self.loaded[s] = np.asarray(loaded, dtype=bool)
        self.pickup_step[s] = np.where(self.loaded[s], 0, -1)
        self.deliveries[s] = 0
        self.picked[s] = self.loaded[s]  # a robot that starts loaded holds a part it "picked"
        self.collisions[s] = 0
        self.steps[k] = 0
        self.waiting[k] = waiting
        self.makespan[k] = None
        self.delivery_times[k] = []
        state = arena.body_states()[0]
        self.positions[s], self.velocities[s] = state[:, 0:2], state[:, 2:4]

    # --- one step of every arena -----------------------------------------------------------

    def advance(self, commands: np.ndarray) -> np.ndarray:
        """One env step of every arena (``commands``: one row per robot); returns the (K*N,) rewards."""
        cfg = self.config
        before = self.collisions_begun.copy()
        potential_before = self.potential() if cfg.shaping else None
        if cfg.continuous:
            # A desired velocity longer than top speed is shortened to it; no catching up after a wall.
            speed = self.spec.max_speed / np.maximum(1.0, np.hypot(commands[:, 0], commands[:, 1]))
            velocities = commands * speed[:, None]
            for k, arena in enumerate(self.arenas):
                arena.drive_with_velocity(velocities[self.rows(k)], catch_up=False)
                arena.step(cfg.move_substeps + cfg.settle_substeps)
        else:
            # Each arena's own draws, as sample_directions makes them; then one decision for all.
            u = np.concatenate([rng.random(self.n_robots) for rng in self.rngs]) if self.n_arenas > 1 else self.rngs[0].random(self.n_robots)
            directions = executed_directions(commands, u, cfg.slip)
            centres = self.cells[:, ::-1] + 0.5
            targets = centres + OFFSET_XY[directions]  # (x, y) of the cells aimed at
            with self.physics.phases():
                self.physics.drive_to(targets, cfg.move_substeps)
                miss = self.physics.read_motion()[:, :2] - targets
                reached = np.einsum("ij,ij->i", miss, miss) < cfg.arrival_tolerance**2
                # Settle on the cell aimed at if reached, else back on the cell left.
                self.physics.drive_to(np.where(reached[:, None], targets, centres), cfg.settle_substeps)
        motion = self.physics.read_motion()
        self.positions[:], self.velocities[:] = motion[:, 0:2], motion[:, 2:4]
        self.steps += 1
        new_collisions = self.collisions_begun - before
        self.collisions += new_collisions
        delivered = self.arrive()
        r = cfg.living_penalty + cfg.delivery_reward * delivered + cfg.collision_penalty * new_collisions
        if potential_before is not None:
            r = r + cfg.shaping * (cfg.shaping_gamma * self.potential() - potential_before)
        return r.astype(np.float64, copy=False)  # floats even for int weights

    def potential(self) -> np.ndarray:
        """phi(s) of every robot: minus the path left in its delivery cycle (:func:`envs.warehouse.stations.delivery_potential`)."""
        return self.shaping_potential[self.loaded.astype(np.int64), self.cells[:, 0], self.cells[:, 1]]

    def arrive(self) -> np.ndarray:
        """Put every robot in the cell its centre is in; pick up / deliver on entering; return who delivered.

        The physics has the last word: a robot shoved across a cell border by others is in
        the cell its centre is in (walls keep centres off wall cells).
        """
        if not self.use_compiled:
            return self._arrive_numpy()
        count = step_kernels.arrivals(
            self.positions, self.cells, self.loaded, self.station, self.steps, self.n_robots,
            self.pickup_step, self.deliveries, self.picked, self._delivered, self._times, self.waiting,
        )  # fmt: skip
        if count:
            times = self._times[:count].tolist()
            per_arena = self._delivered.reshape(self.n_arenas, self.n_robots).sum(axis=1).tolist()
            start = 0
            for k, n in enumerate(per_arena):
                if n:
                    self.delivery_times[k].extend(times[start : start + n])
                    start += n
        return self._delivered.copy()

    def _arrive_numpy(self) -> np.ndarray:
        """The numpy twin of :data:`envs.warehouse.kernels.arrivals`, arena by arena."""
        delivered = np.zeros(self.n_arenas * self.n_robots, dtype=bool)
        for k in range(self.n_arenas):
            s = self.rows(k)
            new_cells = np.floor(self.positions[s, ::-1]).astype(np.int64)
            np.clip(new_cells, 0, self.cell_limits, out=new_cells)  # the boundary keeps them on the plan
            entered = np.any(new_cells != self.cells[s], axis=1)
            self.cells[s] = new_cells
            if not entered.any():
                continue  # nobody moved: nothing to pick up or deliver
            station = self.station[new_cells[:, 0], new_cells[:, 1]]
            loaded = self.loaded[s]
            picks = entered & ~loaded & (station == step_kernels.PICKUP_STATION)
            if self.waiting[k] >= 0:  # a batch: only as many pickups as parts wait, in robot order
                picks[np.flatnonzero(picks)[self.waiting[k] :]] = False
                self.waiting[k] -= int(picks.sum())
            delivers = entered & loaded & (station == step_kernels.DROP_STATION)
            for i in np.flatnonzero(delivers):
                self.delivery_times[k].append(int(self.steps[k]) - int(self.pickup_step[s][i]))
            self.deliveries[s] += delivers
            self.picked[s] += picks
            self.pickup_step[s] = np.where(picks, self.steps[k], self.pickup_step[s])
            self.loaded[s] = (loaded | picks) & ~delivers
            delivered[s] = delivers
        return delivered

    def terminated(self) -> np.ndarray:
        """(K,) True for the arenas whose batch is delivered (the batch task ends at the step of its last delivery)."""
        cfg = self.config
        if cfg.task != "batch":
            return np.zeros(self.n_arenas, dtype=bool)
        done = self.deliveries.reshape(self.n_arenas, self.n_robots).sum(axis=1) == cfg.n_parts
        for k in np.flatnonzero(done).tolist():
            if self.makespan[k] is None:
                self.makespan[k] = int(self.steps[k])
        return np.array([m is not None for m in self.makespan])

    def truncated(self) -> np.ndarray:
        """(K,) True for the arenas whose episode reached ``max_cycles``."""
        return self.steps >= self.config.max_cycles

    # --- observations --------------------------------------------------------------------

    def observe(self, out: np.ndarray, k: int | None = None) -> None:
        """Every robot's observation into ``out`` (K*N, obs_size); with ``k``, arena k's only (N, obs_size)."""
        s = slice(None) if k is None else self.rows(k)
        if not self.use_compiled:
            for arena in range(self.n_arenas) if k is None else [k]:
                rows = self.rows(arena)
                self._observe_numpy(arena, out[rows] if k is None else out)
            return
        cfg, fan, N = self.config, self.rays, self.n_robots
        pos, static, robots, neighbours = self.positions[s], self._static[s], self._robots[s], self._neighbours[s]
        boxes = self.arenas[0 if k is None else k].static_boxes  # every arena has the plan's walls
        kernels.cast_fans(pos, self.radii[s], fan.directions, fan.inverse, boxes, fan.n_rays, fan.max_range, N, static, robots)
        kernels.nearest_neighbours_groups(pos, cfg.n_neighbours, self.span, N, neighbours)
        step_kernels.observations(
            pos, self.velocities[s], self.loaded[s], self.cells[s], self.nearest,
            self.scale_xy[0], self.scale_xy[1], self.span, self.path_norm, self.spec.max_speed,
            static, robots, fan.max_range, neighbours, cfg.agent_id, N, out,
        )  # fmt: skip

    def _observe_numpy(self, k: int, obs: np.ndarray) -> None:
        """The numpy twin of :data:`envs.warehouse.kernels.observations` for arena k: ``obs`` field by field."""
        cfg, s = self.config, self.rows(k)
        pos, vel = self.positions[s], self.velocities[s]
        rows, cols = self.cells[s, 0], self.cells[s, 1]
        nearest = self.nearest[self.loaded[s].astype(np.int64), rows, cols]  # (n, 3)
        obs[:, 0:2] = pos / self.scale_xy
        obs[:, 2:4] = np.clip(vel / self.spec.max_speed, -2.0, 2.0)
        obs[:, 4] = self.loaded[s]
        obs[:, 5:7] = (nearest[:, :2] - pos) / self.span
        obs[:, 7] = nearest[:, 2] / self.path_norm
        i = 8
        if cfg.n_rays:
            static, robots = self.rays.cast_numpy(self.arenas[k], pos, self.radii[s])
            obs[:, i : i + cfg.n_rays] = static / cfg.ray_range
            obs[:, i + cfg.n_rays : i + 2 * cfg.n_rays] = robots / cfg.ray_range
            i += 2 * cfg.n_rays
        if cfg.n_neighbours:
            obs[:, i : i + 3 * cfg.n_neighbours] = self._neighbour_features_numpy(pos)
            i += 3 * cfg.n_neighbours
        if cfg.agent_id:
            obs[:, i:] = np.eye(len(pos), dtype=np.float32)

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
            feats[:, :m, :2] = np.clip(chosen / self.span, -1.0, 1.0)
            feats[:, :m, 2] = 1.0
        return feats.reshape(n, 3 * k)
