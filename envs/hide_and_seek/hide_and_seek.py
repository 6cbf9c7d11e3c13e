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
    planks come closer to covering the doors, ``room_shaping`` as more hiders stand in their room.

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
    ``box_door_min_distance``, ``door_shaping``, ``hider_behind_box_probability``, ``room_shaping``) sets it from this episode on; unnamed
    things keep their seeded random start; any other key is refused, naming the
    options there are (PettingZoo's API-test probe ``"options"`` aside).

Version History
    v1: thin walls and planks, room spawns, the hold-to-unlock lock, rigid locks and
        frozen seekers, 80-step episodes, 16 rays, plank orientation as cos 2b / sin 2b,
        random doors and the door curriculum, ``state()``, fort and chase statistics;
        later the curriculum knobs ``hider_room_probability``, ``fort_bonus``,
        ``box_door_distance``, ``box_door_min_distance``, ``door_shaping`` and
        ``hider_behind_box_probability``, and ``room_shaping`` (0 by default: v1's episodes unchanged).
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

from envs.base import ArenaEnv, BatchSlot, ObservationLayout, aec
from envs.vector import ArenaVectorEnv
from envs.vector import vector_env as batched
from envs.hide_and_seek import drawing, layouts, spawns
from envs.hide_and_seek.actions import action_nvec, checked_rows, sampled_rows
from envs.hide_and_seek.arenas import HIDER, SEEKER, HideAndSeekArenas
from envs.hide_and_seek.config import CURRICULUM_KNOBS, RENDER_MODES, HideAndSeekConfig, HideAndSeekV0Config, check_knob
from envs.hide_and_seek.state import PublicState


def _knob(name: str, doc: str) -> property:
    """A curriculum knob as a property: read, or set between episodes (checked; it applies from the next reset)."""

    def get(self) -> float:
        return self._knob_values[name]

    def set(self, value: float) -> None:
        self._knob_values[name] = check_knob(name, value, self.config.box_spawn)

    return property(get, set, doc=f"{doc}; set it between episodes, it applies from the next reset.")


class HideAndSeekEnv(PublicState, BatchSlot, ArenaEnv):
    """Hiders vs seekers, v1. Build it with :func:`parallel_env` / :func:`env`.

    The episode's state and its step live in a :class:`envs.hide_and_seek.arenas.HideAndSeekArenas`:
    this env's own batch of one, or (``vector_env``) arena ``k`` of the vector env's batch."""

    config_class = HideAndSeekConfig
    #: Curriculum knobs: attributes a training schedule may set between episodes
    #: (:meth:`envs.vector.ArenaVectorEnv.set_knobs`); each applies from the next reset.
    knobs = CURRICULUM_KNOBS

    #: The keys of ``reset(options=...)`` (see the module docstring): placements and the knobs.
    reset_options = ("agent_positions", "agent_headings", "box_positions", "box_angles", *CURRICULUM_KNOBS)
    #: How :class:`envs.vector.ArenaVectorEnv` steps many of these at once: one batch of K arenas.
    batch_stepper = HideAndSeekArenas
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
        self._plan_room, self._plan_walls = cfg.room, cfg.walls  # the config's own, as every reset of a fixed plan has them
        self.room = self._plan_room
        self.render_mode = cfg.render_mode
        self._set_agents([f"hider_{i}" for i in range(cfg.n_hiders)] + [f"seeker_{i}" for i in range(cfg.n_seekers)])
        self._batch, self._slot = HideAndSeekArenas(cfg), 0  # a batch of one arena until a vector env joins it
        self._started = False  # an episode started (reset) in this env's arena
        self._observation_space = self._batch.observer.space
        self.state_space = self._batch.state_space
        self._nvec = action_nvec(cfg.lock_rule)
        self._action_space = spaces.MultiDiscrete(self._nvec)
        self._floor_cache: tuple | None = None
        self._knob_values = {knob: float(getattr(cfg, knob)) for knob in CURRICULUM_KNOBS}

    @property
    def _step_count(self) -> int:
        return int(self._batch.step_count[self._slot])

    @property
    def use_compiled(self) -> bool:
        """Sense and observe through the compiled kernels (on whenever numba imports; :attr:`marl.sensing.Senses.use_compiled`,
        :data:`envs.hide_and_seek.kernels.observations`); off, through their numpy twins."""
        return self._batch.use_compiled

    @use_compiled.setter
    def use_compiled(self, value: bool) -> None:
        self._batch.use_compiled = value

    # --- spaces ----------------------------------------------------------------------

    @property
    def obs_size(self) -> int:
        return self._batch.observer.layout.size

    @property
    def observation_layout(self) -> ObservationLayout:
        """The observation's fields by name (the table of the module docstring)."""
        return self._batch.observer.layout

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
    room_shaping = _knob("room_shaping", "The hiders' reward for their share in the room growing in preparation (see the config)")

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
        self.room = self._plan_room
        if cfg.random_doors and self.room is not None:
            self.plan = layouts.with_random_doors(cfg.plan, self._plan_room, self._rng)
            self.room = layouts.find_room(self.plan)
        walls = self._plan_walls if self.plan is cfg.plan else thin_wall_rectangles(self.plan, cfg.wall_thickness)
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

        arena = Arena(self.plan, dt=cfg.dt, walls=walls)
        for xy in agent_xy.tolist():
            arena.add_agent(tuple(xy), cfg.agent_spec)
        for xy, angle in zip(box_xy.tolist(), box_angles.tolist()):
            arena.add_box(tuple(xy), cfg.box_spec, angle)
        knobs = self._knob_values
        self._batch.start(self._slot, arena, self.room, headings, knobs["fort_bonus"], knobs["door_shaping"], knobs["room_shaping"])
        self._started = True
        self.agents = list(self.possible_agents)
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

    # --- step: the batch of one's pipeline (HideAndSeekArenas.advance) ------------------------

    def _advance(self, commands: np.ndarray) -> np.ndarray:
        """One env step of this env's batch of one (:meth:`HideAndSeekArenas.advance`): actions, the
        physics substeps, the preparation bookkeeping, senses, rewards."""
        if self._batch.n_arenas != 1:
            raise ValueError("step: this env is an arena of a vector env; step the vector env")
        return self._batch.advance(commands)

    def _parse_actions(self, actions: dict) -> np.ndarray:
        """Validate the action dict; one row of 5 integers per agent (in agent order)."""
        commands = sampled_rows(actions, self.possible_agents, self._nvec)
        if commands is None:
            self._check_action_dict(actions)
            commands = checked_rows(actions, self._agent_index, self._nvec)
        return commands

    # --- observations and infos ----------------------------------------------------------

    def _observe_array(self, out: np.ndarray | None = None) -> np.ndarray:
        obs = np.empty((self._batch.n_agents, self.obs_size), dtype=np.float32) if out is None else out
        self._batch.observe(obs, self._slot)
        return obs

    def state(self) -> np.ndarray:
        """The full unmasked state (``state_space``), for a centralised critic; see the module docstring."""
        self._require_reset("state()")
        return self._batch.states(self._slot)[0]

    def _infos(self) -> dict[str, dict]:
        a, k = self._batch, self._slot
        play, hidden_steps = int(a.play_steps[k]), int(a.hidden_steps[k])
        hidden = hidden_steps / play if play else 0.0
        chase = (play - hidden_steps) / play if play else 0.0
        locked = a.lock_team[k].tolist()
        # Plain Python over a handful of agents (cheaper than numpy's per-call cost): a hider is
        # seen when some seeker sees it; a seeker "seen" when it sees some hider.
        sees, hider = a.sees_agents[a.rows(k)].tolist(), a.is_hider.tolist()
        seen = [any(row[i] for row, h in zip(sees, hider) if not h) if hider[i] else any(x for x, h in zip(sees[i], hider) if h)
                for i in range(len(hider))]  # fmt: skip
        holding, outside, team = a.holding[k].tolist(), a.outside[k].tolist(), a.team.tolist()
        fort_now = HIDER in locked and a.fort_now(k)  # no hider-locked box: no fort (the test's own answer)
        per_team = {"grabs": a.grabs[k].tolist(), "locks": a.locks[k].tolist(), "unlocks": a.unlocks[k].tolist(),
                    "locked_boxes": [locked.count(HIDER), locked.count(SEEKER)], "team_return": a.team_return[k].tolist()}  # fmt: skip
        shared = {
            "preparation": bool(a.last_prep[k]), "hider_seen": bool(a.hider_seen[k]), "hidden_fraction": hidden, "chase_share": chase,
            "play_steps": play, "box_movement_prep": float(a.box_movement[k]), "fort": bool(a.fort[k]), "fort_now": fort_now,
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
        return self._batch.fort_now(self._slot)

    @property
    def shapes_preparation(self) -> bool:
        """This episode has a preparation-shaping knob on (``fort_bonus``, ``door_shaping``, ``room_shaping``, as at its reset)."""
        self._require_reset("shapes_preparation")
        return self._batch.shapes_preparation(self._slot)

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
