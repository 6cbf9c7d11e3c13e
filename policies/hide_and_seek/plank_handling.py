"""How a scripted hider moves a plank across a door with the pivot grab: geometry on the env's public state.

With ``grab_joint="pivot"`` (v0's grab, and v1's before the weld; the weld's moves are
:mod:`policies.hide_and_seek.plank_carrying`) the grab is a pivot joint at the agent's centre
(``envs.hide_and_seek.tools``), so how a held plank moves depends on where the agent took
hold of it. Holding it by the middle of a long face, as
:class:`policies.hide_and_seek.scripted.FortBuildingHiders` does, three moves work on
``hide_and_seek_v1`` with the pivot (measured; the reasons):

- **push broadside**: driving towards the plank's centre pushes it flat ahead. Its floor
  friction acts at its centre, in line with the push, and its turning friction (2.5 N m)
  holds it against the small torque of a push up to about 25 degrees off that line;
- **turn**: walking round the plank's centre (along the tangent at the agent, one of the
  eight drive directions) turns it about that centre, 30 to 40 degrees a step;
- **press and slide along a wall**: pushed against a wall the plank lies flat on it
  (overlap under the 0.01 m a lock allows once the push stops), and driven along the wall
  its friction turns the leading end into the wall, which holds it flat, until that end
  reaches the door's gap (there it can swing into the doorway; the builder then turns and
  presses it again).

One step of drive moves an agent about 0.5 m at top speed, and what it had of its
velocity carries into the next step, so the builder scores its nine drive commands by
where each would take it (:func:`predicted`, fitted on v1) and reads the velocities from
``state()``. Navigation (:class:`Navigator`) walks straight lines between the plan's cells
where the walls leave room for the agent (a 4-connected cell path costs up to 40% more steps).
"""

from __future__ import annotations

import math

import numpy as np

from marl.floorplan import cell_centre, cell_of
from marl.geometry import point_rectangle_distances

from envs.hide_and_seek.observations import STATE_AGENT_COLUMNS, state_layout

#: How far (m) past the wall face the push aims, so the agent keeps pressing until the wall stops the plank.
PRESS = 0.05
#: Gap (m) between the agent's surface and the face it grabs (the grab reaches 0.4 m).
GRIP_GAP = 0.06
#: One step's displacement of a free agent, fitted on v1 (rms error 0.09 m): this share of the
#: commanded step (top speed x step time) plus this many seconds of the velocity it had.
COMMAND_SHARE, CARRY_SECONDS = 0.56, 0.088
#: The nine drive commands (x, y components, each 0 / 1 / 2), braking first.
MOVES = tuple((dx, dy) for dx in (1, 0, 2) for dy in (1, 0, 2))


def wrap(angle: float) -> float:
    """``angle`` in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def rotation(angle: float) -> np.ndarray:
    """The 2 x 2 rotation by a Pymunk body angle (x east, y south on the page)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def to_local(point, centre, angle: float) -> np.ndarray:
    """``point`` in the frame of a box at ``centre`` turned by ``angle`` (local x: its long side)."""
    return rotation(angle).T @ (np.asarray(point, dtype=np.float64) - centre)


def face_point(centre, angle: float, half_extents, side: int, distance: float) -> np.ndarray:
    """The point ``distance`` out from the middle of the long face on ``side`` (+1 / -1 along local y)."""
    return np.asarray(centre) + rotation(angle) @ np.array([0.0, side * (half_extents[1] + distance)])


def goal_angle(grip_local: np.ndarray, normal: np.ndarray) -> float:
    """The plank angle that turns the long face the agent grips (the side of ``grip_local``'s
    local y) towards ``normal``: the plank then lies along the wall, the agent on the room side."""
    side = 1.0 if grip_local[1] >= 0 else -1.0
    return wrap(math.atan2(normal[1], normal[0]) - side * 0.5 * math.pi)


def door_poses(door, wall_thickness: float, dims, press: float = PRESS) -> dict:
    """Goal poses of a plank for ``door``: ``cover`` (across the opening, pressed into the wall
    face by ``press``), ``stages`` (the same, slid one plank length plus a little along the
    wall to either side: parked there the plank leaves the door open), the room-side
    ``normal`` and the unit vector ``along`` the opening."""
    a, b, normal = door.opening(wall_thickness)
    length, width = dims
    along = (b - a) / np.linalg.norm(b - a)
    mid = 0.5 * (a + b)
    cover = mid + normal * (0.5 * width - press)
    shift = along * (length + 0.05)
    return {"cover": cover, "stages": (cover - shift, cover + shift), "normal": normal, "along": along, "mid": mid}


def clearance(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """(P,) distance from each point to the nearest wall rectangle (``x0, y0, x1, y1`` rows)."""
    walls = np.asarray(walls, dtype=np.float64)
    centres = 0.5 * (walls[:, :2] + walls[:, 2:])
    half = 0.5 * (walls[:, 2:] - walls[:, :2])
    return point_rectangle_distances(np.atleast_2d(points), centres, np.zeros(len(walls)), half).min(axis=1)


def segment_clear(a, b, walls: np.ndarray, margin: float) -> bool:
    """True when a disc of radius ``margin`` slides from ``a`` to ``b`` without touching a wall."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    steps = max(2, int(math.ceil(float(np.hypot(*(b - a))) / 0.1)) + 1)
    points = a + np.linspace(0.0, 1.0, steps)[:, None] * (b - a)
    return bool((clearance(points, walls) >= margin).all())


def free_cell_near(plan, point, walls: np.ndarray):
    """The plan's free cell holding ``point`` (x, y), or, where that cell is a wall cell (with thin
    walls most of one is floor: an agent can stand in it), the free neighbour (of eight) whose
    centre ``point`` reaches in a straight line without crossing one of ``walls`` (``x0, y0, x1,
    y1`` rows), the nearest such; the nearest free neighbour when none is in line; None when no
    neighbour is free. (The straight line keeps an agent against a thin wall on its own side.)"""
    cell = cell_of(*point)
    if plan.is_free(cell):
        return cell
    options = [(cell[0] + dr, cell[1] + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    options = sorted((c for c in options if plan.is_free(c)), key=lambda c: float(np.hypot(*(np.array(cell_centre(c)) - point))))
    in_line = [c for c in options if segment_clear(point, cell_centre(c), walls, 1e-9)]
    return (in_line or options or [None])[0]


class Navigator:
    """Any-angle paths over a floor plan with thin walls: the 4-connected cell path, pulled straight.

    :meth:`waypoint` gives the farthest point along the cell path (or the goal) that the
    agent reaches in a straight line with ``margin`` metres clear of every wall.
    """

    def __init__(self, plan, walls: np.ndarray, margin: float):
        self.plan, self.walls, self.margin = plan, np.asarray(walls, dtype=np.float64), float(margin)
        self._maps: dict = {}

    def _free_cell(self, point):
        return free_cell_near(self.plan, point, self.walls)

    def _cell_path(self, here, there) -> list:
        if there not in self._maps:
            self._maps[there] = self.plan.distance_map([there])
        dist = self._maps[there]
        path = [here]
        while path[-1] != there and len(path) < dist.size:
            r, c = path[-1]
            options = [(r + dr, c + dc) for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))]
            options = [n for n in options if self.plan.is_free(n) and 0 <= dist[n] < dist[path[-1]]]
            if not options:
                break
            path.append(options[0])
        return path

    def waypoint(self, position, goal) -> np.ndarray:
        """Where to head now on the way from ``position`` to ``goal`` (both (x, y)): the goal if
        the way there is clear, else the farthest cell centre of the cell path that is."""
        position, goal = np.asarray(position, dtype=np.float64), np.asarray(goal, dtype=np.float64)
        if segment_clear(position, goal, self.walls, self.margin):
            return goal
        here, there = self._free_cell(position), self._free_cell(goal)
        if here is None or there is None:
            return goal
        path = self._cell_path(here, there)
        if len(path) < 2:
            return goal
        for cell in reversed(path[1:]):
            point = np.array(cell_centre(cell))
            if segment_clear(position, point, self.walls, self.margin):
                return point
        return np.array(cell_centre(path[1]))

    def length(self, position, goal) -> float:
        """Length (m) of the straightened path from ``position`` to ``goal`` (for choosing jobs)."""
        total, here = 0.0, np.asarray(position, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        for _ in range(64):
            nxt = self.waypoint(here, goal)
            total += float(np.hypot(*(nxt - here)))
            if np.allclose(nxt, goal):
                return total
            here = nxt
        return total + float(np.hypot(*(goal - here)))



def agent_velocities(env) -> np.ndarray:
    """(N, 2) agent velocities in m/s, read from the env's public ``state()``."""
    n, boxes = len(env.possible_agents), len(env.box_positions)
    start = {name: first for name, first, _ in state_layout(n, boxes).fields}["agents"]
    width = len(STATE_AGENT_COLUMNS)
    rows = np.asarray(env.state(), dtype=np.float64)[start : start + n * width].reshape(n, width)
    vx = STATE_AGENT_COLUMNS.index("vx")
    return rows[:, vx : vx + 2] * env.config.max_speed


def predicted(position, velocity, move, max_speed: float, step_seconds: float) -> np.ndarray:
    """Where a free agent at ``position`` moving at ``velocity`` is after one step of drive ``move``."""
    direction = np.array(move, dtype=np.float64) - 1.0
    norm = float(np.hypot(*direction))
    if norm > 1.0:
        direction /= norm
    return np.asarray(position) + COMMAND_SHARE * direction * max_speed * step_seconds + CARRY_SECONDS * np.asarray(velocity)


def closest_move(direction) -> tuple[int, int]:
    """The drive command (x, y components) of the 8 whose direction is closest to ``direction``."""
    direction = np.asarray(direction, dtype=np.float64)

    def cosine(move) -> float:
        d = np.array(move, dtype=np.float64) - 1.0
        return float(d @ direction) / max(float(np.hypot(*d)), 1e-9)

    return max((m for m in MOVES if m != (1, 1)), key=cosine)
