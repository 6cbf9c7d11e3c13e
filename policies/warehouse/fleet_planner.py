"""The classical fleet planner: prioritized planning with a space-time reservation table.

:class:`FleetPlanner` is what real warehouse fleets run, in its textbook form
(windowed hierarchical cooperative A*, D. Silver, "Cooperative Pathfinding",
AIIDE 2005; the search lives in :mod:`policies.warehouse.cooperative_astar`). Every env step:

1. **Goals.** An empty robot heads for Cutting (``C``), a loaded one for Makeup
   (``M``): any station cell of that kind, entered (the env picks up and
   delivers on *entering* a station). In the batch task an empty robot with no
   part left to fetch is *idle*: it plans last, drifts towards
   Cutting and parks there, away from the robots still delivering to Makeup (idle
   robots parked in the Makeup column once blocked the last deliveries).
2. **Priorities.** Robots plan one after another: first those *boosted* by a
   failed search (the latest failure first), then by the age of their current
   task (the longest-running first), ties to the lower index; idle robots last.
   A task's age only resets when the robot picks up or delivers, so two robots
   do not trade places back and forth.
3. **Search.** Each robot finds the cheapest path of at most ``window`` steps in
   space and time that never shares a cell with a robot planned before it at
   any step, never swaps with one, and (unless ``allow_following``) never
   enters a cell another robot held the step before. When it enters its goal
   within the window, the rest of the window is planned towards the next goal
   (Cutting -> Makeup -> Cutting), so robots after it see where it goes next.
   Heuristic: the exact single-robot expected cost-to-go on the floor-plan grid
   (the stochastic shortest path of the env's own motion model, with slips),
   and each planned move priced by the slips it risks, so an unhindered robot
   acts exactly as the single-robot optimum (with ``slip = 0``: the shortest path).
4. **Act, then replan.** Only the first step of each plan is executed; the
   plans are made anew every step, since slips make them stale.

Slips: the env moves a robot perpendicular to the intended move with
probability ``slip`` each side. The planner prices that: a collision with a
wall or rack costs ``wall_weight`` steps on top of the step it loses, a move
beside a reserved robot ``robot_weight * slip`` extra steps per such side; so
with slip the fleet keeps to the aisles' middles and away from each other where
it pays.

Deadlocks: at step 1 no robot may enter the current cell of a robot that has
not planned yet, so *staying is always safe for the first step*: a robot whose
search fails (no conflict-free path in the window, or more than
``max_expansions`` nodes) stays, and is *boosted* above every robot for the
next steps, until its current task is done. In a head-on meeting in a corridor
the robot that could not get past plans first next step, and the other,
planning around its reservations, backs off into a side pocket. What remains
possible: a livelock in a plan where two boosted robots each block the other's
only way out, e.g. two robots meeting head-on in a dead-end corridor with no
pocket within the window (no planner can solve that one either).

State access: like :class:`policies.warehouse.planner.ValueIterationPolicy` it reads the
env's public state (``env.robot_cells``, ``env.loaded``, ``env.plan``,
``env.config.slip`` and, for the batch task, ``env.parts_waiting``) after each
``reset`` / ``step``; ``act`` must be called with observations of that env.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from marl.files import write_atomic
from envs.warehouse.layouts import DROP, PICKUP
from marl.validation import check_number
from policies.base import Policy, check_policy_file
from policies.warehouse.cooperative_astar import SpaceTimeGrid, reserve

FORMAT = "marl-arena fleet planner v1"

#: Goal kinds: fetch a part (head for Cutting), deliver it (head for Makeup), nothing left to do.
FETCH, DELIVER, IDLE = 0, 1, 2


class FleetPlanner(Policy):
    """Prioritized windowed cooperative A* for a ``warehouse_v0`` fleet (discrete actions).

    window: steps each robot plans ahead (Silver's W), >= 1.
    allow_following: let a robot enter the cell another robot leaves in the same step
        (faster queues, but a leader that slips or is blocked is run into).
    follow_cost: extra price of a following step, in steps (when following is allowed).
    wall_weight: price of a collision with a wall or rack, in steps (beyond the step lost).
    robot_weight: price of a slip into a reserved robot, in steps (multiplied by the env's ``slip``).
    max_expansions: nodes one search may pop before it counts as failed (bounds the time).
    """

    algo = "fleet_planner"

    @staticmethod
    def applies_to(env) -> bool:
        """True for a ``warehouse_v0`` env with grid (discrete) actions (a baseline of its evaluations)."""
        return env.metadata.get("name", "").startswith("warehouse") and not env.config.continuous

    def __init__(
        self,
        env,
        window: int = 10,
        allow_following: bool = True,
        follow_cost: float = 0.5,
        wall_weight: float = 4.0,
        robot_weight: float = 3.0,
        max_expansions: int = 400,
    ):
        if getattr(env.config, "continuous", False):
            raise ValueError("env: the fleet planner plans grid moves; it needs a warehouse with continuous=False")
        check_number("window", window, 1, 1000, integer=True)
        check_number("follow_cost", follow_cost, 0.0, 1000.0)
        check_number("wall_weight", wall_weight, 0.0, 1000.0)
        check_number("robot_weight", robot_weight, 0.0, 1000.0)
        check_number("max_expansions", max_expansions, 1, 10**7, integer=True)
        if not isinstance(allow_following, bool):
            raise ValueError(f"allow_following: must be True or False, got {allow_following!r}")
        self.env = env
        self.params = {
            "window": int(window),
            "allow_following": allow_following,
            "follow_cost": float(follow_cost),
            "wall_weight": float(wall_weight),
            "robot_weight": float(robot_weight),
            "max_expansions": int(max_expansions),
        }
        plan = env.plan
        self.grid = SpaceTimeGrid(plan, env.config.slip, wall_weight, robot_weight, follow_cost if allow_following else 0.0)
        n = self.grid.n_cells
        self._goal = [np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)]
        for kind, char in ((FETCH, PICKUP), (DELIVER, DROP)):
            for cell in plan.cells(char):
                self._goal[kind][self.grid.index(cell)] = True
        J = [self.grid.expected_cost_to_enter(goal) for goal in self._goal]
        self._heuristic = [j.tolist() for j in J]
        self._costs = [self.grid.step_costs(goal, j) for goal, j in zip(self._goal, J)]
        self._agent_index = {agent: i for i, agent in enumerate(env.possible_agents)}
        self.paths: list[list[tuple[int, int]]] = []
        self.planning_seconds = 0.0
        self.planning_calls = 0
        #: Searches that found no conflict-free path (the robot stayed and was boosted), over all episodes.
        self.failures = 0
        self._reset_bookkeeping(len(env.possible_agents))

    def _reset_bookkeeping(self, n: int) -> None:
        self._kinds: list[int] | None = None
        self._task_start = [0] * n
        self._boost = [0] * n
        self._clock = 0

    # --- acting ---------------------------------------------------------------------------

    def _current_kinds(self) -> list[int]:
        env = self.env
        waiting = getattr(env, "parts_waiting", None)
        return [DELIVER if loaded else (IDLE if waiting == 0 else FETCH) for loaded in env.loaded]

    def _update_tasks(self, kinds: list[int]) -> None:
        """A robot whose goal kind changed has finished a task: its age and boost start again.

        Everything starts afresh at an episode's first step, so an episode plays the same
        whatever the planner did before."""
        if self._kinds is None or len(self._kinds) != len(kinds) or self.env.kpis()["steps"] == 0:
            self._reset_bookkeeping(len(kinds))
        else:
            for i, (old, new) in enumerate(zip(self._kinds, kinds)):
                if old != new:
                    self._task_start[i] = self._clock
                    self._boost[i] = 0
        self._kinds = kinds

    def priority_order(self, kinds: list[int]) -> list[int]:
        """Robot indices in planning order (see the module docstring)."""
        return sorted(
            range(len(kinds)),
            key=lambda i: (kinds[i] == IDLE, -self._boost[i], self._task_start[i], i),
        )

    def plan_all(self) -> list[list[int]]:
        """Plan every robot's path from the env's current state; returns cell-index paths by robot."""
        grid, window, params = self.grid, self.params["window"], self.params
        n_cells = grid.n_cells
        cells = [grid.index(c) for c in self.env.robot_cells]
        kinds = self._current_kinds()
        self._update_tasks(kinds)
        table: dict[int, int] = {}
        for i, cell in enumerate(cells):
            table.setdefault(cell, i)  # step 0: where everybody is now
        unplanned = {cell: i for i, cell in enumerate(cells)}
        paths: list[list[int]] = [[c] for c in cells]
        for i in self.priority_order(kinds):
            start = cells[i]
            if unplanned.get(start) == i:
                del unplanned[start]
            path = self._plan_one(i, start, kinds[i], table, unplanned, window, params)
            if path is None:
                self.failures += 1
                self._boost[i] = max(self._boost) + 1
                path = [start, start]
                reserve(table, i, path, 0, n_cells, until=window)
            paths[i] = path
        self._clock += 1
        return paths

    def _plan_one(self, robot, start, kind, table, unplanned, window, params) -> list[int] | None:
        grid, n_cells = self.grid, self.grid.n_cells
        goal, heuristic, costs = self._targets(kind)
        result = grid.search(robot, start, 0, window, goal, heuristic, costs, table, unplanned,
                             params["allow_following"], params["max_expansions"])  # fmt: skip
        if result is None:
            return None
        path = result.cells
        if result.goal_step is not None and result.goal_step < window:
            # Entered the goal inside the window: plan on towards the next one, for the others to see.
            nxt = FETCH if kind == DELIVER else DELIVER
            if nxt == FETCH and getattr(self.env, "parts_waiting", None) == 0:
                nxt = IDLE
            reserve(table, robot, path, 0, n_cells)
            more = grid.search(robot, path[-1], result.goal_step, window, *self._targets(nxt), table, {},
                               params["allow_following"], params["max_expansions"])  # fmt: skip
            if more is not None:
                path = path + more.cells[1:]
        reserve(table, robot, path, 0, n_cells, until=window)
        return path

    def _targets(self, kind: int):
        """Goal cells, heuristic and move prices of a goal kind (an idle robot: no goal cells)."""
        if kind == IDLE:  # no goal: drift towards Cutting (no part waits there), out of the deliverers' way
            return None, self._heuristic[FETCH], self._costs[FETCH]
        return self._goal[kind], self._heuristic[kind], self._costs[kind]

    def act(self, observations, deterministic: bool = True) -> dict[str, int]:
        started = time.perf_counter()
        for agent in observations:
            if agent not in self._agent_index:
                raise ValueError(f"observations: unknown agent {agent!r}; agents are {list(self._agent_index)}")
        paths = self.plan_all()
        self.paths = [[self.grid.cell(c) for c in path] for path in paths]
        between = self.grid.action_between
        actions = {agent: between[(paths[self._agent_index[agent]][0], paths[self._agent_index[agent]][1])]
                   for agent in observations}  # fmt: skip
        self.planning_seconds += time.perf_counter() - started
        self.planning_calls += 1
        return actions

    # --- save / load ------------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        """Write the planner's parameters (JSON); the tables are rebuilt from the env on load."""
        data = {"format": FORMAT, "algo": self.algo, **self.params}
        return write_atomic(path, lambda tmp: Path(tmp).write_text(json.dumps(data)))

    @classmethod
    def load(cls, path: str | os.PathLike, env=None, **kwargs) -> "FleetPlanner":
        if env is None:
            raise ValueError("env: FleetPlanner.load needs the warehouse env it will act in")
        path = check_policy_file(path, "policy")
        try:
            data = json.loads(path.read_text())
            if data.get("format") != FORMAT:
                raise KeyError("format")
            params = {key: data[key] for key in ("window", "allow_following", "follow_cost", "wall_weight",
                                                 "robot_weight", "max_expansions")}  # fmt: skip
        except (ValueError, KeyError, TypeError) as error:
            raise ValueError(f"policy: {str(path)!r} is not a saved FleetPlanner ({error})") from None
        return cls(env, **params)
