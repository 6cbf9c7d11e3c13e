"""hide_and_seek_v1 (and v0): hiders and seekers, boxes to grab and lock, a preparation phase, line of sight.

Description
    A 2D, CPU-only PettingZoo ``ParallelEnv`` after OpenAI's multi-agent
    hide-and-seek ("Emergent Tool Use From Multi-Agent Autocurricula",
    mae_envs). Two teams, hiders (``hider_0 ..``) and seekers
    (``seeker_0 ..``), move on a Pymunk arena built from a text floor plan.
    Agents are dynamic circles with a heading; boxes are heavy dynamic
    rectangles with top-down floor friction (they stop when nobody pushes them);
    walls are static. An agent can *grab* a box it sees within reach (a Pymunk
    pivot joint pins the box to it until released; with ``grab_joint="weld"``,
    v1's default, a gear joint also holds the box's angle to the agent's heading,
    as mae's grab) and *lock* it (the box is frozen in place; only the team that
    locked it can unlock it). Seekers are frozen during the preparation phase,
    the first ``prep_fraction`` of the episode, which hiders may use to build a
    shelter; afterwards hiders are rewarded for staying out of every seeker's sight.

    v1 (this module's default, :class:`HideAndSeekEnv`) is a game where a fort can be
    built: thin walls with one-cell doors that a plank (1.5 x 0.5 m) covers from inside
    the hiders' room, planks spawned in the room, hiders spawned anywhere, a grab that
    holds a plank's angle, a lock that random play does not undo, 80-step episodes,
    rigid locks, curriculum knobs and the unmasked ``state()`` for a critic;
    :mod:`envs.hide_and_seek.config` gives each default its reason. v0
    (:class:`HideAndSeekV0Env`, ``envs.hide_and_seek_v0``) is the same code with
    v0's config and replays v0's seeds exactly.

Action Space
    ``MultiDiscrete([3, 3, 3, 2, 3])`` per agent (v0: ``[3, 3, 3, 2, 2]``):

    ======  =======  ========================================================
    index   values   meaning
    ======  =======  ========================================================
    0       0, 1, 2  drive along x: west, none, east
    1       0, 1, 2  drive along y: north, none, south
    2       0, 1, 2  turn: clockwise, none, counter-clockwise (on the page),
                     by ``turn_step`` radians
    3       0, 1     grab: 1 grabs the nearest box it sees within
                     ``grab_reach`` (if not locked) and holds it while 1;
                     0 releases it (``grab_joint``: "pivot", the box
                     turns freely about the agent; "weld", it keeps its
                     angle and a turn of the holder turns it too)
    4       0, 1, 2  lock (v1): 0 nothing; 1 locks the nearest unlocked box
                     seen within reach for the agent's team; 2, held
                     ``unlock_steps`` (5) steps in a row, unlocks the nearest
                     box its own team locked. v0 (0, 1): a press (1 after 0)
                     toggles the nearest box seen within reach.
    ======  =======  ========================================================

    0 in the grab or lock component always means "do nothing". The exact rules
    are in :mod:`envs.hide_and_seek.tools`. The drive is force-limited: for the
    whole env step a pivot joint pulls the agent towards the commanded velocity
    (the direction of components 0-1, scaled to ``max_speed``; none = brake)
    with at most ``drive_force``, so walls, boxes and other agents resist it by
    real collisions. A box grabbed or locked must be *seen* (see Vision) when
    the action is taken. During preparation every seeker's action is ignored
    and seekers are pinned in place (v1: kinematic, so nothing shoves them).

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
    lock pressed       1          own lock component of the last step was 1
    agents             6 * (N-1)  one slot per other agent in agent order:
                                  team (1 hider, 0 seeker), visible, rel x, rel y
                                  (/ span, clipped to [-1, 1]), rel velocity
                                  (/ max_speed, clipped to [-2, 2]); all but the
                                  team are 0 when not seen
    boxes              9 * B      one slot per box: visible, rel x, rel y (/ span),
                                  rel velocity (/ max_speed), orientation
                                  (square boxes: cos 4b, sin 4b; planks: cos 2b,
                                  sin 2b: what looks the same stays the same), locked
                                  by own team, locked by the other team; all 0 when not seen
    rays               n_rays     range-finder distance / ray_range, ray k at the
                                  heading + 2 pi k / n_rays, stopped by walls,
                                  boxes and other agents
    =================  =========  ===============================================

    ``state()`` (``state_space``): the unmasked state, for a centralised critic:
    preparation, time, then per agent team, x, y, vx, vy, cos/sin heading, holding,
    then per box x, y, vx, vy, orientation, locked by hiders, locked by seekers
    (:func:`envs.hide_and_seek.observations.state_layout` names the fields).

Rewards
    Zero-sum by team after the preparation phase: each hider gets +1 per step
    if no hider is seen by any seeker, else -1; each seeker the opposite. An
    agent whose centre is outside the plan rectangle (the play area: only a
    physics glitch or a hand-placed start gets it there) gets an extra
    ``out_of_area_penalty`` (-10) per step. During preparation every reward is 0,
    except for the curriculum's shaping knobs (0 by default): ``fort_bonus`` on the
    step preparation ends if the hiders' room is a fort then, ``door_shaping`` as the
    planks come closer to covering the doors.

Episode End
    No terminal state: the game runs for ``max_cycles`` steps, which truncates
    every agent at once.

Infos
    The same keys at reset and after every step, all numbers (what TorchRL, Tianshou and
    loggers read). Every agent's info carries the emergence statistics of the episode so far
    (the same for all agents) and a few of its own: ``team`` (0 hider, 1 seeker); ``preparation``
    (the step just taken was in preparation); ``hider_seen`` (some seeker sees
    some hider now); ``hidden_fraction`` (share of the play-phase steps so
    far in which no hider was seen; 0.0 before play starts); ``chase_share``
    (share of the play-phase steps in which some seeker saw some hider);
    ``play_steps``; ``box_movement_prep`` (metres all boxes travelled during
    preparation); ``grabs_hider`` / ``grabs_seeker``, ``locks_*`` and ``unlocks_*`` (per team);
    ``locked_boxes_*`` (boxes each team holds locked now); ``fort`` (the hiders'
    room was a fort at the end of preparation: every door covered by a
    hider-locked box, :mod:`envs.hide_and_seek.forts`; False before and without a
    room); ``fort_now``; ``team_return_hider`` / ``team_return_seeker`` (a
    team's return so far, per agent); ``seen`` (a hider: seen by some seeker; a
    seeker: sees some hider); ``holding`` (index of the box held, -1 for none);
    ``out_of_play_area``.

Arguments
    See :class:`envs.hide_and_seek.config.HideAndSeekConfig`; every field is a
    keyword of :func:`parallel_env`. ``reset(options=...)`` may place the
    scene by hand: ``agent_positions`` / ``agent_headings`` (dicts from agent
    name to (x, y) / radians), ``box_positions`` / ``box_angles`` (one entry
    per box); any of the curriculum knobs (``knobs``: ``box_at_door_probability``,
    ``hider_room_probability``, ``fort_bonus``, ``box_door_distance``,
    ``box_door_min_distance``, ``door_shaping``, ``hider_behind_box_probability``) sets it from this episode on; unnamed
    things keep their seeded random start; any other key is refused, naming the
    options there are (PettingZoo's API-test probe ``"options"`` aside).

Version History
    v1: thin walls and planks, room spawns, the hold-to-unlock lock, rigid locks and
        frozen seekers, 80-step episodes, 16 rays, plank orientation as cos 2b / sin 2b,
        random doors and the door curriculum, ``state()``, fort and chase statistics;
        later the curriculum knobs ``hider_room_probability``, ``fort_bonus``,
        ``box_door_distance``, ``box_door_min_distance``, ``door_shaping`` and
        ``hider_behind_box_probability`` (0 by default: v1's episodes unchanged).
    v0: initial release; later, locks and frozen seekers made rigid (a locked box
        yielded up to 1.8 cm to pushing: issue 12), ``rigid_locks=False`` for the old ones.
    Both: infos hold only numbers (``team`` 0 / 1, the per-team dicts flattened into
    ``*_hider`` / ``*_seeker`` keys) and frames a caption band with a key (issue 32); trajectories unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from marl.arena import Arena
from marl.validation import check_finite_array
from marl.floorplan import thin_wall_rectangles
from marl.sensing import Senses

from envs.base import ArenaEnv, ObservationLayout, aec
from envs.vector import ArenaVectorEnv
from envs.vector import vector_env as batched
from envs.hide_and_seek import drawing, forts, layouts, spawns
from envs.hide_and_seek.actions import IDLE, action_nvec, checked_rows, drive_velocities, sampled_rows
from envs.hide_and_seek.batch import HideAndSeekBatch
from envs.hide_and_seek.config import CURRICULUM_KNOBS, RENDER_MODES, HideAndSeekConfig, HideAndSeekV0Config, check_knob
from envs.hide_and_seek.observations import Observer, global_state, state_space
from envs.hide_and_seek.shaping import PreparationShaping
from envs.hide_and_seek.state import PublicState
from envs.hide_and_seek.tools import BoxTools

HIDER, SEEKER = 0, 1


def _knob(name: str, doc: str) -> property:
    """A curriculum knob as a property: read, or set between episodes (checked; it applies from the next reset)."""

    def get(self) -> float:
        return self._knob_values[name]

    def set(self, value: float) -> None:
        self._knob_values[name] = check_knob(name, value, self.config.box_spawn)

    return property(get, set, doc=f"{doc}; set it between episodes, it applies from the next reset.")


class HideAndSeekEnv(BoxTools, PreparationShaping, PublicState, ArenaEnv):
    """Hiders vs seekers, v1. Build it with :func:`parallel_env` / :func:`env`."""

    config_class = HideAndSeekConfig
    #: Curriculum knobs: attributes a training schedule may set between episodes
    #: (:meth:`envs.vector.ArenaVectorEnv.set_knobs`); each applies from the next reset.
    knobs = CURRICULUM_KNOBS

    #: The keys of ``reset(options=...)`` (see the module docstring): placements and the knobs.
    reset_options = ("agent_positions", "agent_headings", "box_positions", "box_angles", *CURRICULUM_KNOBS)
    #: Steps the arenas of a vector env together (:class:`envs.vector.ArenaVectorEnv`).
    batch_stepper = HideAndSeekBatch
    metadata = {
        "name": "hide_and_seek_v1",
        "render_modes": list(RENDER_MODES),
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(self, **kwargs):
        self.config = self._build_config(self.config_class, kwargs)
        cfg = self.config
        self.plan = cfg.plan
        self.room = cfg.room
        self.render_mode = cfg.render_mode
        nh, ns, nb = cfg.n_hiders, cfg.n_seekers, cfg.n_boxes
        self._set_agents([f"hider_{i}" for i in range(nh)] + [f"seeker_{i}" for i in range(ns)])
        n = cfg.n_agents
        self._team = np.array([HIDER] * nh + [SEEKER] * ns, dtype=np.int64)
        self._is_hider = self._team == HIDER
        self._reward_sign = np.where(self._is_hider, 1.0, -1.0)
        self._spec, self._box_spec = cfg.agent_spec, cfg.box_spec
        self._prep_steps = cfg.prep_steps
        self._scale_xy = np.array([self.plan.width, self.plan.height], dtype=np.float64)
        self._span = float(max(self.plan.width, self.plan.height))
        self._symmetry = 4 if cfg.box_dimensions[0] == cfg.box_dimensions[1] else 2
        self._senses = Senses(n, nb, cfg.n_rays, cfg.ray_range, cfg.vision_half_angle, cfg.vision_range)
        self._observer = Observer(
            self._is_hider, nb, cfg.n_rays, self._span, self._scale_xy, self._spec.max_speed, cfg.ray_range, cfg.max_cycles,
            self._symmetry,
        )  # fmt: skip
        self._observation_space = self._observer.space
        self.state_space = state_space(n, nb)
        self._seeker_hider = np.ix_(~self._is_hider, self._is_hider)
        self._nvec = action_nvec(cfg.lock_rule)
        self._action_space = spaces.MultiDiscrete(self._nvec)
        self._floor_cache: tuple | None = None
        self._knob_values = {knob: float(getattr(cfg, knob)) for knob in CURRICULUM_KNOBS}
        self.arena: Arena | None = None

    @property
    def use_compiled(self) -> bool:
        """Sense and observe through the compiled kernels (on whenever numba imports; :attr:`marl.sensing.Senses.use_compiled`,
        :data:`envs.hide_and_seek.kernels.observations`); off, through their numpy twins."""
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

    def _checked_knob(self, name: str, value) -> float:
        """``value`` for the knob ``name``, checked as its setter checks it (a ValueError naming it)."""
        return check_knob(name, value, self.config.box_spawn)

    box_at_door_probability = _knob("box_at_door_probability", "The door curriculum knob (see the config)")
    hider_room_probability = _knob("hider_room_probability", "The hiders-in-the-room curriculum knob (see the config)")
    fort_bonus = _knob("fort_bonus", "The hiders' reward for a fort at the end of preparation (see the config)")
    box_door_distance = _knob("box_door_distance", "How far in front of the door a door-start box may lie (see the config)")
    box_door_min_distance = _knob("box_door_min_distance", "How far in front of the door a door-start box lies at least (see the config)")
    door_shaping = _knob("door_shaping", "The hiders' reward per metre the planks come closer to the doors in preparation (see the config)")
    hider_behind_box_probability = _knob("hider_behind_box_probability", "The chance that a hider starts behind the door-start box (see the config)")

    # --- reset -------------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start a new episode (a fresh plan for ``layout="rooms"``); see the module docstring for ``options``."""
        options = self._check_options(options)
        self._seed_rng(seed)
        cfg = self.config
        for knob in CURRICULUM_KNOBS:
            if knob in options:
                self._knob_values[knob] = float(options[knob])  # checked by _check_options
        self.plan = cfg.make_plan(self._rng)
        self.room = cfg.room
        if cfg.random_doors and self.room is not None:
            self.plan = layouts.with_random_doors(cfg.plan, cfg.room, self._rng)
            self.room = layouts.find_room(self.plan)
        walls = cfg.walls if self.plan is cfg.plan else thin_wall_rectangles(self.plan, cfg.wall_thickness)
        if cfg.hider_spawn == "plan" and cfg.box_spawn == "plan":
            agent_xy, box_xy, box_angles, facing = spawns.plan_spawns(self.plan, cfg.n_hiders, cfg.n_seekers, cfg.n_boxes, self._rng)
        else:
            agent_xy, box_xy, box_angles, facing = spawns.room_spawns(
                cfg, self.plan, self.room, walls, self._rng,
                *(self._knob_values[k] for k in ("box_at_door_probability", "hider_room_probability", "box_door_distance",
                                                 "box_door_min_distance", "hider_behind_box_probability")),
            )  # fmt: skip
        headings = self._rng.uniform(0.0, 2.0 * math.pi, cfg.n_agents)
        for index, heading in facing.items():
            headings[index] = heading
        for name, xy in options.get("agent_positions", {}).items():
            agent_xy[self._agent_index[name]] = xy
        for name, angle in options.get("agent_headings", {}).items():
            headings[self._agent_index[name]] = angle
        if "box_positions" in options:
            box_xy[:] = options["box_positions"]
        if "box_angles" in options:
            box_angles[:] = options["box_angles"]

        self.arena = Arena(self.plan, dt=cfg.dt, walls=walls)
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
        self._unlock_progress = [0] * n
        self._unlock_target: list = [None] * n
        self._step_count = 0
        self._play_steps = 0
        self._hidden_steps = 0
        self._box_movement_prep = 0.0
        self._grabs, self._locks, self._unlocks = [0, 0], [0, 0], [0, 0]
        self._team_return = [0.0, 0.0]
        self._fort = False
        self._fort_cache: tuple | None = None  # (hider-locked boxes' poses, fort_now) of this episode
        self._pin_seekers(self._prep_steps > 0)
        self.agents = list(self.possible_agents)
        self._read_state()
        self._start_shaping()
        self._sense()
        self._last_prep = self._prep_steps > 0
        return self._observe(), self._infos()

    def _check_options(self, options: dict | None) -> dict:
        """``reset``'s options checked whole (keys, then each value) with the env unchanged."""
        options = self._options_dict(options)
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
        for knob in CURRICULUM_KNOBS:
            if knob in options:
                check_knob(knob, options[knob], cfg.box_spawn, label=f"options[{knob!r}]")
        return options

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
                self._fort = self.fort_now
        self._sense()
        rewards = self._rewards(prep)
        if prep and self.shapes_preparation:
            self._shape_preparation(rewards, self._team_return, self._step_count == self._prep_steps)
        self._last_prep = prep
        return rewards

    def _parse_actions(self, actions: dict) -> np.ndarray:
        """Validate the action dict; one row of 5 integers per agent (in agent order)."""
        commands = sampled_rows(actions, self.possible_agents, self._nvec)
        if commands is None:
            self._check_action_dict(actions)
            commands = checked_rows(actions, self._agent_index, self._nvec)
        return commands

    def _apply_actions(self, commands: np.ndarray) -> None:
        """Turn, lock, grab (:mod:`envs.hide_and_seek.tools`), then set every drive for the coming physics step."""
        turn = commands[:, 2] - 1
        if np.count_nonzero(turn):
            self._headings = np.mod(self._headings + turn * self.config.turn_step, 2.0 * math.pi)
            self._turn_held_boxes(turn)
        self._use_tools(commands)
        self.arena.drive_with_velocity(drive_velocities(commands, self._spec.max_speed))  # pinned seekers stay put

    def _use_tools(self, commands: np.ndarray, may_reach: bool = True) -> None:
        """The lock and grab rules of one step. ``may_reach=False`` says no agent sees a box within
        reach (a batch knows it for all arenas at once), which spares the search and changes nothing.

        The per-agent rules run on plain Python lists: with a handful of agents
        that is cheaper than numpy's per-call overhead.
        """
        values, grab = commands[:, 4].tolist(), (commands[:, 3] == 1).tolist()
        lock = [v == 1 for v in values]
        wants = [g and h < 0 for g, h in zip(grab, self._holding.tolist())]
        if self.config.lock_rule == "toggle":
            presses = [now and not before for now, before in zip(lock, self._lock_pressed)]
            asking = [p or w for p, w in zip(presses, wants)]
            near = self._reachable_boxes(asking) if may_reach and True in asking else None
            if near is not None and True in presses:
                self._toggle_locks(presses, near)
        else:
            asking = [v != 0 or w for v, w in zip(values, wants)]
            near = self._reachable_boxes(asking) if may_reach and True in asking else None
            self._hold_locks(values, near)
        self._lock_pressed = lock
        self._grab(grab, wants, near)

    def _pin_seekers(self, pinned: bool) -> None:
        """Pin seekers where they stand during preparation (:meth:`marl.arena.Arena.pin_agents`), or let them go."""
        if pinned:
            self.arena.pin_agents(np.flatnonzero(~self._is_hider).tolist(), rigid=self.config.rigid_locks)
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
        if not self._outside.any():  # everyone in the play area: +-1 each, so each team's mean is exactly its value
            self._team_return[HIDER] += hider
            self._team_return[SEEKER] -= hider
            return self._reward_sign * hider
        r = np.where(self._is_hider, hider, -hider) + self.config.out_of_area_penalty * self._outside
        self._team_return[HIDER] += float(r[self._is_hider].mean())
        self._team_return[SEEKER] += float(r[~self._is_hider].mean())
        return r

    # --- observations and infos ----------------------------------------------------------

    def _observe_array(self, out: np.ndarray | None = None) -> np.ndarray:
        if self.use_compiled:  # the compiled kernel (envs.hide_and_seek.kernels), the same numbers as numpy's
            out = np.empty((self.config.n_agents, self.obs_size), dtype=np.float32) if out is None else out
            return self._observer.fill(
                out, np.array([self._step_count]), self._prep_steps, self._agent_state, self._headings, self._holding,
                np.array(self._lock_pressed, dtype=bool), self._sees_agents, self._sees_boxes, self._box_state,
                self._lock_team, self._rays,
            )  # fmt: skip
        obs = self._observer.observe(
            self._step_count, self._prep_steps, self._agent_state, self._headings, self._holding, self._lock_pressed,
            self._sees_agents, self._sees_boxes, self._box_state, self._lock_team, self._rays,
        )  # fmt: skip
        if out is None:
            return obs
        out[:] = obs
        return out

    def state(self) -> np.ndarray:
        """The full unmasked state (``state_space``), for a centralised critic; see the module docstring."""
        self._require_reset("state()")
        return global_state(
            self.state_space, self.in_preparation, self._step_count / self.config.max_cycles, self._is_hider,
            self._agent_state, self._headings, self._holding, self._box_state, self._lock_team, self._scale_xy,
            self._spec.max_speed, self._symmetry,
        )  # fmt: skip

    def _infos(self) -> dict[str, dict]:
        hidden = self._hidden_steps / self._play_steps if self._play_steps else 0.0
        chase = (self._play_steps - self._hidden_steps) / self._play_steps if self._play_steps else 0.0
        locked = self._lock_team.tolist()
        # Plain Python over a handful of agents (cheaper than numpy's per-call cost): a hider is
        # seen when some seeker sees it; a seeker "seen" when it sees some hider.
        sees, hider = self._sees_agents.tolist(), self._is_hider.tolist()
        seen = [any(row[i] for row, h in zip(sees, hider) if not h) if hider[i] else any(x for x, h in zip(sees[i], hider) if h)
                for i in range(len(hider))]  # fmt: skip
        holding, outside, team = self._holding.tolist(), self._outside.tolist(), self._team.tolist()
        fort_now = HIDER in locked and self.fort_now  # no hider-locked box: no fort (the test's own answer)
        per_team = {"grabs": self._grabs, "locks": self._locks, "unlocks": self._unlocks,
                    "locked_boxes": [locked.count(HIDER), locked.count(SEEKER)], "team_return": self._team_return}  # fmt: skip
        shared = {
            "preparation": self._last_prep, "hider_seen": self._hider_seen, "hidden_fraction": hidden, "chase_share": chase,
            "play_steps": self._play_steps, "box_movement_prep": self._box_movement_prep, "fort": self._fort, "fort_now": fort_now,
            **{f"{key}_{name}": values[t] for key, values in per_team.items() for t, name in ((HIDER, "hider"), (SEEKER, "seeker"))},
        }  # fmt: skip
        infos = {}
        for i, agent in enumerate(self.possible_agents):
            infos[agent] = {"team": team[i], **shared, "seen": seen[i], "holding": holding[i], "out_of_play_area": outside[i]}
        return infos

    @property
    def fort_now(self) -> bool:
        """Every door of the hiders' room is covered by a hider-locked box now (:mod:`envs.hide_and_seek.forts`)."""
        self._require_reset("fort_now")
        if self.room is None or not self.config.n_boxes:
            return False
        mask = self._lock_team == HIDER
        # The answer depends on the hider-locked boxes' poses alone (the room and walls are the
        # episode's): kept while they stay put, as rigid locks keep them, so infos do not redo it.
        key = (mask.tobytes(), self._box_pos[mask].tobytes(), self._box_angle[mask].tobytes())
        if self._fort_cache is None or self._fort_cache[0] != key:
            fort = forts.is_fort(
                self.room, self.config.wall_thickness, self._box_pos, self._box_angle, self.arena.box_half_extents,
                mask, self.arena.static_boxes,
            )  # fmt: skip
            self._fort_cache = (key, fort)
        return self._fort_cache[1]

    # --- rendering -------------------------------------------------------------------

    def _draw(self) -> np.ndarray:
        if self._floor_cache is None or self._floor_cache[0] != self.plan.rows:
            self._floor_cache = (self.plan.rows, drawing.floor(self.plan, None if self.config.wall_thickness >= 1 else self.arena.static_boxes))
        return drawing.frame(self, self._floor_cache[1])


class HideAndSeekV0Env(HideAndSeekEnv):
    """Hiders vs seekers, v0: the same code with :class:`HideAndSeekV0Config` (v0's trajectories, seed for seed)."""

    config_class = HideAndSeekV0Config
    metadata = {**HideAndSeekEnv.metadata, "name": "hide_and_seek_v0"}


def parallel_env(**kwargs) -> HideAndSeekEnv:
    """The parallel (PettingZoo ``ParallelEnv``) hide_and_seek_v1; keywords as in HideAndSeekConfig."""
    return HideAndSeekEnv(**kwargs)


def env(**kwargs):
    """The AEC version of hide_and_seek_v1, through ``parallel_to_aec``."""
    return aec(parallel_env, **kwargs)


def vector_env(num_envs: int = 16, with_state: bool = False, **kwargs) -> ArenaVectorEnv:
    """``num_envs`` games stepped as one batch, one slot per agent (:class:`envs.vector.ArenaVectorEnv`);
    ``with_state``: each slot's observation ends with the arena's ``state()``."""
    return batched(HideAndSeekEnv, num_envs, with_state, **kwargs)


def parallel_env_v0(**kwargs) -> HideAndSeekV0Env:
    """The parallel hide_and_seek_v0; keywords as in HideAndSeekV0Config."""
    return HideAndSeekV0Env(**kwargs)


def env_v0(**kwargs):
    """The AEC version of hide_and_seek_v0."""
    return aec(parallel_env_v0, **kwargs)


def vector_env_v0(num_envs: int = 16, with_state: bool = False, **kwargs) -> ArenaVectorEnv:
    """``num_envs`` hide_and_seek_v0 games stepped as one batch (:class:`envs.vector.ArenaVectorEnv`)."""
    return batched(HideAndSeekV0Env, num_envs, with_state, **kwargs)
