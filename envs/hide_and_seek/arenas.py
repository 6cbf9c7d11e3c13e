"""The state and the step of K hide-and-seek arenas: the one step pipeline of ``hide_and_seek_v0`` / ``_v1``.

A :class:`HideAndSeekArenas` holds, for K arenas of N agents and B boxes, every array an
episode changes (agent and box states, headings, who holds what, who locked what, the unlock
counters, the senses, the step and emergence counters, the preparation shaping), each with
the arena as its leading dimension (VMAS's shape). The parallel env is a batch of one arena;
``vector_env`` gives its K envs one batch of K (:meth:`HideAndSeekArenas.join`), so one env
step and one vector step run the same code, and arena k of the vector env plays
``parallel_env(seed=s + k)``'s episode to the bit (``tests/test_vector_env.py``).

What can be done for all K*N agents at once is done once: turning, the tests of the grab and
lock rules (:mod:`envs.hide_and_seek.tools`), the drive velocities, the seekers frozen in
preparation, the box movement of the preparation phase, the senses (one call of
:data:`marl.kernels.sense_arenas` over every arena), who sees a hider, who is out of the play
area, the rewards and the emergence counters, the observation array (one call of
:data:`envs.hide_and_seek.kernels.observations`) and the ``state()`` rows. What belongs to one
arena stays its own: its Pymunk space (driven, stepped and read for all arenas at once by
:class:`marl.batch_physics.BatchPhysics`), the joints a grab makes, the boxes a lock freezes,
its room and its fort test, and its preparation shaping.

``use_compiled=False`` runs the numpy twins of the compiled kernels
(:meth:`marl.sensing.Senses.sense_numpy`, :meth:`envs.hide_and_seek.observations.Observer.observe_arenas`):
the tests' reference, and the path where numba cannot be imported.
"""

from __future__ import annotations

import math

import numpy as np

from marl.arena import Arena
from marl.batch_physics import BatchPhysics
from marl.sensing import Senses
from envs.hide_and_seek import forts
from envs.hide_and_seek.actions import IDLE, drive_velocities
from envs.hide_and_seek.observations import Observer, global_states, state_space
from envs.hide_and_seek.shaping import PreparationShaping
from envs.hide_and_seek.tools import REACH_MARGIN, BoxTools

HIDER, SEEKER = 0, 1


class HideAndSeekArenas(BoxTools, PreparationShaping):
    """K hide-and-seek arenas of one config, stepped together (see the module docstring)."""

    def __init__(self, config, n_arenas: int = 1):
        cfg = self.config = config
        K = self.n_arenas = int(n_arenas)
        N, B = self.n_agents, self.n_boxes = cfg.n_agents, cfg.n_boxes
        self.team = np.array([HIDER] * cfg.n_hiders + [SEEKER] * cfg.n_seekers, dtype=np.int64)
        self.is_hider = self.team == HIDER
        self.seekers = ~self.is_hider
        self.reward_sign = np.where(self.is_hider, 1.0, -1.0)
        self.prep_steps = cfg.prep_steps
        self.spec = cfg.agent_spec
        self._reach_bound = self.spec.radius + cfg.grab_reach + 0.5 * math.hypot(*cfg.box_dimensions) + REACH_MARGIN
        plan = cfg.plan  # every plan of a config has its size ("rooms" draws too)
        self.scale_xy = np.array([plan.width, plan.height], dtype=np.float64)
        self.span = float(max(plan.width, plan.height))
        self.symmetry = 4 if cfg.box_dimensions[0] == cfg.box_dimensions[1] else 2
        self.senses = Senses(N, B, cfg.n_rays, cfg.ray_range, cfg.vision_half_angle, cfg.vision_range)
        self.observer = Observer(self.is_hider, B, cfg.n_rays, self.span, self.scale_xy, cfg.agent_spec.max_speed,
                                 cfg.ray_range, cfg.max_cycles, self.symmetry)  # fmt: skip
        self.state_space = state_space(N, B)
        self.physics = BatchPhysics(K, N, n_boxes=B)  # every arena's drive, substeps and state read in C
        self.arenas: list[Arena | None] = [None] * K
        self.rooms: list = [None] * K
        self.headings = np.zeros((K, N))
        self.agent_state = np.zeros((K, N, 5))  # x, y, vx, vy, angle
        self.box_state = np.zeros((K, B, 5))
        self.holding = np.full((K, N), -1, dtype=np.int64)  # the box each agent holds, -1 for none
        self.grab_joints: list[list] = [[None] * N for _ in range(K)]
        self.lock_team = np.full((K, B), -1, dtype=np.int64)  # the team that locked each box, -1 for none
        self.lock_pressed = np.zeros((K, N), dtype=bool)
        self.unlock_progress = np.zeros((K, N), dtype=np.int64)
        self.unlock_target = np.full((K, N), -1, dtype=np.int64)
        self.rays = np.zeros((K * N, cfg.n_rays))
        self.sees_agents = np.zeros((K * N, N), dtype=bool)
        self.sees_boxes = np.zeros((K * N, B), dtype=bool)
        self.outside = np.zeros((K, N), dtype=bool)
        self.hider_seen = np.zeros(K, dtype=bool)
        self.step_count = np.zeros(K, dtype=np.int64)
        self.play_steps = np.zeros(K, dtype=np.int64)
        self.hidden_steps = np.zeros(K, dtype=np.int64)
        self.box_movement = np.zeros(K)
        self.team_return = np.zeros((K, 2))
        self.grabs = np.zeros((K, 2), dtype=np.int64)
        self.locks = np.zeros((K, 2), dtype=np.int64)
        self.unlocks = np.zeros((K, 2), dtype=np.int64)
        self.last_prep = np.zeros(K, dtype=bool)
        self.fort = np.zeros(K, dtype=bool)  # the room was a fort at the end of preparation
        self.shaping = np.zeros((K, 3))  # fort_bonus, door_shaping, room_shaping of each arena's episode
        self.potential = np.zeros((K, 2))  # the door's and the room's potential at the last step
        self.radii = np.full(K * N, self.spec.radius)
        self.half_extents = np.zeros((K * B, 2))
        self._fort_cache: list = [None] * K  # (hider-locked boxes' poses, fort_now) of each episode
        self._walls: list = [None] * K
        self._static_boxes = np.zeros((0, 4))
        self._static_start = np.zeros(K + 1, dtype=np.int64)
        self._no_prep = np.zeros(K, dtype=bool)
        self._seeker_sees_hider = self.seekers[:, None] & self.is_hider[None, :]  # (N, N): the pairs that count
        # Every drive command's velocity, as drive_velocities gives it in any batch (a straight move is
        # divided by 1.0 where a diagonal is in the batch: the same number), looked up by components 0-1.
        rows = np.array([[x, y, 1, 0, 0] for x in range(3) for y in range(3)], dtype=np.int64)
        self._drive_table = drive_velocities(rows, self.spec.max_speed).reshape(3, 3, 2)
        self._make_views()

    def _make_views(self) -> None:
        """Flat views of the (K, N, ...) arrays, as the kernels take them (made once; made anew on unpickling,
        which copies every array apart)."""
        K, N, B = self.n_arenas, self.n_agents, self.n_boxes
        self._flat = {
            "agents": self.agent_state.reshape(K * N, 5), "positions": self.agent_state[..., :2].reshape(K * N, 2),
            "headings": self.headings.reshape(K * N), "holding": self.holding.reshape(K * N),
            "pressed": self.lock_pressed.reshape(K * N), "boxes": self.box_state.reshape(K * B, 5),
            "box_positions": self.box_state[..., :2].reshape(K * B, 2), "box_angles": self.box_state[..., 4].reshape(K * B),
            "locks": self.lock_team.reshape(K * B),
        }  # fmt: skip
        for name, view in self._flat.items():
            if view.base is None:
                raise AssertionError(f"{name}: a reshape copied its array")  # (never: every array is C-contiguous)
        self._sees_agents_3d = self.sees_agents.reshape(K, N, N)
        flat = self._flat
        self._sense_all = (flat["positions"], self.radii, flat["headings"], flat["box_positions"], flat["box_angles"],
                           self.half_extents, self.rays, self.sees_agents, self.sees_boxes)  # fmt: skip

    def __getstate__(self) -> dict:
        return {name: value for name, value in self.__dict__.items() if name not in ("_flat", "_sees_agents_3d", "_sense_all")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_views()

    @classmethod
    def join(cls, envs: list) -> "HideAndSeekArenas":
        """One batch for the arenas of ``envs`` (same config, none reset yet): env k becomes arena k."""
        arenas = cls(envs[0].config, len(envs))
        for k, env in enumerate(envs):
            env.attach(arenas, k)
        return arenas

    def rows(self, k: int) -> slice:
        """Arena k's agents in the (K*N, ...) arrays."""
        return slice(k * self.n_agents, (k + 1) * self.n_agents)

    @property
    def use_compiled(self) -> bool:
        """Sense and observe through the compiled kernels (on whenever numba imports); off, their numpy twins."""
        return self.senses.use_compiled

    @use_compiled.setter
    def use_compiled(self, value: bool) -> None:
        self.senses.use_compiled = value

    # --- episodes ------------------------------------------------------------------------

    def start(self, k: int, arena: Arena, room, headings: np.ndarray, fort_bonus: float, door_shaping: float,
              room_shaping: float = 0.0) -> None:  # fmt: skip
        """Arena k starts an episode in ``arena`` (its agents and boxes added), with the hiders'
        ``room`` (None: none), the agents' ``headings`` and the episode's shaping knobs."""
        N, B = self.n_agents, self.n_boxes
        if len(arena.box_bodies) != B:
            raise ValueError(f"arena: must have {B} boxes, got {len(arena.box_bodies)}")
        self.arenas[k], self.rooms[k] = arena, room
        self.headings[k] = np.mod(headings, 2.0 * math.pi)
        self.holding[k] = -1
        self.grab_joints[k] = [None] * N
        self.lock_team[k] = -1
        self.lock_pressed[k] = False
        self.unlock_progress[k], self.unlock_target[k] = 0, -1
        self.step_count[k] = self.play_steps[k] = self.hidden_steps[k] = 0
        self.box_movement[k] = 0.0
        self.team_return[k] = self.grabs[k] = self.locks[k] = self.unlocks[k] = 0
        self.fort[k] = False
        self._fort_cache[k] = None
        self.pin_seekers(k, self.prep_steps > 0)
        self.physics.bind(k, arena)
        self.radii[self.rows(k)] = arena.radii
        self.half_extents[k * B : (k + 1) * B] = arena.box_half_extents
        self._walls[k] = arena.static_boxes  # a reset may bring new walls (random doors, "rooms")
        if all(walls is not None for walls in self._walls):
            self._static_boxes = np.ascontiguousarray(np.concatenate(self._walls), dtype=np.float64)
            self._static_start[1:] = np.cumsum([len(walls) for walls in self._walls])
        states = self.physics.read_arena(k)
        self.agent_state[k], self.box_state[k] = states[:N], states[N:]
        self.start_shaping(k, fort_bonus, door_shaping, room_shaping)
        self.sense(k)
        self.last_prep[k] = self.prep_steps > 0

    def pin_seekers(self, k: int, pinned: bool) -> None:
        """Pin arena k's seekers where they stand during preparation (:meth:`marl.arena.Arena.pin_agents`), or let them go."""
        if pinned:
            self.arenas[k].pin_agents(np.flatnonzero(self.seekers).tolist(), rigid=self.config.rigid_locks)
        else:
            self.arenas[k].unpin_agents()

    # --- one step of every arena ---------------------------------------------------------

    def advance(self, commands: np.ndarray) -> np.ndarray:
        """One env step of every arena (``commands`` (K*N, 5), changed in place); returns the (K*N,) rewards."""
        cfg, K, N = self.config, self.n_arenas, self.n_agents
        commands = commands.reshape(K, N, 5)
        preparing = int(self.step_count.min()) < self.prep_steps
        prep = self.step_count < self.prep_steps if preparing else self._no_prep
        if preparing:
            commands[prep[:, None] & self.seekers[None, :]] = IDLE  # frozen seekers: their actions have no effect
        turn = commands[..., 2] - 1
        if turn.any():
            turning = turn.any(axis=1)
            if turning.all():  # (the common case: no fancy indexing)
                self.headings[:] = np.mod(self.headings + turn * cfg.turn_step, 2.0 * math.pi)
            else:
                self.headings[turning] = np.mod(self.headings[turning] + turn[turning] * cfg.turn_step, 2.0 * math.pi)
            self.turn_held_boxes(turn)
        self.use_tools(commands)
        velocities = self._drive_table[commands[..., 0], commands[..., 1]]  # drive_velocities' numbers
        moved_before = self.box_state[prep, :, :2].copy() if preparing else None
        self.physics.drive_with_velocity(velocities.reshape(K * N, 2), cfg.substeps)  # pinned seekers stay put
        states = self.physics.read_states()
        self.agent_state[:], self.box_state[:] = states[:, :N], states[:, N:]
        self.step_count += 1
        if preparing:
            self._prep_bookkeeping(prep, moved_before)
        self.sense()
        rewards = self._rewards(prep, preparing)
        if preparing:
            for k in np.flatnonzero(prep & self.shaping.any(axis=1)).tolist():
                self.shape_preparation(k, rewards[self.rows(k)], bool(self.step_count[k] == self.prep_steps))
        self.last_prep[:] = prep
        return rewards

    def _prep_bookkeeping(self, prep: np.ndarray, before: np.ndarray) -> None:
        """Box movement in preparation; at its end, the seekers let go and the fort test."""
        step = self.box_state[prep, :, :2] - before
        self.box_movement[prep] += np.hypot(step[..., 0], step[..., 1]).sum(axis=1)
        for k in np.flatnonzero(prep & (self.step_count == self.prep_steps)).tolist():
            self.pin_seekers(k, False)
            self.fort[k] = self.fort_now(k)

    def sense(self, k: int | None = None) -> None:
        """Every arena's senses (with ``k``, arena k's) in one kernel call; who sees a hider, who is out of the play area."""
        if k is None:
            arenas = slice(None)
            self.senses.sense_arenas(self._static_boxes, self._static_start, *self._sense_all)
        else:
            flat, B = self._flat, self.n_boxes
            arenas, rows, boxes = slice(k, k + 1), self.rows(k), slice(k * B, (k + 1) * B)
            static = np.ascontiguousarray(self._walls[k], dtype=np.float64)
            self.senses.sense_arenas(
                static, np.array([0, len(static)], dtype=np.int64), flat["positions"][rows], self.radii[rows],
                flat["headings"][rows], flat["box_positions"][boxes], flat["box_angles"][boxes], self.half_extents[boxes],
                self.rays[rows], self.sees_agents[rows], self.sees_boxes[rows],
            )  # fmt: skip
        self.hider_seen[arenas] = (self._sees_agents_3d[arenas] & self._seeker_sees_hider).any(axis=(1, 2))
        pos = self.agent_state[arenas, :, :2]
        self.outside[arenas] = ((pos < 0.0) | (pos > self.scale_xy)).any(axis=2)

    def _rewards(self, prep: np.ndarray, preparing: bool) -> np.ndarray:
        """(K*N,) rewards: 0 in preparation; after it +-1 by team (a hider seen: -1 for the hiders), plus
        the out-of-area penalty; the play-phase counters and the team returns."""
        hider = np.where(self.hider_seen, -1.0, 1.0)  # (K,)
        r = self.reward_sign * hider[:, None]  # = hider for a hider, -hider for a seeker
        if preparing:
            play = ~prep
            if not play.any():
                return np.zeros(self.n_arenas * self.n_agents)
            r[prep] = 0.0
            hider[prep] = 0.0  # (x + 0.0 == x: an arena in preparation keeps its returns)
            self.play_steps += play
            self.hidden_steps += play & ~self.hider_seen
        else:
            play = slice(None)
            self.play_steps += 1
            self.hidden_steps += ~self.hider_seen
        if not self.outside.any():  # everyone in the play area: each team's mean is exactly its value
            self.team_return[:, HIDER] += hider
            self.team_return[:, SEEKER] -= hider
            return r.reshape(-1)
        outside = self.outside if not preparing else self.outside & play[:, None]
        r = r + self.config.out_of_area_penalty * outside
        self.team_return[play, HIDER] += r[play][:, self.is_hider].mean(axis=1)
        self.team_return[play, SEEKER] += r[play][:, self.seekers].mean(axis=1)
        return r.reshape(-1)

    def terminated(self) -> np.ndarray:
        """(K,) all False: a hide-and-seek episode only ends at ``max_cycles``."""
        return np.zeros(self.n_arenas, dtype=bool)

    def truncated(self) -> np.ndarray:
        """(K,) True for the arenas whose episode reached ``max_cycles``."""
        return self.step_count >= self.config.max_cycles

    # --- observations and state --------------------------------------------------------------

    def observe(self, out: np.ndarray, k: int | None = None) -> None:
        """Every agent's observation into ``out`` (K*N, obs_size); with ``k``, arena k's (N, obs_size)."""
        N, B = self.n_agents, self.n_boxes
        arenas = slice(None) if k is None else slice(k, k + 1)
        rows = slice(None) if k is None else self.rows(k)
        box_rows = slice(None) if k is None else slice(k * B, (k + 1) * B)
        steps = self.step_count[arenas]
        if self.use_compiled:  # the compiled kernel (envs.hide_and_seek.kernels), the same numbers as numpy's
            flat = self._flat
            self.observer.fill(
                out, steps, self.prep_steps, flat["agents"][rows], flat["headings"][rows], flat["holding"][rows],
                flat["pressed"][rows], self.sees_agents[rows], self.sees_boxes[rows], flat["boxes"][box_rows],
                flat["locks"][box_rows], self.rays[rows],
            )  # fmt: skip
            return
        n = len(steps)
        obs = self.observer.observe_arenas(
            steps, self.prep_steps, self.agent_state[arenas], self.headings[arenas], self.holding[arenas],
            self.lock_pressed[arenas], self.sees_agents[rows].reshape(n, N, N), self.sees_boxes[rows].reshape(n, N, B),
            self.box_state[arenas], self.lock_team[arenas], self.rays[rows].reshape(n, N, -1),
        )  # fmt: skip
        out[:] = obs.reshape(n * N, -1)

    def states(self, k: int | None = None) -> np.ndarray:
        """(K, state size) every arena's ``state()`` (with ``k``, (1, state size): arena k's)."""
        arenas = slice(None) if k is None else slice(k, k + 1)
        steps = self.step_count[arenas]
        return global_states(
            self.state_space, steps < self.prep_steps, steps / self.config.max_cycles, self.is_hider,
            self.agent_state[arenas], self.headings[arenas], self.holding[arenas], self.box_state[arenas],
            self.lock_team[arenas], self.scale_xy, self.spec.max_speed, self.symmetry,
        )  # fmt: skip

    def state(self, out: np.ndarray) -> None:
        """Every arena's ``state()`` into its agents' rows of ``out`` (K*N, state size)."""
        out[:] = np.repeat(self.states(), self.n_agents, axis=0)

    def fort_now(self, k: int) -> bool:
        """Every door of arena k's room is covered by a hider-locked box now (:mod:`envs.hide_and_seek.forts`)."""
        if self.rooms[k] is None or not self.n_boxes:
            return False
        mask = self.lock_team[k] == HIDER
        pos, angle = self.box_state[k, :, :2], self.box_state[k, :, 4]
        # The answer depends on the hider-locked boxes' poses alone (the room and walls are the
        # episode's): kept while they stay put, as rigid locks keep them, so infos do not redo it.
        key = (mask.tobytes(), pos[mask].tobytes(), angle[mask].tobytes())
        cache = self._fort_cache[k]
        if cache is None or cache[0] != key:
            half = self.half_extents[k * self.n_boxes : (k + 1) * self.n_boxes]
            fort = forts.is_fort(self.rooms[k], self.config.wall_thickness, pos, angle, half, mask, self._walls[k])
            self._fort_cache[k] = cache = (key, fort)
        return cache[1]
