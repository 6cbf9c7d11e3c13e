"""Configuration of hide-and-seek: one frozen dataclass per version, validated on construction.

:class:`HideAndSeekConfig` holds ``hide_and_seek_v1``'s defaults; :class:`HideAndSeekV0Config`
is the same code with ``hide_and_seek_v0``'s defaults (thick walls, square boxes, spawns
from the plan, the toggling lock, the pivot grab), so v0 plays as it always did, except that its locks and
frozen seekers are rigid now (the first release's joint-held ones yielded: a defect;
``rigid_locks=False`` brings them back, to replay old episodes to the bit).

Why v1's defaults (after OpenAI's quadrant game, mae_envs, and what a random start can reach):

- ``wall_thickness=0.3``: thin walls, so a one-cell door is a 1 m gap in a wall line that a
  plank lying against the wall covers from inside (v0's door was a 1 m tunnel that a 0.9 m
  box had to be slid *into* with 5 cm to spare; random hiders never managed it).
- ``box_shape=(1.5, 0.5)``: planks 1.5 m long, 0.25 m longer than the door on each side.
- ``box_spawn="room"``: every box starts in the hiders' room (v0: 1/6 of episodes had none there).
- ``hider_spawn="anywhere"``: hiders start on random free cells, so hiding is worth
  learning from the start (v0's hiders spawned in the room and random ones were 85% hidden).
- ``lock_rule="hold_to_unlock"``: lock (1) and unlock (2) are separate values of the lock
  component, and unlocking needs the unlock held ``unlock_steps`` steps in a row, so random
  play rarely undoes a lock (v0's toggle undid about five locks an episode).
- ``max_cycles=80``, ``prep_fraction=0.4``: mae's episode (32 steps of preparation, 48 of
  play); short episodes give PPO many more episodes, and credit reaches back over 80 steps.
- ``n_rays=16``: half the range-finder input of v0 (30), enough to find walls at 8 m.
- ``box_mass=2``, ``box_friction=10``: a plank one agent tows at near full speed, so a fort
  fits in the 6.4 s of preparation (v0's boxes took three times as long to move).
- ``rigid_locks=True``: locked boxes and frozen seekers are kinematic bodies: nothing moves them.
- ``grab_joint="weld"``: a held plank keeps its angle to its holder's heading (mae's grab), so
  one hider carries it flat to the door and turns it with its own turn. With v0's pivot grab
  a held plank turned freely about the hand, and scripted builders got it flat across the
  door in time only often enough for 0.87 hidden against raiders (held-out seeds); with the
  weld, 0.97 (0.969 +- 0.010 over held-out seeds 3000-3199; docs/benchmarks.md, the emergence section).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from marl import floorplan
from marl.validation import check_number, is_number
from marl.arena import AgentSpec, BoxSpec
from envs.hide_and_seek.layouts import BOX, HIDER_SPAWN, SEEKER_SPAWN
from marl.floorplan import FloorPlan
from marl.window import check_display

from envs.hide_and_seek import layouts

RENDER_MODES = ("rgb_array", "human")


#: Where hiders start: their plan cells (``H``), random cells of their room, random free cells.
HIDER_SPAWNS = ("plan", "room", "anywhere")
#: Where boxes start: their plan cells (``B``), random places in the hiders' room.
BOX_SPAWNS = ("plan", "room")
#: How the lock component works (see the env's module docstring).
LOCK_RULES = ("toggle", "hold_to_unlock")
#: How a grab holds a box: at a point it turns freely about, or at a fixed angle to the holder's heading.
GRAB_JOINTS = ("pivot", "weld")
#: The curriculum knobs, settable between episodes, and the values each may take: three
#: probabilities, the fort bonus (a reward), the door distances (metres), the door shaping
#: (a reward per metre) and the room shaping (a reward for the hiders' share in their room).
KNOB_RANGES = {"box_at_door_probability": (0.0, 1.0), "hider_room_probability": (0.0, 1.0), "fort_bonus": (0.0, 1000.0),
               "box_door_distance": (0.0, 100.0), "box_door_min_distance": (0.0, 100.0), "door_shaping": (0.0, 100.0),
               "hider_behind_box_probability": (0.0, 1.0), "room_shaping": (0.0, 100.0)}
#: The knobs that place things by v1's spawns, so a value above 0 needs ``box_spawn="room"``.
ROOM_SPAWN_KNOBS = ("hider_room_probability", "hider_behind_box_probability")
CURRICULUM_KNOBS = tuple(KNOB_RANGES)
#: The knobs that pay a reward; the others (SPAWN_KNOBS) say where things start.
REWARD_KNOBS = ("fort_bonus", "door_shaping", "room_shaping")
SPAWN_KNOBS = tuple(knob for knob in KNOB_RANGES if knob not in REWARD_KNOBS)


def check_knob(name: str, value, box_spawn: str, label: str | None = None) -> float:
    """A curriculum knob's value as a float, checked (for the config, the env's setters and
    ``reset(options=...)`` alike): within its KNOB_RANGES entry, and those of ROOM_SPAWN_KNOBS
    above 0 only with v1's spawns (``box_spawn="room"``). ``label``: the name the user gave (default ``name``)."""
    label = name if label is None else label
    check_number(label, value, *KNOB_RANGES[name])
    if name in ROOM_SPAWN_KNOBS and value > 0 and box_spawn != "room":
        raise ValueError(f"{label}: needs box_spawn='room' (v1's spawns), got box_spawn={box_spawn!r}")
    return float(value)


@dataclass(frozen=True)
class HideAndSeekConfig:
    """Everything that defines a hide-and-seek instance (``hide_and_seek_v1``'s defaults).

    layout: ``"quadrant"`` (a room with one door in a corner of the arena), ``"rooms"``
        (four rooms and four doors, drawn afresh from the seed at every reset), any
        other built-in floor-plan name, plan text, or a FloorPlan. Plans place hiders
        on ``H`` cells, seekers on ``S`` cells and boxes on ``B`` cells; a role whose
        character the plan lacks starts on random free cells.
    n_hiders, n_seekers: team sizes, each >= 1 (and no more than the plan's cells for that role).
    n_boxes: movable boxes, >= 0.
    max_cycles: env steps per episode; reaching it is a truncation, never a termination.
    prep_fraction: share of the episode, in [0, 1), that is the preparation phase:
        the first ``floor(prep_fraction * max_cycles)`` steps, during which seekers are
        frozen and every reward is 0.
    n_rays: range-finder rays per agent, evenly spread around its heading.
    ray_range: range-finder range in metres.
    vision_half_angle: half-angle of the vision cone in radians, in (0, pi].
    vision_range: how far an agent sees, in metres (``math.inf``: as far as the line of sight goes).
    out_of_area_penalty: reward added to an agent each play-phase step its centre lies outside the plan.
    render_mode: None, ``"rgb_array"`` (``render()`` returns the frame) or ``"human"`` (a
        window shows a frame after every step; needs a display and pygame).
    wall_thickness: walls in metres, in (0, 1]: 1 fills whole wall cells (v0); less draws
        them along the cells' centre lines (:func:`marl.floorplan.thin_wall_rectangles`).
    box_shape: (length, width) of every box in metres, or None for a square of ``box_size``.
    hider_spawn: one of HIDER_SPAWNS; box_spawn: one of BOX_SPAWNS ("room" needs a plan
        whose H cells lie in a room with doors, see :func:`envs.hide_and_seek.layouts.find_room`).
    random_doors: redraw the room's doors at every reset (1 or 2, at random wall cells).
    box_at_door_probability: the curriculum knob: the chance, per door, that a box starts
        lying across it inside the room (unlocked); settable between episodes
        (:attr:`HideAndSeekEnv.box_at_door_probability`, or ``reset(options=...)``).
    hider_room_probability: the second curriculum knob: the chance, per episode, that the
        hiders start in their room whatever ``hider_spawn`` says (needs a room; ``box_spawn``
        "room"); settable between episodes like the first. At 0 (the default) no random draw
        is made, so seeds replay as before the knob existed.
    fort_bonus: the third knob, a shaping reward for curricula: each hider gets it on the
        step preparation ends if the room is a fort then (``infos["fort"]``), counted in
        ``team_return``. 0 (the default) is v1's game: the only rewards are hidden or seen.
    box_door_distance: the fourth knob, in metres: a box the door knob starts at a door lies
        a random distance in [0, this] into the room in front of it (a start near the goal
        that a schedule moves away); 0 (the default): across the door, and no random draw.
        ``box_door_min_distance`` (a knob too, 0 by default): the least of that distance (as long
        as it is below ``box_door_distance``): at 0.11 m or more a plank never starts a lock away
        from a fort (the fort test passes a plank up to 0.10 m off its covering pose).
    hider_behind_box_probability: a knob too (0 by default): the chance, per episode with a
        door-start box, that the first hider starts just behind that box (on the room side,
        0.05 m from its face) facing the door, one push from a fort; where that spot is not
        clear of walls, boxes and agents it keeps its cell. At 0 no random draw is made.
    door_shaping: the fifth knob, a shaping reward per metre for curricula: in every preparation
        step the hiders get this times the change of :func:`envs.hide_and_seek.forts.door_potential`
        (a potential-based shaping: over preparation it sums to this times how much closer
        the planks came to covering the doors); 0 (the default) is v1's game.
    room_shaping: a knob too, potential-based like the door shaping: in every preparation step
        the hiders get this times the change of the share of hiders standing in their room
        (:meth:`envs.hide_and_seek.layouts.Room.contains`), so over preparation it sums to this
        times how much that share grew. The door shaping and the fort bonus pay for a covered
        door whoever is inside; with the hiders starting outside, a policy trained on them
        covered the door with a hider locked out in 5 of 16 covered episodes (hidden 0.01 in
        those, 0.98 with both in). 0 (the default) is v1's game.
    lock_rule: one of LOCK_RULES; unlock_steps: steps the unlock must be held (hold_to_unlock).
    grab_joint: one of GRAB_JOINTS: ``"pivot"`` pins the box to the agent's centre and lets it
        turn freely about that point (a pushed plank swings round); ``"weld"`` also holds the
        box's angle to the agent's heading (mae_envs' grab), so a held plank travels without
        turning and turns when its holder turns. ``grab_torque``: the weld's largest torque.
    rigid_locks: locked boxes and frozen seekers become kinematic bodies (they do not move
        at all); False: they are held by unbreakable joints, which yield a little (the
        first release of v0; kept only to replay its episodes).
    """

    layout: str | list[str] | tuple[str, ...] | FloorPlan = "quadrant"
    n_hiders: int = 2
    n_seekers: int = 2
    n_boxes: int = 2
    max_cycles: int = 80
    prep_fraction: float = 0.4
    n_rays: int = 16
    ray_range: float = 8.0
    vision_half_angle: float = 3.0 / 8.0 * math.pi
    vision_range: float = math.inf
    out_of_area_penalty: float = -10.0
    render_mode: str | None = None

    #: Physics: substep length (s) and substeps per env step (0.2 s of simulated time).
    dt: float = 0.04
    substeps: int = 5
    #: Agents: radius (m), mass (kg), top speed (m/s), the drive's largest force (N),
    #: and how far one turn action rotates the heading (rad per env step).
    agent_radius: float = 0.3
    agent_mass: float = 1.0
    max_speed: float = 2.5
    drive_force: float = 30.0
    turn_step: float = math.pi / 6
    #: Boxes: side (m) of a square box, mass (kg), floor friction force (N) and torque (N m).
    #: v1: one agent (drive_force 30 N) tows a 2 kg plank (10 N friction) at near full
    #: speed; v0's 4 kg boxes with 20 N friction moved slowly.
    box_size: float = 0.9
    box_mass: float = 2.0
    box_friction: float = 10.0
    box_friction_torque: float = 2.5
    #: Grab: the largest gap (m) between an agent's surface and a box it may grab or
    #: lock, the grab joint's largest force (N), how it holds the box (GRAB_JOINTS) and,
    #: for a weld, the largest torque (N m) that keeps the box's angle to the heading.
    grab_reach: float = 0.4
    grab_force: float = 100.0
    grab_joint: str = "weld"
    grab_torque: float = 20.0
    #: The game's rules and shapes (v1; see the class docstring).
    wall_thickness: float = 0.3
    box_shape: tuple[float, float] | None = (1.5, 0.5)
    hider_spawn: str = "anywhere"
    box_spawn: str = "room"
    random_doors: bool = False
    box_at_door_probability: float = 0.0
    hider_room_probability: float = 0.0
    fort_bonus: float = 0.0
    box_door_distance: float = 0.0
    box_door_min_distance: float = 0.0
    door_shaping: float = 0.0
    hider_behind_box_probability: float = 0.0
    room_shaping: float = 0.0
    lock_rule: str = "hold_to_unlock"
    unlock_steps: int = 5
    rigid_locks: bool = True

    #: The env version these defaults define.
    VERSION: ClassVar[int] = 1

    def __post_init__(self) -> None:
        plan = self.plan  # raises for unknown layouts and malformed text
        check_number("n_hiders", self.n_hiders, 1, 10**4, integer=True)
        check_number("n_seekers", self.n_seekers, 1, 10**4, integer=True)
        check_number("n_boxes", self.n_boxes, 0, 10**4, integer=True)
        check_number("max_cycles", self.max_cycles, 1, 10**9, integer=True)
        p = self.prep_fraction
        if not is_number(p) or not math.isfinite(p):
            raise ValueError(f"prep_fraction: must be a number in [0, 1), got {p!r}")
        if not 0.0 <= p < 1.0:
            raise ValueError(f"prep_fraction: must lie in [0, 1) (seekers need some time to play), got {p!r}")
        check_number("n_rays", self.n_rays, 0, 360, integer=True)
        check_number("ray_range", self.ray_range, 0.1, 1000.0)
        check_number("vision_half_angle", self.vision_half_angle, 1e-6, math.pi)
        check_number("vision_range", self.vision_range, 1e-3, math.inf, allow_inf=True)
        check_number("out_of_area_penalty", self.out_of_area_penalty)
        for name in ("dt", "agent_radius", "agent_mass", "max_speed", "drive_force", "box_size", "box_mass"):
            check_number(name, getattr(self, name), 1e-6, 1e6)
        if self.agent_radius >= 0.5:
            raise ValueError(f"agent_radius: must lie in (0, 0.5) so an agent fits a cell, got {self.agent_radius!r}")
        if self.box_size >= 1.0:
            raise ValueError(f"box_size: must lie in (0, 1) so a box fits a cell, got {self.box_size!r}")
        check_number("wall_thickness", self.wall_thickness, 0.05, 1.0)
        if self.box_shape is not None:
            shape = self.box_shape
            if not isinstance(shape, (tuple, list)) or len(shape) != 2 or not all(is_number(v) for v in shape):
                raise ValueError(f"box_shape: must be None or (length, width) in metres, got {shape!r}")
            check_number("box_shape length", shape[0], 0.05, 3.0)
            check_number("box_shape width", shape[1], 0.05, 1.0)
        for name, value, allowed in (
            ("hider_spawn", self.hider_spawn, HIDER_SPAWNS),
            ("box_spawn", self.box_spawn, BOX_SPAWNS),
            ("lock_rule", self.lock_rule, LOCK_RULES),
            ("grab_joint", self.grab_joint, GRAB_JOINTS),
        ):
            if value not in allowed:
                raise ValueError(f"{name}: must be one of {list(allowed)}, got {value!r}")
        if not isinstance(self.random_doors, (bool, np.bool_)):
            raise ValueError(f"random_doors: must be True or False, got {self.random_doors!r}")
        if not isinstance(self.rigid_locks, (bool, np.bool_)):
            raise ValueError(f"rigid_locks: must be True or False, got {self.rigid_locks!r}")
        for knob in CURRICULUM_KNOBS:
            check_knob(knob, getattr(self, knob), self.box_spawn)
        check_number("unlock_steps", self.unlock_steps, 1, 10**6, integer=True)
        check_number("substeps", self.substeps, 1, 1000, integer=True)
        for name in ("turn_step", "box_friction", "box_friction_torque", "grab_reach", "grab_force", "grab_torque"):
            check_number(name, getattr(self, name), 0.0, 1e6)
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode: must be None or one of {list(RENDER_MODES)}, got {self.render_mode!r}"
            )
        if self.render_mode == "human":
            check_display()  # no display (or no pygame): say so now, naming render_mode
        self._check_physics()
        self._check_spawns(plan)
        needs_room = self.box_spawn == "room" or self.hider_spawn == "room" or self.random_doors
        if needs_room and self.room is None and not self._is_rooms_family:
            raise ValueError(
                f"box_spawn, hider_spawn, random_doors: 'room' spawns and random doors need a plan whose H cells lie "
                f"in a room closed by doors; layout {plan.name!r} has none (use box_spawn='plan', hider_spawn='plan' "
                f"or 'anywhere', random_doors=False)"
            )

    def _check_physics(self) -> None:
        """Refuse settings the physics cannot keep inside the walls (Pymunk has no continuous collision detection).

        Pymunk finds a collision only once two shapes overlap, so a body must not travel
        further in one substep than it can sink into a wall and still be pushed back out on
        the side it came from: ``max_speed * dt`` (an agent's top speed; pushed bodies were
        measured at most 1.2 times it) must stay within half the thinnest of the agent
        radius, the wall thickness and half a box's width. The drive's largest force must
        not fling the lightest body past 4 * max_speed within one substep either, and the
        masses of agents and boxes must stay within a factor 1000 of each other, beyond
        which the contact solver's 10 iterations leave bodies sunk in one another.
        """
        thinnest = min(self.agent_radius, self.wall_thickness, 0.5 * min(self.box_dimensions))
        travel = self.max_speed * self.dt
        limit = 0.5 * thinnest
        if travel > limit + 1e-12:
            raise ValueError(
                f"dt, max_speed: a body may travel max_speed * dt = {travel:.3g} m in one substep, more than half "
                f"the thinnest of agent_radius, wall_thickness and half a box's width ({limit:.3g} m), so it could "
                f"pass into or through a wall; lower dt (and raise substeps) or max_speed"
            )
        kick = self.drive_force * self.dt / min(self.agent_mass, self.box_mass)
        if kick > 4.0 * self.max_speed:
            raise ValueError(
                f"drive_force, agent_mass, box_mass: the drive can change the lightest body's speed by "
                f"drive_force * dt / mass = {kick:.3g} m/s in one substep, more than 4 * max_speed = "
                f"{4 * self.max_speed:.3g} m/s; lower drive_force or dt, or make the bodies heavier"
            )
        ratio = max(self.agent_mass, self.box_mass) / min(self.agent_mass, self.box_mass)
        if ratio > 1000.0:
            raise ValueError(
                f"agent_mass, box_mass: must lie within a factor 1000 of each other for the contact solver, "
                f"got {self.agent_mass!r} and {self.box_mass!r}"
            )

    def _check_spawns(self, plan: FloorPlan) -> None:
        free = len(plan.free_cells)
        for field, char, n in (
            ("n_hiders", HIDER_SPAWN, self.n_hiders),
            ("n_seekers", SEEKER_SPAWN, self.n_seekers),
            ("n_boxes", BOX, self.n_boxes),
        ):
            cells = len(plan.cells(char))
            if cells and n > cells:
                low = 0 if field == "n_boxes" else 1
                raise ValueError(
                    f"{field}: layout {plan.name!r} has {cells} {char!r} cells, so {field} must lie in "
                    f"[{low}, {cells}], got {n}"
                )
        total = self.n_hiders + self.n_seekers + self.n_boxes
        if total > free:
            raise ValueError(
                f"n_hiders, n_seekers, n_boxes: layout {plan.name!r} has {free} free cells, so at most {free} "
                f"agents and boxes in all fit, got {self.n_hiders} + {self.n_seekers} + {self.n_boxes} = {total}"
            )

    @cached_property
    def plan(self) -> FloorPlan:
        """The layout's plan (for ``"rooms"``: the one seed 0 draws; every draw has the same size)."""
        return layouts.resolve(self.layout)

    def make_plan(self, rng: np.random.Generator) -> FloorPlan:
        """The plan of one episode: a fresh draw for ``"rooms"``, else :attr:`plan`."""
        if isinstance(self.layout, str) and self.layout.strip() == layouts.ROOMS:
            return layouts.rooms_plan(rng)
        return self.plan

    @property
    def _is_rooms_family(self) -> bool:
        return isinstance(self.layout, str) and self.layout.strip() == layouts.ROOMS

    @cached_property
    def room(self) -> "layouts.Room | None":
        """The hiders' room of :attr:`plan` and its doors (None: the plan has none)."""
        return None if self._is_rooms_family else layouts.find_room(self.plan)

    @property
    def box_dimensions(self) -> tuple[float, float]:
        """(length, width) of every box in metres."""
        return tuple(float(v) for v in self.box_shape) if self.box_shape is not None else (self.box_size, self.box_size)

    @property
    def walls(self) -> np.ndarray:
        """The plan's wall rectangles at ``wall_thickness``."""
        return floorplan.thin_wall_rectangles(self.plan, self.wall_thickness)

    @property
    def n_agents(self) -> int:
        return self.n_hiders + self.n_seekers

    @property
    def prep_steps(self) -> int:
        """Env steps of the preparation phase."""
        return int(math.floor(round(self.prep_fraction * self.max_cycles, 9)))

    @property
    def agent_spec(self) -> AgentSpec:
        return AgentSpec(
            radius=self.agent_radius, mass=self.agent_mass, max_speed=self.max_speed, max_force=self.drive_force
        )

    @property
    def box_spec(self) -> BoxSpec:
        length, width = self.box_dimensions
        return BoxSpec(
            width=length,
            height=width,
            mass=self.box_mass,
            friction_force=self.box_friction,
            friction_torque=self.box_friction_torque,
        )

    @property
    def step_seconds(self) -> float:
        """Simulated time per env step."""
        return self.dt * self.substeps


@dataclass(frozen=True)
class HideAndSeekV0Config(HideAndSeekConfig):
    """``hide_and_seek_v0``: the same fields, v0's defaults (thick walls, 0.9 m square boxes
    on the plan's B cells, hiders on their H cells, 240 steps, 30 rays, the pivot grab, a lock that toggles
    on each press). Locks and frozen seekers are rigid, as in v1: the first release held
    them by joints that yield a little (issue 12: locked boxes moved up to 1.8 cm), a
    defect fixed here; ``rigid_locks=False`` replays that release's episodes to the bit."""

    max_cycles: int = 240
    n_rays: int = 30
    box_mass: float = 4.0
    box_friction: float = 20.0
    box_friction_torque: float = 5.0
    wall_thickness: float = 1.0
    box_shape: tuple[float, float] | None = None
    hider_spawn: str = "plan"
    box_spawn: str = "plan"
    lock_rule: str = "toggle"
    grab_joint: str = "pivot"

    VERSION: ClassVar[int] = 0


@dataclass(frozen=True)
class HideAndSeekV2Config(HideAndSeekConfig):
    """``hide_and_seek_v2``: v1's game tuned for learnability (issue 30): the same rules, a
    preparation long enough that a fort is a sequence a learner can finish.

    - ``max_cycles=96``, ``prep_fraction=0.5``: 48 steps of preparation (v1: 32), the same 48 of
      play. v1's 6.4 s of preparation was the scripted fort builders' own bottleneck: from v1's
      default start they had the fort standing at the end of preparation in 0.58 of episodes
      (60 episodes, seeds 5000-5059), so a learner had to find a long, precise sequence that
      even the script finished only half the time. With 48 steps: **0.945 +- 0.016** (200
      held-out episodes, seeds 3000-3199, against the raiders; hidden 0.999), with 64 steps
      0.97 (60 episodes): 48 is the shortest preparation past 0.9, and the play phase is v1's.
    - Plank handling is v1's weld grab (``grab_joint="weld"``): a held plank keeps its angle to its
      holder's heading, so carrying it is driving and turning it is turning, two actions a
      learner already uses; a lock pressed while holding locks the held plank and lets go of it.
      With v0's pivot grab the plank swung about the hand and the scripted builders' hidden
      fraction against the raiders fell from 0.97 to 0.87 (docs/benchmarks.md).

    Everything else (the quadrant, 2 v 2, two 1.5 m planks in the room, hiders anywhere, the
    hold-to-unlock lock, rigid locks) is v1's, so v1's curriculum knobs set the same starts.
    """

    max_cycles: int = 96
    prep_fraction: float = 0.5

    VERSION: ClassVar[int] = 2
