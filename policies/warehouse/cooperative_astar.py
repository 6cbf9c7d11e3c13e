"""Windowed cooperative A* on a floor plan: space-time search against a reservation table.

The search behind :class:`policies.warehouse.fleet_planner.FleetPlanner` (after D. Silver,
"Cooperative Pathfinding", AIIDE 2005: WHCA*). Robots plan one after another, in
priority order; each plans a path of at most ``window`` steps through space *and
time* that avoids what the robots before it have reserved, then reserves it:

- a **vertex** conflict: two robots in one cell at one time step;
- a **swap** (edge) conflict: two robots trading cells through each other in one step;
- **following** (entering, at step t, the cell another robot held at t - 1): a robot
  never lingers in a cell that a robot planned before it enters the step after (that
  one would have to follow it, unawares: a lower-priority robot would put off making
  way for ever); following a robot planned before it is forbidden with
  ``allow_following=False``, otherwise allowed at a cost, since the leader may slip or
  be blocked and the follower then runs into it.

Time 0 holds every robot's current cell. At step 1 a robot may never enter the
current cell of a robot that has not planned yet (it may stay), so *staying is
always conflict-free for the first step*: a robot whose search fails can stay
without running into any plan made before it.

Prices and heuristic: the heuristic is J*, the exact expected cost for a lone robot
to enter a goal cell under the shared motion model (:mod:`marl.motion`: the intended
move with probability ``1 - 2*slip``, each perpendicular side with ``slip``), where a
step costs 1 and a collision with a wall ``wall_weight`` more: a small stochastic
shortest-path problem, solved by value iteration (Silver's "true distance", made
exact for slips). A planned move u -> v is priced ``Q*(u, a) - J*(v)``: what trying
it costs in expectation beyond the cell the plan assumes, so a path's price counts
the slips it risks and J* is consistent for these prices; an unhindered robot's first
move is then exactly the single-robot optimum's. Reserved robots add to a move's
price: ``robot_weight * slip`` per side cell a reserved robot holds at that step or
the step before, and ``follow_cost`` per following step. With ``slip = 0`` every
move costs 1 and J* is the grid distance.

A search ends at the first step that *enters* a goal cell (the env picks up or
delivers on entering a station, never by standing on one), or at depth
``window``, where the rest is priced by J*.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from marl import motion
from marl.floorplan import FloorPlan

#: What a step of staying costs an idle robot: below a move, so it parks once it has drifted
#: to the bottom of its heuristic, but above 0, so it does drift there.
IDLE_STAY_COST = 0.5

#: Reservation keys are ``t * n_cells + cell`` (ints: the cheapest dict key in CPython).
Reservations = dict[int, int]


@dataclass(frozen=True)
class SearchResult:
    """A planned path: ``cells[t]`` is the cell index at step ``start_t + t``; ``goal_step`` is the
    step at which it entered a goal cell (None if the window ended first); ``expanded``: nodes popped."""

    cells: list[int]
    goal_step: int | None
    expanded: int


class SpaceTimeGrid:
    """The floor plan as a graph of cell indices (``row * width + col``) with slip-priced moves.

    slip: the env's slip probability; wall_weight / robot_weight: the price of a collision with
    a wall / a slip into a reserved robot, in steps; follow_cost: the extra price of following.
    """

    def __init__(self, plan: FloorPlan, slip: float, wall_weight: float, robot_weight: float, follow_cost: float):
        self.plan = plan
        self.width = plan.width
        self.n_cells = plan.height * plan.width
        self.slip = float(slip)
        self.wall_weight = float(wall_weight)
        self.robot_price = float(robot_weight) * self.slip
        self.follow_cost = float(follow_cost)
        self.free = ~plan.walls.ravel()
        # moves[u] = [(action, v, free side cells)], stay first; moves into walls are left out.
        self.moves: list[list[tuple[int, int, tuple[int, ...]]]] = [[] for _ in range(self.n_cells)]
        self.action_between: dict[tuple[int, int], int] = {}
        for u in np.flatnonzero(self.free).tolist():
            cell = divmod(u, self.width)
            for action in motion.Action:
                target = motion.successor(plan, cell, action)
                if action != motion.Action.STAY and target == cell:
                    continue
                sides = [] if action == motion.Action.STAY else [motion.neighbour(cell, side) for side in motion.SIDES[action]]
                free_sides = tuple(self.index(side) for side in sides if plan.is_free(side))
                v = self.index(target)
                self.moves[u].append((int(action), v, free_sides))
                self.action_between[(u, v)] = int(action)

    def index(self, cell) -> int:
        return int(cell[0]) * self.width + int(cell[1])

    def cell(self, index: int) -> tuple[int, int]:
        return divmod(int(index), self.width)

    def expected_cost_to_enter(self, goal: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """J*(u): the exact expected cost for a lone robot on ``u`` to *enter* a cell of ``goal``.

        The single-robot stochastic shortest path of the shared motion model
        (:func:`marl.motion.direction_distribution` / :func:`marl.motion.successor`): every step
        costs 1, a move blocked by a wall costs ``wall_weight`` more, and a move that enters a
        goal cell ends the task. Solved by value iteration from the deterministic distances (a
        lower bound, so the iterates rise monotonically to J*); ``inf`` where no goal is reachable.
        """
        n, plan = self.n_cells, self.plan
        free = np.flatnonzero(self.free)
        outcomes = []  # (u, action slot, next, p, blocked, ends)
        for u in free.tolist():
            cell = self.cell(u)
            for slot, action in enumerate(list(motion.Action)[1:]):
                for direction, p in motion.direction_distribution(action, self.slip):
                    nxt = motion.successor(plan, cell, direction)
                    v = self.index(nxt)
                    outcomes.append((u, slot, v, p, nxt == cell, v != u and bool(goal[v])))
        u_idx, slot, nxt, p, blocked, ends = (np.array(column) for column in zip(*outcomes))
        cost = p * (1.0 + self.wall_weight * blocked)
        J = self._deterministic_distance(goal)
        reachable = np.isfinite(J)
        J = np.where(reachable, J, 0.0)
        for _ in range(100_000):
            cont = np.where(ends, 0.0, J[nxt])
            Q = np.full((n, 4), np.inf)
            Q[free] = 0.0
            np.add.at(Q, (u_idx, slot), cost + p * cont)
            new = np.where(reachable, Q.min(axis=1), 0.0)
            if np.max(np.abs(new - J)) < tol:
                J = new
                break
            J = new
        return np.where(reachable, J, np.inf)

    def _deterministic_distance(self, goal: np.ndarray) -> np.ndarray:
        """Fewest moves to enter a goal cell (backward BFS; ``inf`` where none is reachable)."""
        dist = np.full(self.n_cells, np.inf)
        predecessors: list[list[int]] = [[] for _ in range(self.n_cells)]
        frontier = []
        for u, moves in enumerate(self.moves):
            for _, v, _ in moves:
                if v != u:
                    predecessors[v].append(u)
                    if goal[v] and dist[u] > 1:
                        dist[u] = 1.0
        frontier = [u for u in range(self.n_cells) if dist[u] == 1.0]
        while frontier:
            nxt = []
            for v in frontier:
                if goal[v]:
                    continue  # entering a goal cell already ended the path
                for u in predecessors[v]:
                    if dist[u] > dist[v] + 1:
                        dist[u] = dist[v] + 1
                        nxt.append(u)
            frontier = nxt
        return dist

    def step_costs(self, goal: np.ndarray, J: np.ndarray) -> list[list[float]]:
        """Per cell, aligned with :attr:`moves`: the price of planning that move, ``Q*(u, a) - J*(v)``.

        Q*(u, a) is the exact expected cost of trying move ``a`` then acting optimally, J*(v) that
        of the cell the plan assumes (0 if the move enters the goal), so a path's price adds up the
        slips it risks: with J* as the heuristic (consistent for these prices) an unhindered robot's
        first move is the exact single-robot optimum's. "Stay" costs 1 (a step goes by).
        """
        plan, out = self.plan, [[] for _ in range(self.n_cells)]
        for u in np.flatnonzero(self.free).tolist():
            cell = self.cell(u)
            for action, v, _ in self.moves[u]:
                if v == u:
                    out[u].append(1.0)
                    continue
                q = 0.0
                for direction, p in motion.direction_distribution(action, self.slip):
                    w = self.index(motion.successor(plan, cell, direction))
                    q += p * (1.0 + self.wall_weight * (w == u) + (0.0 if (w != u and goal[w]) else J[w]))
                planned = 0.0 if goal[v] else J[v]
                out[u].append(max(q - planned, 0.0))
        return out

    def search(
        self,
        robot: int,
        start: int,
        start_t: int,
        window: int,
        goal: np.ndarray | None,
        heuristic: list[float] | None,
        costs: list[list[float]] | None,
        table: Reservations,
        unplanned_now: dict[int, int],
        allow_following: bool,
        max_expansions: int,
    ) -> SearchResult | None:
        """The cheapest conflict-free path of ``robot`` from ``start`` at step ``start_t`` up to step ``window``.

        goal / heuristic / costs: bool goal cells, J* per cell and the moves' prices
        (:meth:`step_costs`). ``goal=None`` plans an *idle* robot: no cell ends its path,
        staying costs :data:`IDLE_STAY_COST` and moving its price (1 without ``costs``), so
        it drifts down the heuristic (if given) and parks at its bottom, moving after that
        only to keep out of the way.
        table: the reservations so far (time 0 holds every robot's current cell).
        unplanned_now: current cell -> robot, for the robots that have not planned yet: none of
        them may be entered at step 1. Returns None when no path exists (or the search popped
        ``max_expansions`` nodes without finishing).
        """
        n = self.n_cells
        idle = goal is None
        moves, robot_price, follow_cost = self.moves, self.robot_price, self.follow_cost
        # Nodes: parallel lists; a heap entry is (f, -g, serial, node, terminal).
        node_cell, node_t, node_g, node_parent = [start], [start_t], [0.0], [-1]
        h0 = 0.0 if heuristic is None else heuristic[start]
        heap = [(h0, 0.0, 0, 0, False)]
        best_g: dict[int, float] = {start_t * n + start: 0.0}
        serial, expanded = 1, 0
        while heap:
            f, neg_g, _, node, terminal = heapq.heappop(heap)
            if terminal:
                path = []
                while node >= 0:
                    path.append(node_cell[node])
                    node = node_parent[node]
                path.reverse()
                goal_step = None
                if not idle and len(path) > 1 and path[-1] != path[-2] and goal[path[-1]]:
                    goal_step = start_t + len(path) - 1
                return SearchResult(path, goal_step, expanded)
            u, t, g = node_cell[node], node_t[node], -neg_g
            if best_g.get(t * n + u, np.inf) < g:
                continue
            expanded += 1
            if expanded > max_expansions:
                return None
            tn = t + 1
            base_now, base_next = t * n, tn * n
            prices = costs[u] if costs is not None else None
            for k, (action, v, sides) in enumerate(moves[u]):
                occupant = table.get(base_next + v)
                if occupant is not None and occupant != robot:
                    continue  # vertex conflict
                if tn == 1 and v != u and unplanned_now.get(v, robot) != robot:
                    continue  # the robot there has not planned: it may stay
                after = table.get(base_next + n + v)
                if after is not None and after != robot:
                    continue  # a robot planned before enters v next: it must not have to follow this one
                step = prices[k] if prices is not None else 1.0
                if idle and v == u:
                    step = IDLE_STAY_COST
                if v != u:
                    before = table.get(base_now + v)
                    if before is not None and before != robot:
                        if not allow_following or table.get(base_next + u) == before:
                            continue  # following forbidden, or a swap
                        step += follow_cost
                    if robot_price:
                        for s in sides:
                            a, b = table.get(base_next + s), table.get(base_now + s)
                            if (a is not None and a != robot) or (b is not None and b != robot):
                                step += robot_price
                g_child = g + step
                key = base_next + v
                if best_g.get(key, np.inf) <= g_child:
                    continue
                best_g[key] = g_child
                node_cell.append(v)
                node_t.append(tn)
                node_g.append(g_child)
                node_parent.append(node)
                child = len(node_cell) - 1
                entered_goal = not idle and v != u and goal[v]
                if entered_goal or tn >= window:
                    final = g_child if (entered_goal or heuristic is None) else g_child + heuristic[v]
                    heapq.heappush(heap, (final, -g_child, serial, child, True))
                else:
                    heapq.heappush(heap, (g_child + (0.0 if heuristic is None else heuristic[v]), -g_child, serial, child, False))
                serial += 1
        return None


def reserve(table: Reservations, robot: int, cells: list[int], start_t: int, n_cells: int, until: int | None = None) -> None:
    """Reserve ``cells[t]`` at step ``start_t + t`` for ``robot``; then its last cell through step
    ``until``. Cells already reserved by another robot are left to it (``setdefault``)."""
    for k, cell in enumerate(cells):
        table.setdefault((start_t + k) * n_cells + cell, robot)
    if until is not None and cells:
        last = cells[-1]
        for t in range(start_t + len(cells), until + 1):
            table.setdefault(t * n_cells + last, robot)
