"""Configuration of ``warehouse_v0``: one frozen dataclass, validated on construction."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from envs.warehouse import layouts
from marl.validation import check_number
from marl.arena import AgentSpec, check_substep_travel
from envs.warehouse.layouts import DROP, PICKUP, ROBOT_SPAWN
from marl.floorplan import FloorPlan
from marl.motion import DEFAULT_SLIP, check_slip
from marl.window import check_display

RENDER_MODES = ("rgb_array", "human")
#: "continuing": parts never run out, the episode only ends by truncation; "batch": ``n_parts`` parts.
TASKS = ("continuing", "batch")


@dataclass(frozen=True)
class WarehouseConfig:
    """Everything that defines a ``warehouse_v0`` instance.

    layout: a built-in layout name (``tiny``, ``garment``, ``large``), plan text, or a FloorPlan.
    n_robots: fleet size, 1 .. number of free cells.
    max_cycles: env steps per episode; reaching it is a truncation, never a termination.
    slip: probability of a grid move veering to EACH side, in [0, 0.5) (discrete actions only).
    continuous: if True, actions are ``Box(-1, 1, (2,))`` desired velocities (fraction of top speed).
    delivery_reward: reward to a robot for each part it delivers to a Makeup (``M``) cell.
    living_penalty: reward added to every robot every step (negative: time costs).
    collision_penalty: reward per collision begun (robot-wall or robot-robot), usually <= 0.
    shaping: opt-in potential-based shaping (Ng, Harada & Russell 1999) for learners: adds
        ``shaping * (shaping_gamma * phi(s') - phi(s))`` with ``phi`` = minus the path left in
        the robot's delivery cycle (:func:`envs.warehouse.stations.delivery_potential`), so a step towards
        the current target earns about ``+shaping`` and the drop falls on the delivery step.
        It leaves the optimal policy unchanged (for a learner discounting by ``shaping_gamma``)
        and is 0 by default: the KPIs never include it.
    shaping_gamma: the discount used in the shaping term, in [0, 1].
    n_rays: range-finder rays per robot, evenly spaced from east, counter-clockwise on the page.
    ray_range: range-finder range in metres.
    n_neighbours: how many nearest robots each observation lists.
    agent_id: if True, observations end with a one-hot of the robot's index (identity for a
        shared policy); off by default, since the robots are identical and interchangeable.
    render_mode: None, ``"rgb_array"`` (``render()`` returns the frame) or ``"human"`` (a
        window shows a frame after every step; needs a display and pygame).
    task: ``"continuing"`` (default: Cutting never runs out, the episode ends only by
        truncation) or ``"batch"``: ``n_parts`` parts wait in Cutting, a pickup takes one
        (none once they are gone) and delivering the last one *terminates* the episode.
    n_parts: parts in the batch, 1 .. 10^6 (the batch task only; None otherwise).
    """

    layout: str | list[str] | tuple[str, ...] | FloorPlan = "garment"
    n_robots: int = 4
    max_cycles: int = 500
    slip: float = DEFAULT_SLIP
    continuous: bool = False
    delivery_reward: float = 1.0
    living_penalty: float = -0.01
    collision_penalty: float = -0.05
    shaping: float = 0.0
    shaping_gamma: float = 0.99
    n_rays: int = 8
    ray_range: float = 5.0
    n_neighbours: int = 3
    agent_id: bool = False
    render_mode: str | None = None
    task: str = "continuing"
    n_parts: int | None = None

    #: Physics: substep length (s), substeps driving towards the target cell, substeps settling.
    #: ``dt`` may be at most 0.04375 s: a robot at top speed must travel no more than half its
    #: radius per substep (:func:`marl.arena.check_substep_travel`), or it can end up in a wall.
    dt: float = 0.03
    move_substeps: int = 10
    settle_substeps: int = 6

    #: How close (m) to the target cell's centre a robot must get for a move to count as made.
    arrival_tolerance: float = 0.2

    def __post_init__(self) -> None:
        plan = self.plan  # raises for unknown layouts and malformed text
        check_slip(self.slip)
        check_number("max_cycles", self.max_cycles, 1, 10**9, integer=True)
        check_number("n_robots", self.n_robots, 1, 10**6, integer=True)
        free = len(plan.free_cells)
        if self.n_robots > free:
            raise ValueError(
                f"n_robots: layout {plan.name!r} has {free} free cells, so n_robots must lie in "
                f"[1, {free}], got {self.n_robots}"
            )
        for name in ("delivery_reward", "living_penalty", "collision_penalty"):
            check_number(name, getattr(self, name))
        check_number("shaping", self.shaping, 0.0, 10.0)
        check_number("shaping_gamma", self.shaping_gamma, 0.0, 1.0)
        check_number("n_rays", self.n_rays, 0, 360, integer=True)
        check_number("ray_range", self.ray_range, 0.1, 1000.0)
        check_number("n_neighbours", self.n_neighbours, 0, 64, integer=True)
        check_number("dt", self.dt, 1e-4, 0.1)
        check_number("move_substeps", self.move_substeps, 1, 1000, integer=True)
        check_number("settle_substeps", self.settle_substeps, 0, 1000, integer=True)
        check_number("arrival_tolerance", self.arrival_tolerance, 0.01, 0.5)
        for name in ("continuous", "agent_id"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: must be True or False, got {getattr(self, name)!r}")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode: must be None or one of {list(RENDER_MODES)}, got {self.render_mode!r}"
            )
        if self.render_mode == "human":
            check_display()  # no display (or no pygame): say so now, naming render_mode
        self._check_task()
        self._check_stations(plan)
        check_substep_travel(self.dt, self.agent_spec, plan, what="a robot")

    def _check_task(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"task: must be one of {list(TASKS)}, got {self.task!r}")
        if self.task == "batch":
            if self.n_parts is None:
                raise ValueError("n_parts: the batch task needs the number of parts, an integer in [1, 1000000]; got None")
            check_number("n_parts", self.n_parts, 1, 10**6, integer=True)
        elif self.n_parts is not None:
            raise ValueError(f"n_parts: only the batch task has a number of parts (task='batch'); got n_parts={self.n_parts!r} with task={self.task!r}")

    @staticmethod
    def _check_stations(plan: FloorPlan) -> None:
        pickups, drops = plan.cells(PICKUP), plan.cells(DROP)
        if not pickups or not drops:
            missing = [n for n, cells in (("'C' (pickup)", pickups), ("'M' (drop)", drops)) if not cells]
            raise ValueError(
                f"layout: a warehouse plan needs at least one 'C' (pickup) and one 'M' (drop) "
                f"cell; {plan.name!r} has no {' and no '.join(missing)} cell"
            )
        # Every free cell must reach a pickup and a drop station, or robots spawned
        # there could never work; a wall-locked station is equally a plan error.
        to_pickup, to_drop = plan.distance_map(pickups), plan.distance_map(drops)
        for r, c in plan.free_cells:
            if to_pickup[r, c] < 0 or to_drop[r, c] < 0:
                which = "pickup ('C')" if to_pickup[r, c] < 0 else "drop ('M')"
                raise ValueError(
                    f"layout: cell (row {r}, column {c}) cannot reach any {which} station; every "
                    f"free cell must be connected to both departments"
                )

    @cached_property
    def plan(self) -> FloorPlan:
        return layouts.resolve(self.layout)

    @property
    def spawn_cells(self) -> list[tuple[int, int]]:
        return self.plan.cells(ROBOT_SPAWN)

    @property
    def agent_spec(self) -> AgentSpec:
        return AgentSpec()

    @property
    def step_seconds(self) -> float:
        """Simulated time per env step."""
        return self.dt * (self.move_substeps + self.settle_substeps)
