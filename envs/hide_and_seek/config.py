"""Configuration of ``hide_and_seek_v0``: one frozen dataclass, validated on construction."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from marl.validation import check_number
from marl.arena import AgentSpec, BoxSpec
from marl.floorplan import BOX, HIDER_SPAWN, SEEKER_SPAWN, FloorPlan

from envs.hide_and_seek import layouts

RENDER_MODES = ("rgb_array",)


@dataclass(frozen=True)
class HideAndSeekConfig:
    """Everything that defines a ``hide_and_seek_v0`` instance.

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
    render_mode: None or ``"rgb_array"``.
    """

    layout: str | list[str] | tuple[str, ...] | FloorPlan = "quadrant"
    n_hiders: int = 2
    n_seekers: int = 2
    n_boxes: int = 2
    max_cycles: int = 240
    prep_fraction: float = 0.4
    n_rays: int = 30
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
    #: Boxes: side (m), mass (kg), floor friction force (N) and torque (N m). One agent
    #: (drive_force 30 N) can push or pull a box (20 N friction) on its own, slowly.
    box_size: float = 0.9
    box_mass: float = 4.0
    box_friction: float = 20.0
    box_friction_torque: float = 5.0
    #: Grab: the largest gap (m) between an agent's surface and a box it may grab or
    #: lock, and the grab joint's largest force (N).
    grab_reach: float = 0.4
    grab_force: float = 100.0

    def __post_init__(self) -> None:
        plan = self.plan  # raises for unknown layouts and malformed text
        check_number("n_hiders", self.n_hiders, 1, 10**4, integer=True)
        check_number("n_seekers", self.n_seekers, 1, 10**4, integer=True)
        check_number("n_boxes", self.n_boxes, 0, 10**4, integer=True)
        check_number("max_cycles", self.max_cycles, 1, 10**9, integer=True)
        p = self.prep_fraction
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not math.isfinite(p):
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
        check_number("substeps", self.substeps, 1, 1000, integer=True)
        for name in ("turn_step", "box_friction", "box_friction_torque", "grab_reach", "grab_force"):
            check_number(name, getattr(self, name), 0.0, 1e6)
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode: must be None or one of {list(RENDER_MODES)}, got {self.render_mode!r}"
            )
        self._check_spawns(plan)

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
        return BoxSpec(
            width=self.box_size,
            height=self.box_size,
            mass=self.box_mass,
            friction_force=self.box_friction,
            friction_torque=self.box_friction_torque,
        )

    @property
    def step_seconds(self) -> float:
        """Simulated time per env step."""
        return self.dt * self.substeps
