"""hide_and_seek_v0: hiders and seekers, boxes that can be grabbed and locked, a preparation phase, line of sight.

Description
    A 2D, CPU-only PettingZoo ``ParallelEnv`` after OpenAI's multi-agent
    hide-and-seek ("Emergent Tool Use From Multi-Agent Autocurricula",
    mae_envs). Two teams, hiders (``hider_0 ..``) and seekers
    (``seeker_0 ..``), move on a Pymunk arena built from a text floor plan.
    Agents are dynamic circles with a heading; boxes are heavy dynamic
    squares with top-down floor friction (they stop when nobody pushes them);
    walls are static. An agent can *grab* a box it sees within reach (a Pymunk
    pivot joint pins the box to it until released) and *lock* it (the box is
    frozen in place; only the team that locked it can unlock it). Seekers are
    frozen during the preparation phase, the first ``prep_fraction`` of the
    episode, which hiders may use to build a shelter; afterwards hiders are
    rewarded for staying out of every seeker's sight.

Action Space
    ``MultiDiscrete([3, 3, 3, 2, 2])`` per agent:

    ======  =======  ========================================================
    index   values   meaning
    ======  =======  ========================================================
    0       0, 1, 2  drive along x: west, none, east
    1       0, 1, 2  drive along y: north, none, south
    2       0, 1, 2  turn: clockwise, none, counter-clockwise (on the page),
                     by ``turn_step`` radians
    3       0, 1     grab: 1 grabs the nearest box it sees within
                     ``grab_reach`` (if not locked) and holds it while 1;
                     0 releases it
    4       0, 1     lock: a press (1 after 0) toggles the lock of the nearest
                     box it sees within reach: an unlocked box is locked for
                     the agent's team; a box its own team locked is unlocked;
                     a box the other team locked is left alone
    ======  =======  ========================================================

    The drive is force-limited: for the whole env step a pivot joint pulls the
    agent towards the commanded velocity (the direction of components 0-1,
    scaled to ``max_speed``; none = brake) with at most ``drive_force``, so
    walls, boxes and other agents resist it by real collisions, and pushing a
    box (``box_friction``) slows an agent down. A box grabbed or locked must
    be *seen* (see Vision) when the action is taken, i.e. in the observation
    the agent acted on. When several agents press lock on one box in one step
    it changes state once: locked for the team of the lowest-numbered presser.
    During preparation every seeker's action is ignored and seekers are
    pinned in place.

Vision
    Agent i sees agent j (or a box) when the target's centre lies within
    ``vision_half_angle`` (default 3/8 pi) of i's heading, within
    ``vision_range``, and the segment between the centres crosses no wall and
    no box (a box never hides its own centre; agents do not block sight).
    All sight lines and range-finder rays are cast in one numpy batch
    (:class:`marl.sensing.Senses`).

Observation Space
    ``Box(float32, (obs_size,))``, the same for every agent, built from state.
    ``span = max(width, height)`` of the plan; "rel" means target minus self;
    headings are unit vectors ``(cos a, sin a)`` of the angle from east
    towards north on the page.

    =================  =========  ===============================================
    field              size       meaning
    =================  =========  ===============================================
    team               1          1 for a hider, 0 for a seeker
    preparation        1          1 while the next step is in the preparation phase
    time               1          steps taken / max_cycles, in [0, 1]
    position           2          own centre x / width, y / height (clipped to [-0.5, 1.5])
    velocity           2          own velocity / max_speed (clipped to [-2, 2])
    heading            2          own heading (cos a, sin a)
    holding            1          1 while holding a box
    lock pressed       1          own lock action of the last step (a press needs 0 first)
    agents             6 * (N-1)  one slot per other agent in agent order:
                                  team (1 hider, 0 seeker), visible, rel x, rel y
                                  (/ span, clipped to [-1, 1]), rel velocity
                                  (/ max_speed, clipped to [-2, 2]); all but the
                                  team are 0 when not seen
    boxes              9 * B      one slot per box: visible, rel x, rel y (/ span),
                                  rel velocity (/ max_speed), orientation
                                  (cos 4b, sin 4b: a square looks the same every
                                  quarter turn), locked by own team, locked by the
                                  other team; all 0 when not seen
    rays               n_rays     range-finder distance / ray_range, ray k at the
                                  heading + 2 pi k / n_rays, stopped by walls,
                                  boxes and other agents
    =================  =========  ===============================================

Rewards
    Zero-sum by team after the preparation phase: each hider gets +1 per step
    if no hider is seen by any seeker, else -1; each seeker the opposite. An
    agent whose centre is outside the plan rectangle (the play area: only a
    physics glitch or a hand-placed start gets it there) gets an extra
    ``out_of_area_penalty`` (-10) per step. During preparation every reward is 0.

Episode End
    No terminal state: the game runs for ``max_cycles`` steps, which truncates
    every agent at once.

Infos
    Every agent's info carries the emergence statistics of the episode so far
    (the same for all agents) and a few of its own: ``team``; ``preparation``
    (the step just taken was in preparation); ``hider_seen`` (some seeker sees
    some hider now); ``hidden_fraction`` (share of the play-phase steps so
    far in which no hider was seen; 0.0 before play starts); ``play_steps``;
    ``box_movement_prep`` (metres all boxes travelled during preparation);
    ``grabs`` and ``locks`` (``{"hider": n, "seeker": n}``: grabs made and
    locks set per team); ``locked_boxes`` (boxes each team holds locked now);
    ``seen`` (a hider: seen by some seeker; a seeker: sees some hider);
    ``holding`` (index of the box held, -1 for none); ``out_of_play_area``.

Arguments
    See :class:`envs.hide_and_seek.config.HideAndSeekConfig`; every field is a
    keyword of :func:`parallel_env`. ``reset(options=...)`` may place the
    scene by hand: ``agent_positions`` / ``agent_headings`` (dicts from agent
    name to (x, y) / radians), ``box_positions`` / ``box_angles`` (one entry
    per box); unnamed things keep their seeded random start; other keys are ignored.

Version History
    v0: initial release.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from gymnasium import spaces

from marl.arena import Arena
from marl.validation import check_finite_array
from marl.sensing import Senses
from marl.floorplan import BOX, HIDER_SPAWN, SEEKER_SPAWN, cell_centre

from envs.base import ArenaEnv, ObservationLayout, aec
from envs.vector import ArenaVectorEnv
from envs.hide_and_seek import drawing
from envs.hide_and_seek.actions import ACTION_NVEC, IDLE, as_action
from envs.hide_and_seek.config import RENDER_MODES, HideAndSeekConfig
from envs.hide_and_seek.observations import Observer

TEAMS = ("hider", "seeker")
HIDER, SEEKER = 0, 1


class HideAndSeekEnv(ArenaEnv):
    """Hiders vs seekers. Build it with :func:`parallel_env` / :func:`env`."""

    metadata = {
        "name": "hide_and_seek_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(self, **kwargs):
        self.config = self._build_config(HideAndSeekConfig, kwargs)
        cfg = self.config
        self.plan = cfg.plan
        self.render_mode = cfg.render_mode
        nh, ns, nb = cfg.n_hiders, cfg.n_seekers, cfg.n_boxes
        self._set_agents([f"hider_{i}" for i in range(nh)] + [f"seeker_{i}" for i in range(ns)])
        n = cfg.n_agents
        self._team = np.array([HIDER] * nh + [SEEKER] * ns, dtype=np.int64)
        self._is_hider = self._team == HIDER
        self._team_names = [TEAMS[t] for t in self._team.tolist()]
        self._spec, self._box_spec = cfg.agent_spec, cfg.box_spec
        self._prep_steps = cfg.prep_steps
        self._scale_xy = np.array([self.plan.width, self.plan.height], dtype=np.float64)
        self._span = float(max(self.plan.width, self.plan.height))
        self._senses = Senses(n, nb, cfg.n_rays, cfg.ray_range, cfg.vision_half_angle, cfg.vision_range)
        self._observer = Observer(
            self._is_hider, nb, cfg.n_rays, self._span, self._scale_xy, self._spec.max_speed, cfg.ray_range, cfg.max_cycles
        )
        self._observation_space = self._observer.space
        self._seeker_hider = np.ix_(~self._is_hider, self._is_hider)
        self._action_space = spaces.MultiDiscrete(ACTION_NVEC)
        self._floor_cache: tuple | None = None
        self.arena: Arena | None = None

    @property
    def use_compiled(self) -> bool:
        """Sense through the compiled kernel (on whenever numba imports): :attr:`marl.sensing.Senses.use_compiled`."""
        return self._senses.use_compiled

    @use_compiled.setter
    def use_compiled(self, value: bool) -> None:
        self._senses.use_compiled = value

    # --- spaces ----------------------------------------------------------------------

    @property
    def obs_size(self) -> int:
        return self._observer.layout.size

    @property
    def observation_layout(self) -> ObservationLayout:
        """The observation's fields by name (the table of the module docstring)."""
        return self._observer.layout

    # --- reset -------------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start a new episode (a fresh plan for ``layout="rooms"``); see the module docstring for ``options``."""
        self._seed_rng(seed)
        cfg = self.config
        options = self._check_options(options)
        self.plan = cfg.make_plan(self._rng)
        agent_xy, box_xy = self._spawn_positions()
        headings = self._rng.uniform(0.0, 2.0 * math.pi, cfg.n_agents)
        box_angles = np.zeros(cfg.n_boxes)
        for name, xy in options.get("agent_positions", {}).items():
            agent_xy[self._agent_index[name]] = xy
        for name, angle in options.get("agent_headings", {}).items():
            headings[self._agent_index[name]] = angle
        if "box_positions" in options:
            box_xy[:] = options["box_positions"]
        if "box_angles" in options:
            box_angles[:] = options["box_angles"]

        self.arena = Arena(self.plan, dt=cfg.dt)
        for xy in agent_xy.tolist():
            self.arena.add_agent(tuple(xy), self._spec)
        for xy, angle in zip(box_xy.tolist(), box_angles.tolist()):
            self.arena.add_box(tuple(xy), self._box_spec, angle)
        n, nb = cfg.n_agents, cfg.n_boxes
        self._headings = np.mod(headings, 2.0 * math.pi)
        self._holding = np.full(n, -1, dtype=np.int64)
        self._grab_joints: list = [None] * n
        self._lock_team = np.full(nb, -1, dtype=np.int64)
        self._lock_pressed = [False] * n
        self._step_count = 0
        self._play_steps = 0
        self._hidden_steps = 0
        self._box_movement_prep = 0.0
        self._grabs = [0, 0]
        self._locks = [0, 0]
        self._pin_seekers(self._prep_steps > 0)
        self.agents = list(self.possible_agents)
        self._read_state()
        self._sense()
        self._last_prep = self._prep_steps > 0
        return self._observe(), self._infos()

    def _check_options(self, options: dict | None) -> dict:
        # Other keys are ignored (PettingZoo's API tests pass one of their own).
        options = dict(options or {})
        cfg = self.config
        for key, shape, what in (("agent_positions", (2,), "a finite (x, y) pair"), ("agent_headings", (), "a finite number")):
            if key in options:
                value = options[key]
                if not isinstance(value, dict):
                    raise ValueError(f"options[{key!r}]: must be a dict from agent name to a value, got {value!r}")
                for name, v in value.items():
                    if name not in self._agent_index:
                        raise ValueError(f"options[{key!r}]: unknown agent {name!r}; agents are {self.possible_agents}")
                    check_finite_array(f"options[{key!r}][{name!r}]", v, shape, what)
        for key, shape in (("box_positions", (cfg.n_boxes, 2)), ("box_angles", (cfg.n_boxes,))):
            if key in options:
                check_finite_array(f"options[{key!r}]", options[key], shape, f"finite numbers of shape {shape}")
        return options

    def _spawn_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres for hiders, seekers and boxes: each role on its own plan cells, else on free ones."""
        cfg, plan, rng = self.config, self.plan, self._rng
        roles = ((HIDER_SPAWN, cfg.n_hiders), (SEEKER_SPAWN, cfg.n_seekers), (BOX, cfg.n_boxes))
        chosen: dict[str, list] = {}
        used: set = set()
        for char, count in roles:  # roles with their own cells first
            cells = plan.cells(char)
            if cells:
                chosen[char] = [cells[i] for i in rng.permutation(len(cells))[:count]]
                used.update(chosen[char])
        free = [cell for cell in plan.free_cells if cell not in used]
        order = [free[i] for i in rng.permutation(len(free))]
        for char, count in roles:  # then the others, from the free cells left
            if char not in chosen:
                chosen[char], order = order[:count], order[count:]
        agents = chosen[HIDER_SPAWN] + chosen[SEEKER_SPAWN]
        agent_xy = np.array([cell_centre(c) for c in agents], dtype=np.float64).reshape(-1, 2)
        box_xy = np.array([cell_centre(c) for c in chosen[BOX]], dtype=np.float64).reshape(-1, 2)
        return agent_xy, box_xy

    # --- step: a short pipeline of named steps -------------------------------------------

    def _advance(self, commands: np.ndarray) -> np.ndarray:
        """One env step: actions, the physics substeps, the preparation bookkeeping, senses, rewards."""
        prep = self._step_count < self._prep_steps
        if prep:
            commands[~self._is_hider] = IDLE  # frozen seekers: their actions have no effect
        self._apply_actions(commands)
        self.arena.step(self.config.substeps)
        box_before = self._box_pos
        self._read_state()
        self._step_count += 1
        if prep:
            self._box_movement_prep += float(np.hypot(*(self._box_pos - box_before).T).sum())
            if self._step_count == self._prep_steps:
                self._pin_seekers(False)
        self._sense()
        rewards = self._rewards(prep)
        self._last_prep = prep
        return rewards

    def _parse_actions(self, actions: dict) -> np.ndarray:
        """Validate the action dict; one row of 5 integers per agent (in agent order)."""
        if len(actions) == len(self.possible_agents):
            # Fast path: every agent acts with an integer array, as sampled from the action space.
            rows = [actions.get(agent) for agent in self.possible_agents]
            for row in rows:
                if type(row) is not np.ndarray or row.dtype.kind not in "iu" or row.shape != (5,):
                    break
            else:
                commands = np.array(rows, dtype=np.int64)
                if not np.count_nonzero((commands < 0) | (commands >= ACTION_NVEC)):
                    return commands
        self._check_action_dict(actions)
        commands = np.empty((len(self.possible_agents), 5), dtype=np.int64)
        for agent, action in actions.items():
            row = as_action(action)
            if row is None:
                raise ValueError(
                    f"actions[{agent!r}]: must be 5 integers in MultiDiscrete([3, 3, 3, 2, 2]) "
                    f"(drive x, drive y, turn, grab, lock), got {action!r}"
                )
            commands[self._agent_index[agent]] = row
        return commands

    def _apply_actions(self, commands: np.ndarray) -> None:
        """Turn, lock, grab, then set every drive for the coming physics step.

        The per-agent rules run on plain Python lists: with a handful of agents
        that is cheaper than numpy's per-call overhead.
        """
        turn = commands[:, 2] - 1
        if np.count_nonzero(turn):
            self._headings = np.mod(self._headings + turn * self.config.turn_step, 2.0 * math.pi)
        lock, grab = (commands[:, 4] == 1).tolist(), (commands[:, 3] == 1).tolist()
        presses = [now and not before for now, before in zip(lock, self._lock_pressed)]
        self._lock_pressed = lock
        wants = [g and h < 0 for g, h in zip(grab, self._holding.tolist())]
        asking = [p or w for p, w in zip(presses, wants)]
        near = self._reachable_boxes(asking) if True in asking else None
        if near is not None and True in presses:
            self._lock(presses, near)
        self._grab(grab, wants, near)
        direction = (commands[:, :2] - 1).astype(np.float64)
        if np.count_nonzero(direction[:, 0] * direction[:, 1]):  # diagonal: the same top speed
            direction /= np.maximum(1.0, np.hypot(direction[:, 0], direction[:, 1]))[:, None]
        self.arena.drive_with_velocity(direction * self._spec.max_speed)  # pinned seekers stay put

    def _reachable_boxes(self, who: list[bool]) -> list[list[float]]:
        """For the agents in ``who``: per box, the gap from the agent's surface to the box's
        boundary, +inf where the agent does not see the box or it is beyond ``grab_reach``.

        Plain floats: only a few agent-box pairs are ever asked about in one step.
        """
        reach, radius = self.config.grab_reach, self._spec.radius
        boxes = self._box_state.tolist()
        half = self.arena.box_half_extents.tolist()
        sees = self._sees_boxes.tolist()
        out: list[list[float]] = []
        for i, (x, y) in enumerate(self._positions.tolist()):
            row = [math.inf] * len(boxes)
            if who[i]:
                for k, ((bx, by, _, _, angle), (hx, hy)) in enumerate(zip(boxes, half)):
                    if sees[i][k]:
                        c, s = math.cos(angle), math.sin(angle)
                        dx, dy = x - bx, y - by
                        qx = abs(dx * c + dy * s) - hx  # into the box's frame
                        qy = abs(-dx * s + dy * c) - hy
                        gap = math.hypot(max(qx, 0.0), max(qy, 0.0)) - radius
                        if gap <= reach:
                            row[k] = gap
            out.append(row)
        return out

    def _lock(self, presses: list[bool], near: list[list[float]]) -> None:
        """Lock presses (1 after 0): each box changes state at most once per step."""
        changed = set()
        for i, pressed in enumerate(presses):
            if not pressed or not near[i]:
                continue
            row = near[i]
            box = min(range(len(row)), key=row.__getitem__)
            if row[box] == math.inf or box in changed:
                continue
            team = int(self._team[i])
            if self._lock_team[box] < 0:
                self._lock_team[box] = team
                self._locks[team] += 1
                self.arena.freeze_box(box)
                for j in np.flatnonzero(self._holding == box).tolist():
                    self._release(j)
                changed.add(box)
            elif self._lock_team[box] == team:
                self._lock_team[box] = -1
                self.arena.unfreeze_box(box)
                changed.add(box)

    def _grab(self, grab: list[bool], wants: list[bool], near: list[list[float]] | None) -> None:
        """Grab 1 takes (or keeps) hold of the nearest unlocked box seen within reach; 0 lets go."""
        for i, (g, held) in enumerate(zip(grab, self._holding.tolist())):
            if held >= 0 and not g:
                self._release(i)
        if near is None or True not in wants:
            return
        free = (self._lock_team < 0).tolist()
        for i, want in enumerate(wants):
            if not want or self._holding[i] >= 0:
                continue
            row = [gap if ok else math.inf for gap, ok in zip(near[i], free)]
            if not row:
                continue
            box = min(range(len(row)), key=row.__getitem__)
            if row[box] < math.inf:
                self._grab_joints[i] = self.arena.join_agent_to_box(i, box, self.config.grab_force)
                self._holding[i] = box
                self._grabs[int(self._team[i])] += 1

    def _release(self, i: int) -> None:
        self.arena.remove_joint(self._grab_joints[i])
        self._grab_joints[i] = None
        self._holding[i] = -1

    def _pin_seekers(self, pinned: bool) -> None:
        """Pin seekers where they stand during preparation (:meth:`marl.arena.Arena.pin_agents`), or let them go."""
        if pinned:
            self.arena.pin_agents(np.flatnonzero(~self._is_hider).tolist())
        else:
            self.arena.unpin_agents()

    def _read_state(self) -> None:
        """Agent (x, y, vx, vy, angle) and box (x, y, vx, vy, angle) rows, from one batched read."""
        self._agent_state, self._box_state = self.arena.body_states()
        self._positions, self._velocities = self._agent_state[:, :2], self._agent_state[:, 2:4]
        self._box_pos, self._box_vel, self._box_angle = self._box_state[:, :2], self._box_state[:, 2:4], self._box_state[:, 4]

    def _sense(self) -> None:
        self._rays, self._sees_agents, self._sees_boxes = self._senses.sense(
            self.arena.static_boxes,
            self._positions,
            self.arena.radii,
            self._headings,
            self._box_pos,
            self._box_angle,
            self.arena.box_half_extents,
        )
        self._hider_seen = bool(np.count_nonzero(self._sees_agents[self._seeker_hider]))
        pos = self._positions
        self._outside = ((pos < 0.0) | (pos > self._scale_xy)).any(axis=1)

    def _rewards(self, prep: bool) -> np.ndarray:
        if prep:
            return np.zeros(len(self.possible_agents))
        self._play_steps += 1
        self._hidden_steps += not self._hider_seen
        hider = -1.0 if self._hider_seen else 1.0
        return np.where(self._is_hider, hider, -hider) + self.config.out_of_area_penalty * self._outside

    # --- observations and infos ----------------------------------------------------------

    def _observe_array(self, out: np.ndarray | None = None) -> np.ndarray:
        obs = self._observer.observe(
            self._step_count, self._prep_steps, self._agent_state, self._headings, self._holding, self._lock_pressed,
            self._sees_agents, self._sees_boxes, self._box_state, self._lock_team, self._rays,
        )  # fmt: skip
        if out is None:
            return obs
        out[:] = obs
        return out

    def _infos(self) -> dict[str, dict]:
        hidden = self._hidden_steps / self._play_steps if self._play_steps else 0.0
        locked = self._lock_team.tolist()
        seekers = ~self._is_hider
        seen = np.where(
            self._is_hider, self._sees_agents[seekers].any(axis=0), self._sees_agents[:, self._is_hider].any(axis=1)
        ).tolist()
        holding, outside = self._holding.tolist(), self._outside.tolist()
        grabs, locks = self._grabs, self._locks
        infos = {}
        for i, agent in enumerate(self.possible_agents):
            infos[agent] = {
                "team": self._team_names[i],
                "preparation": self._last_prep,
                "hider_seen": self._hider_seen,
                "hidden_fraction": hidden,
                "play_steps": self._play_steps,
                "box_movement_prep": self._box_movement_prep,
                "grabs": {"hider": grabs[HIDER], "seeker": grabs[SEEKER]},
                "locks": {"hider": locks[HIDER], "seeker": locks[SEEKER]},
                "locked_boxes": {"hider": locked.count(HIDER), "seeker": locked.count(SEEKER)},
                "seen": seen[i],
                "holding": holding[i],
                "out_of_play_area": outside[i],
            }
        return infos

    # --- state for tests, analysis and rendering ----------------------------------------

    @property
    def agent_positions(self) -> np.ndarray:
        """(N, 2) agent centres in metres, a copy."""
        return self._positions.copy()

    @property
    def agent_headings(self) -> np.ndarray:
        """(N,) headings in radians (from east towards north on the page), a copy."""
        return self._headings.copy()

    @property
    def box_positions(self) -> np.ndarray:
        """(B, 2) box centres in metres, a copy."""
        return self._box_pos.copy()

    @property
    def box_angles(self) -> np.ndarray:
        """(B,) box angles in radians (Pymunk body angles), a copy."""
        return self._box_angle.copy()

    @property
    def box_half_extents(self) -> np.ndarray:
        """(B, 2) half width and half height of every box, a copy."""
        return self.arena.box_half_extents.copy()

    @property
    def is_hider(self) -> np.ndarray:
        """(N,) bool in agent order: True for hiders, a copy."""
        return self._is_hider.copy()

    @property
    def step_count(self) -> int:
        """Env steps taken this episode."""
        return self._step_count

    @property
    def prep_steps(self) -> int:
        """Steps of the preparation phase (seekers frozen)."""
        return self._prep_steps

    @property
    def box_locks(self) -> list[str | None]:
        """Per box: the team that locked it (``"hider"`` / ``"seeker"``) or None."""
        return [TEAMS[t] if t >= 0 else None for t in self._lock_team.tolist()]

    @property
    def holding(self) -> dict[str, int]:
        """Per agent: the index of the box it holds, -1 for none."""
        return dict(zip(self.possible_agents, self._holding.tolist()))

    @property
    def sees_agents(self) -> np.ndarray:
        """(N, N) bool: ``[i, j]`` is True when agent i sees agent j now, a copy."""
        return self._sees_agents.copy()

    @property
    def sees_boxes(self) -> np.ndarray:
        """(N, B) bool: ``[i, b]`` is True when agent i sees box b now, a copy."""
        return self._sees_boxes.copy()

    @property
    def in_preparation(self) -> bool:
        """True while the next step is in the preparation phase."""
        return self._step_count < self._prep_steps

    # --- rendering -------------------------------------------------------------------

    def _draw(self) -> np.ndarray:
        if self._floor_cache is None or self._floor_cache[0] != self.plan.rows:
            self._floor_cache = (self.plan.rows, drawing.floor(self.plan))
        return drawing.frame(self, self._floor_cache[1])


def parallel_env(**kwargs) -> HideAndSeekEnv:
    """The parallel (PettingZoo ``ParallelEnv``) hide-and-seek; keywords as in HideAndSeekConfig."""
    return HideAndSeekEnv(**kwargs)


def env(**kwargs):
    """The AEC version of hide-and-seek, through ``parallel_to_aec``."""
    return aec(parallel_env, **kwargs)


def vector_env(num_envs: int = 16, **kwargs) -> ArenaVectorEnv:
    """``num_envs`` games stepped as one batch, one slot per agent (:class:`envs.vector.ArenaVectorEnv`)."""
    return ArenaVectorEnv(partial(HideAndSeekEnv, **kwargs), num_envs)
