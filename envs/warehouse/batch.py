"""The step of K warehouse arenas as one batch: the hot path of ``warehouse_v0.vector_env``.

What can be done for all K*N robots at once is done once: the executed directions, the
target points, who reached them, the settle points, the arrivals bookkeeping (one call
of the compiled kernel over every robot), rewards and shaping, and the observation array
(one kernel call). What belongs to one arena stays per arena: its own random stream (the
same draws :func:`marl.motion.sample_directions` makes, in the same order), its Pymunk
space (drive, substeps, one batched state read), its collision counters and its
range-finder and neighbour casts (robots only see robots of their own arena).

The batch owns the fleet state of every arena during an episode (cells, loads, pickup
steps, counters, positions); :meth:`WarehouseBatch.load` copies an arena's state in after
its reset and :meth:`WarehouseBatch.store` copies it back before the arena's infos or
KPIs are read, so each :class:`~envs.warehouse.warehouse.WarehouseEnv` stays the one
authority on its episode. Every number is computed as the env's own step computes it, so
arena k plays the parallel env's trajectory to the bit (``tests/test_vector_env.py``).
"""

from __future__ import annotations

import numpy as np

from envs.warehouse import kernels as step_kernels
from marl import kernels
from marl.motion import OFFSET_XY, executed_directions

#: Per-arena state the batch holds, by the env attribute that holds it between episodes.
_FLEET = ("_cells", "_loaded", "_pickup_step", "_deliveries", "_picked", "_collisions", "_positions", "_velocities")


class WarehouseBatch:
    """Steps the arenas of a warehouse vector env together (see the module docstring)."""

    def __init__(self, envs: list):
        self.envs = envs
        first = envs[0]
        self.cfg, self.K, self.N = first.config, len(envs), len(first.possible_agents)
        self.first = first
        total = self.K * self.N
        self.cells = np.zeros((total, 2), dtype=np.int64)
        self.loaded = np.zeros(total, dtype=bool)
        self.pickup_step = np.zeros(total, dtype=np.int64)
        self.deliveries = np.zeros(total, dtype=np.int64)
        self.picked = np.zeros(total, dtype=np.int64)
        self.collisions = np.zeros(total, dtype=np.int64)
        self.positions = np.zeros((total, 2))
        self.velocities = np.zeros((total, 2))
        self.steps = np.zeros(self.K, dtype=np.int64)
        self._delivered = np.zeros(total, dtype=bool)
        self._times = np.zeros(total, dtype=np.int64)
        self._unlimited = np.full(self.K, -1, dtype=np.int64)  # parts waiting per arena: never run out
        self._slots = [slice(k * self.N, (k + 1) * self.N) for k in range(self.K)]
        self._static = np.empty((total, self.cfg.n_rays))
        self._robots = np.empty((total, self.cfg.n_rays))
        self._neighbours = np.empty((total, 3 * self.cfg.n_neighbours))

    @staticmethod
    def supports(env) -> bool:
        """Batching needs the compiled kernels (without numba each arena steps on its own), and the
        continuing task: a batch-task arena, with its own parts and its own end, steps on its own."""
        return env.use_compiled and env.config.task == "continuing"

    # --- the state hand-over ------------------------------------------------------------

    def load(self, k: int) -> None:
        """Take over arena k's fleet state (after its reset)."""
        env, s = self.envs[k], self._slots[k]
        for name in _FLEET:
            getattr(self, name[1:])[s] = getattr(env, name)
        self.steps[k] = env._step_count

    def store(self, k: int) -> None:
        """Give arena k its fleet state back (before its infos, KPIs or reset)."""
        env, s = self.envs[k], self._slots[k]
        for name in _FLEET:
            setattr(env, name, getattr(self, name[1:])[s].copy())
        env._step_count = int(self.steps[k])

    # --- one step of every arena ---------------------------------------------------------

    def advance(self, commands: np.ndarray) -> np.ndarray:
        """One env step of every arena; returns the (K*N,) rewards."""
        cfg = self.cfg
        arenas = [env.arena for env in self.envs]
        before = np.concatenate([arena.collisions_begun for arena in arenas])
        potential_before = self._potential() if cfg.shaping else None
        if cfg.continuous:
            velocities = commands * self.first._spec.max_speed
            for arena, s in zip(arenas, self._slots):
                arena.drive_with_velocity(velocities[s])
                arena.step(cfg.move_substeps + cfg.settle_substeps)
        else:
            # Each arena's own draws, as sample_directions makes them; then one decision for all.
            u = np.concatenate([env._rng.random(self.N) for env in self.envs])
            directions = executed_directions(commands, u, cfg.slip)
            centres = self.cells[:, ::-1] + 0.5
            targets = self.cells[:, ::-1] + OFFSET_XY[directions] + 0.5
            for arena, s in zip(arenas, self._slots):
                arena.drive_to(targets[s])
                arena.step(cfg.move_substeps)
                self.positions[s] = arena.body_states()[0][:, :2]
            miss = self.positions - targets
            reached = np.einsum("ij,ij->i", miss, miss) < cfg.arrival_tolerance**2
            settle = np.where(reached[:, None], targets, centres)
            for arena, s in zip(arenas, self._slots):
                arena.drive_to(settle[s])
                arena.step(cfg.settle_substeps)
        for arena, s in zip(arenas, self._slots):
            state = arena.body_states()[0]
            self.positions[s], self.velocities[s] = state[:, 0:2], state[:, 2:4]
        self.steps += 1
        new_collisions = np.concatenate([arena.collisions_begun for arena in arenas]) - before
        self.collisions += new_collisions
        self._arrive()
        r = cfg.living_penalty + cfg.delivery_reward * self._delivered + cfg.collision_penalty * new_collisions
        if potential_before is not None:
            r = r + cfg.shaping * (cfg.shaping_gamma * self._potential() - potential_before)
        return r.astype(np.float64, copy=False)

    def _potential(self) -> np.ndarray:
        return self.first._shaping_potential[self.loaded.astype(np.int64), self.cells[:, 0], self.cells[:, 1]]

    def _arrive(self) -> None:
        count = step_kernels.arrivals(
            self.positions, self.cells, self.loaded, self.first._station, self.steps, self.N,
            self.pickup_step, self.deliveries, self.picked, self._delivered, self._times, self._unlimited,
        )  # fmt: skip
        if count:
            times = self._times[:count].tolist()
            per_arena = self._delivered.reshape(self.K, self.N).sum(axis=1).tolist()
            start = 0
            for env, n in zip(self.envs, per_arena):
                if n:
                    env._delivery_times.extend(times[start : start + n])
                    start += n

    def observe(self, out: np.ndarray) -> None:
        """Every robot's observation into ``out`` (K*N, obs_size), arena by arena in slot order."""
        cfg, first = self.cfg, self.first
        static, robots, neighbours = self._static, self._robots, self._neighbours
        fan, boxes, span = first._rays, first.arena.static_boxes, float(first._span)
        for env, s in zip(self.envs, self._slots):  # the kernels RayFan.cast and nearest_neighbours run, into slices
            pos = self.positions[s]
            kernels.cast_fan(pos, env.arena.radii, fan.directions, fan.inverse, boxes, fan.n_rays, fan.max_range, static[s], robots[s])
            kernels.nearest_neighbours_kernel(pos, cfg.n_neighbours, span, neighbours[s])
        step_kernels.observations(
            self.positions, self.velocities, self.loaded, self.cells, first._nearest,
            first._scale_xy[0], first._scale_xy[1], first._span, first._path_norm, first._spec.max_speed,
            static, robots, first._rays.max_range, neighbours, cfg.agent_id, self.N, out,
        )  # fmt: skip

    def truncated(self) -> np.ndarray:
        """(K,) True for the arenas whose episode reached ``max_cycles``."""
        return self.steps >= self.cfg.max_cycles
