"""The step of K hide-and-seek arenas as one batch: the hot path of ``hide_and_seek_v1.vector_env``.

What can be done for all K*N agents at once is done once: turning, the drive velocities,
the seekers frozen in preparation, the box movement of the preparation phase, the senses
(one call of the compiled kernel :data:`marl.kernels.sense_arenas` over every arena), who
sees a hider, who is out of the play area, the rewards and the emergence counters, the
observation array (one call of :data:`envs.hide_and_seek.kernels.observations`) and the
``state()`` rows. What belongs to one arena stays per arena: its
Pymunk space (driven, stepped and read for all arenas at once by :class:`marl.batch_physics.BatchPhysics`), and the grab and lock rules
(:mod:`envs.hide_and_seek.tools`, which make and break Pymunk joints), run only in the arenas
where they can do something: an agent sees a box it may reach, holds one it lets go, or is
unlocking; elsewhere they would change nothing.

Each :class:`~envs.hide_and_seek.hide_and_seek.HideAndSeekEnv` stays the one authority on its
episode: :meth:`HideAndSeekBatch.load` (after its reset) copies its arrays into the batch's and
points the env at its rows, so the env's own rules and properties read and write the batch's
numbers in place; :meth:`HideAndSeekBatch.store` gives it its counters back before its infos
are read. Every number is computed as the env's own step computes it, so arena k plays the
parallel env's trajectory to the bit (``tests/test_vector_env.py``).
"""

from __future__ import annotations

import math

import numpy as np

from marl import kernels
from marl.batch_physics import BatchPhysics
from envs.hide_and_seek import kernels as observation_kernels
from envs.hide_and_seek.actions import IDLE, drive_velocities
from envs.hide_and_seek.observations import global_states

#: Margin (m) of the reach pre-check: far above rounding, so no box within reach is ever missed.
_REACH_MARGIN = 1e-6


class HideAndSeekBatch:
    """Steps the arenas of a hide-and-seek vector env together (see the module docstring)."""

    def __init__(self, envs: list):
        self.envs = envs
        first = envs[0]
        self.first, self.cfg = first, first.config
        cfg = self.cfg
        self.K, self.N, self.B = len(envs), cfg.n_agents, cfg.n_boxes
        K, N, B = self.K, self.N, self.B
        self.physics = BatchPhysics(K, N, n_boxes=B)  # every arena's drive, substeps and state read in C
        self.is_hider = first._is_hider
        self.seekers = ~self.is_hider
        self.headings = np.zeros((K, N))
        self.agent_state = np.zeros((K, N, 5))
        self.box_state = np.zeros((K, B, 5))
        self.holding = np.full((K, N), -1, dtype=np.int64)
        self.lock_team = np.full((K, B), -1, dtype=np.int64)
        self.lock_pressed = np.zeros((K, N), dtype=bool)
        self.rays = np.zeros((K * N, cfg.n_rays))
        self.sees_agents = np.zeros((K * N, N), dtype=bool)
        self.sees_boxes = np.zeros((K * N, B), dtype=bool)
        self.outside = np.zeros((K, N), dtype=bool)
        self.step_count = np.zeros(K, dtype=np.int64)
        self.play_steps = np.zeros(K, dtype=np.int64)
        self.hidden_steps = np.zeros(K, dtype=np.int64)
        self.box_movement = np.zeros(K)
        self.team_return = np.zeros((K, 2))
        self.hider_seen = np.zeros(K, dtype=bool)
        self.last_prep = np.zeros(K, dtype=bool)
        self.unlocking = np.zeros(K, dtype=bool)  # some agent of the arena is part-way through an unlock
        self.shaping = np.zeros(K, dtype=bool)  # the arena's episode has a preparation-shaping knob on
        self.radii = np.zeros(K * N)
        self.half_extents = np.zeros((K * B, 2))
        self._static: list = [None] * K
        self._static_boxes = np.zeros((0, 4))
        self._static_start = np.zeros(K + 1, dtype=np.int64)
        senses = first._senses
        self._fan_offsets, self._ray_range, self._cos_half = senses._fan_offsets, senses.ray_range, senses._cos_half
        self._vision_range = senses.vision_range
        spec = cfg.agent_spec
        half_diagonal = 0.5 * math.hypot(*cfg.box_dimensions)
        self._reach_bound = spec.radius + cfg.grab_reach + half_diagonal + _REACH_MARGIN

    @staticmethod
    def supports(env) -> bool:
        """Batching needs the compiled senses (without numba each arena steps on its own)."""
        return env.use_compiled and kernels.sense_arenas is not None and observation_kernels.observations is not None

    # --- the state hand-over ------------------------------------------------------------

    def load(self, k: int) -> None:
        """Take over arena k's state after its reset, and point the env at the batch's rows."""
        env = self.envs[k]
        n, b = self.N, self.B
        rows = slice(k * n, (k + 1) * n)
        self.physics.bind(k, env.arena)
        self.headings[k] = env._headings
        self.agent_state[k] = env._agent_state
        self.box_state[k] = env._box_state
        self.holding[k] = env._holding
        self.lock_team[k] = env._lock_team
        self.lock_pressed[k] = env._lock_pressed
        self.rays[rows] = env._rays
        self.sees_agents[rows] = env._sees_agents
        self.sees_boxes[rows] = env._sees_boxes
        self.outside[k] = env._outside
        env._headings, env._holding, env._lock_team = self.headings[k], self.holding[k], self.lock_team[k]
        env._agent_state, env._box_state = self.agent_state[k], self.box_state[k]
        env._positions, env._velocities = env._agent_state[:, :2], env._agent_state[:, 2:4]
        env._box_pos, env._box_vel, env._box_angle = env._box_state[:, :2], env._box_state[:, 2:4], env._box_state[:, 4]
        env._rays, env._sees_agents, env._sees_boxes = self.rays[rows], self.sees_agents[rows], self.sees_boxes[rows]
        env._outside = self.outside[k]
        self.step_count[k], self.play_steps[k], self.hidden_steps[k] = env._step_count, env._play_steps, env._hidden_steps
        self.box_movement[k] = env._box_movement_prep
        self.team_return[k] = env._team_return
        self.hider_seen[k], self.last_prep[k], self.unlocking[k] = env._hider_seen, env._last_prep, False
        self.shaping[k] = env.shapes_preparation
        self.radii[rows] = env.arena.radii
        self.half_extents[k * b : (k + 1) * b] = env.arena.box_half_extents
        self._static[k] = env.arena.static_boxes  # each reset builds a new arena (and maybe new walls)
        if all(walls is not None for walls in self._static):
            self._static_boxes = np.ascontiguousarray(np.concatenate(self._static), dtype=np.float64)
            self._static_start[1:] = np.cumsum([len(walls) for walls in self._static])

    def store(self, k: int) -> None:
        """Give arena k its counters back (before its infos or reset)."""
        env = self.envs[k]
        env._step_count, env._play_steps = int(self.step_count[k]), int(self.play_steps[k])
        env._hidden_steps, env._box_movement_prep = int(self.hidden_steps[k]), float(self.box_movement[k])
        env._team_return = self.team_return[k].tolist()
        env._hider_seen, env._last_prep = bool(self.hider_seen[k]), bool(self.last_prep[k])

    # --- one step of every arena ---------------------------------------------------------

    def advance(self, commands: np.ndarray) -> np.ndarray:
        """One env step of every arena (``commands`` (K*N, 5), changed in place); returns the (K*N,) rewards."""
        cfg, K, N = self.cfg, self.K, self.N
        commands = commands.reshape(K, N, 5)
        prep = self.step_count < self.first._prep_steps
        if prep.any():
            commands[prep[:, None] & self.seekers[None, :]] = IDLE  # frozen seekers: their actions have no effect
        turn = commands[..., 2] - 1
        turning = np.flatnonzero(np.count_nonzero(turn, axis=1))
        if len(turning):
            self.headings[turning] = np.mod(self.headings[turning] + turn[turning] * cfg.turn_step, 2.0 * math.pi)
            if cfg.grab_joint == "weld":  # only arenas where an agent turns with a box in hand
                for k in np.flatnonzero(((turn != 0) & (self.holding >= 0)).any(axis=1)).tolist():
                    self.envs[k]._turn_held_boxes(turn[k])
        self._use_tools(commands)
        velocities = drive_velocities(commands, self.first._spec.max_speed)
        moved_before = self.box_state[prep, :, :2].copy() if prep.any() else None
        self.physics.drive_with_velocity(velocities.reshape(K * N, 2), cfg.substeps)  # pinned seekers stay put
        states = self.physics.read_states()
        self.agent_state[:], self.box_state[:] = states[:, :N], states[:, N:]
        self.step_count += 1
        if moved_before is not None:
            self._prep_bookkeeping(prep, moved_before)
        self._sense()
        rewards = self._rewards(prep)
        for k in np.flatnonzero(prep & self.shaping).tolist():
            ended = bool(self.step_count[k] == self.first._prep_steps)
            self.envs[k]._shape_preparation(rewards[k * N : (k + 1) * N], self.team_return[k], ended)
        self.last_prep[:] = prep
        return rewards

    def _use_tools(self, commands: np.ndarray) -> None:
        """The grab and lock rules, per arena, where they can change something."""
        grab = commands[..., 3] == 1
        pos = self.agent_state[:, :, None, :2]
        gap = pos - self.box_state[:, None, :, :2]  # (K, N, B, 2)
        close = np.einsum("knbi,knbi->knb", gap, gap) <= self._reach_bound**2
        may_reach = (close & self.sees_boxes.reshape(self.K, self.N, self.B)).any(axis=(1, 2))
        releasing = ((self.holding >= 0) & ~grab).any(axis=1)
        self.lock_pressed[:] = commands[..., 4] == 1
        pressed = self.lock_pressed.tolist()
        for k in np.flatnonzero(may_reach | releasing | self.unlocking).tolist():
            env = self.envs[k]
            env._use_tools(commands[k], bool(may_reach[k]))
            self.unlocking[k] = any(env._unlock_progress)
        for env, row in zip(self.envs, pressed):
            env._lock_pressed = row

    def _prep_bookkeeping(self, prep: np.ndarray, before: np.ndarray) -> None:
        """Box movement in preparation; at its end, the seekers let go and the fort test."""
        step = self.box_state[prep, :, :2] - before
        self.box_movement[prep] += np.hypot(step[..., 0], step[..., 1]).sum(axis=1)
        for k in np.flatnonzero(prep & (self.step_count == self.first._prep_steps)).tolist():
            env = self.envs[k]
            env._pin_seekers(False)
            env._fort = env.fort_now

    def _sense(self) -> None:
        """Every arena's senses in one kernel call; who sees a hider, who is out of the play area."""
        K, N = self.K, self.N
        kernels.sense_arenas(
            self._static_boxes, self._static_start, self.agent_state[..., :2].reshape(K * N, 2), self.radii,
            self.headings.reshape(K * N), self.box_state[..., :2].reshape(K * self.B, 2),
            self.box_state[..., 4].reshape(K * self.B), self.half_extents, self._fan_offsets, self._ray_range,
            self._cos_half, self._vision_range, N, self.rays, self.sees_agents, self.sees_boxes,
        )  # fmt: skip
        seen = self.sees_agents.reshape(K, N, N)[:, self.seekers][:, :, self.is_hider]
        self.hider_seen[:] = seen.reshape(K, -1).any(axis=1)
        pos = self.agent_state[..., :2]
        self.outside[:] = ((pos < 0.0) | (pos > self.first._scale_xy)).any(axis=2)

    def _rewards(self, prep: np.ndarray) -> np.ndarray:
        r = np.zeros((self.K, self.N))
        play = ~prep
        if play.any():
            self.play_steps[play] += 1
            self.hidden_steps[play] += ~self.hider_seen[play]
            hider = np.where(self.hider_seen[play], -1.0, 1.0)[:, None]
            r[play] = np.where(self.is_hider, hider, -hider) + self.cfg.out_of_area_penalty * self.outside[play]
            self.team_return[play, 0] += r[play][:, self.is_hider].mean(axis=1)
            self.team_return[play, 1] += r[play][:, self.seekers].mean(axis=1)
        return r.reshape(-1)

    # --- observations ----------------------------------------------------------------------

    def observe(self, out: np.ndarray) -> None:
        """Every agent's observation into ``out`` (K*N, obs_size), arena by arena in slot order."""
        K, N, B = self.K, self.N, self.B
        self.first._observer.fill(
            out, self.step_count, self.first._prep_steps, self.agent_state.reshape(K * N, 5), self.headings.reshape(K * N),
            self.holding.reshape(K * N), self.lock_pressed.reshape(K * N), self.sees_agents, self.sees_boxes,
            self.box_state.reshape(K * B, 5), self.lock_team.reshape(K * B), self.rays,
        )  # fmt: skip

    def state(self, out: np.ndarray) -> None:
        """Every arena's ``state()`` into its agents' rows of ``out`` (K*N, state size)."""
        first = self.first
        states = global_states(
            first.state_space, self.step_count < first._prep_steps, self.step_count / self.cfg.max_cycles, self.is_hider,
            self.agent_state, self.headings, self.holding, self.box_state, self.lock_team, first._scale_xy,
            first._spec.max_speed, first._symmetry,
        )  # fmt: skip
        out[:] = np.repeat(states, self.N, axis=0)

    def terminated(self) -> np.ndarray:
        """(K,) all False: a hide-and-seek episode only ends at ``max_cycles``."""
        return np.zeros(self.K, dtype=bool)

    def truncated(self) -> np.ndarray:
        """(K,) True for the arenas whose episode reached ``max_cycles``."""
        return self.step_count >= self.cfg.max_cycles
