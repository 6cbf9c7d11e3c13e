"""Floor plans of hide-and-seek: its characters, the fixed ``quadrant`` room and the per-seed ``rooms`` generator.

Beyond the core's ``.`` floor and ``#`` wall (:mod:`marl.floorplan`), a hide-and-seek plan
has ``H`` / ``S`` hider / seeker spawn cells and ``B`` box cells. Both names belong to this
env (:func:`resolve` knows them). ``rooms`` is not one plan but
a family: :func:`rooms_plan` draws a fresh one from the episode's generator
at every reset, always of the same size and with the same number of free
cells, so observation scaling and spawn-count checks do not depend on the seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marl import floorplan
from marl.floorplan import FLOOR, WALL, FloorPlan

HIDER_SPAWN = "H"
SEEKER_SPAWN = "S"
BOX = "B"
#: The characters a hide-and-seek plan adds to the core's floor and wall.
CHARS = HIDER_SPAWN + SEEKER_SPAWN + BOX

#: A 5 x 5 room in the top-left corner of a 12 x 12 arena, one door (row 2) in its
#: east wall. Hiders spawn inside (``H``), seekers outside (``S``); two box cells
#: inside the room, two outside.
QUADRANT = """
    H...B#......
    .H...#..S...
    ............
    ..B.H#....S.
    H....#......
    ######......
    ......S.....
    .........B..
    ...S........
    ......B....S
    ..S.........
    .....S......
"""

#: The name of the generated layout family.
ROOMS = "rooms"
#: Side of every generated ``rooms`` plan, in cells.
ROOMS_SIZE = 14

#: This env's fixed layouts by name (``rooms`` is generated, see :func:`rooms_plan`).
LAYOUTS = {"quadrant": QUADRANT}


def rooms_plan(rng: np.random.Generator, size: int = ROOMS_SIZE) -> FloorPlan:
    """Four rooms: a full-height and a full-width wall at random offsets, one door in each of the four half-walls.

    Every plan of a given ``size`` has the same number of free cells
    (``size**2 - (2*size - 1) + 4``); no spawn characters, so agents and boxes
    start on random free cells.
    """
    grid = np.full((size, size), FLOOR, dtype="<U1")
    col = int(rng.integers(size // 3, size - size // 3))
    row = int(rng.integers(size // 3, size - size // 3))
    grid[:, col] = WALL
    grid[row, :] = WALL
    # One door in each half-wall, never at the crossing.
    grid[int(rng.integers(0, row)), col] = FLOOR
    grid[int(rng.integers(row + 1, size)), col] = FLOOR
    grid[row, int(rng.integers(0, col))] = FLOOR
    grid[row, int(rng.integers(col + 1, size))] = FLOOR
    return floorplan.parse(["".join(r) for r in grid], name=ROOMS, extra_chars=CHARS)


def resolve(layout, rng: np.random.Generator | None = None) -> FloorPlan:
    """The plan of ``layout``: ``"rooms"`` (drawn from ``rng``; seed 0 when None), a built-in name, text or a FloorPlan."""
    name = layout.strip() if isinstance(layout, str) else None
    if name == ROOMS:
        return rooms_plan(np.random.default_rng(0) if rng is None else rng)
    if name is not None and "\n" not in name and name not in LAYOUTS and not set(name) <= floorplan.BASE_CHARS | set(CHARS):
        raise ValueError(
            f"layout: unknown layout {layout!r}; layouts are {[ROOMS, *LAYOUTS]}, "
            f"a floor plan as text (characters {''.join(sorted(floorplan.BASE_CHARS | set(CHARS)))!r}), or a FloorPlan"
        )
    return floorplan.load(layout, LAYOUTS, CHARS)


# --- the hiders' room and its doors (hide_and_seek_v1) -------------------------------------

#: Axis of a door: the wall line it sits in runs along y ("vertical") or along x ("horizontal").
VERTICAL, HORIZONTAL = "vertical", "horizontal"


@dataclass(frozen=True)
class Door:
    """A one-cell gap in a wall line. ``inward``: the unit step (d_row, d_col) from the door into the room."""

    cell: tuple[int, int]
    axis: str
    inward: tuple[int, int]

    def opening(self, wall_thickness: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The opening on the wall's room-side face: its two ends (x, y) and the unit normal into the room.

        With walls ``t`` thick along the cells' centre lines the room-side face lies ``t/2``
        (``min(t, 1)/2``) from the door cell's centre towards the room; the opening spans the
        whole cell along the wall line (:func:`marl.floorplan.thin_wall_rectangles`).
        """
        r, c = self.cell
        half = 0.5 * min(wall_thickness, 1.0)
        dr, dc = self.inward
        normal = np.array([dc, dr], dtype=np.float64)  # (x, y) = (col, row) steps
        centre = np.array([c + 0.5, r + 0.5]) + normal * half
        along = np.array([0.0, 0.5]) if self.axis == VERTICAL else np.array([0.5, 0.0])
        return centre - along, centre + along, normal


@dataclass(frozen=True)
class Room:
    """The hiders' room of a plan: its floor cells and its doors (gaps in its walls that lead outside)."""

    cells: frozenset
    doors: tuple[Door, ...]
    #: Wall cells of the room's walls where a door could open (for :func:`with_random_doors`).
    door_candidates: tuple[tuple[int, int], ...]

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(K,) bool: which points (K, 2) lie in one of the room's cells."""
        xy = np.atleast_2d(xy)
        cells = np.floor(xy[:, ::-1]).astype(np.int64)
        return np.array([tuple(cell) in self.cells for cell in cells.tolist()], dtype=bool)


def _door_axis(plan: FloorPlan, cell) -> str | None:
    """VERTICAL / HORIZONTAL when ``cell`` is a floor cell between two wall cells of one straight line."""
    r, c = cell
    wall = lambda rr, cc: not plan.is_free((rr, cc)) and plan.in_bounds((rr, cc))  # noqa: E731
    if plan.is_free(cell):
        if wall(r - 1, c) and wall(r + 1, c) and plan.is_free((r, c - 1)) and plan.is_free((r, c + 1)):
            return VERTICAL
        if wall(r, c - 1) and wall(r, c + 1) and plan.is_free((r - 1, c)) and plan.is_free((r + 1, c)):
            return HORIZONTAL
    return None


def find_room(plan: FloorPlan) -> Room | None:
    """The room holding the plan's ``H`` cells: floor cells they reach without passing a door.

    Doors are floor cells between two wall cells of a straight wall line (see
    :func:`_door_axis`). None when the plan has no ``H`` cell or the H cells' region is not
    closed off by doors (no room to speak of).
    """
    starts = plan.cells(HIDER_SPAWN)
    if not starts:
        return None
    doorways = {cell for cell in plan.free_cells if _door_axis(plan, cell)}
    seen, frontier = set(starts), list(starts)
    while frontier:
        r, c = frontier.pop()
        for dr, dc in floorplan.NEIGHBOUR_OFFSETS:
            nxt = (r + dr, c + dc)
            if plan.is_free(nxt) and nxt not in seen and nxt not in doorways:
                seen.add(nxt)
                frontier.append(nxt)
    doors = []
    for cell in sorted(doorways):
        for dr, dc in floorplan.NEIGHBOUR_OFFSETS:
            if (cell[0] + dr, cell[1] + dc) in seen:
                doors.append(Door(cell, _door_axis(plan, cell), (dr, dc)))
                break
    if not doors or len(seen) > len(plan.free_cells) // 2:
        return None
    closed = [list(row) for row in plan.rows]
    for door in doors:
        closed[door.cell[0]][door.cell[1]] = WALL
    closed_plan = floorplan.parse(["".join(row) for row in closed], name=plan.name, extra_chars=CHARS)
    candidates = []
    for r, c in closed_plan.cells(WALL):
        for dr, dc in floorplan.NEIGHBOUR_OFFSETS:
            inside, outside = (r + dr, c + dc), (r - dr, c - dc)
            if inside in seen and closed_plan.is_free(outside) and outside not in seen:
                line = [(r + dc, c + dr), (r - dc, c - dr)]  # the wall line's two neighbours
                if all(closed_plan.in_bounds(cell) and not closed_plan.is_free(cell) for cell in line):
                    candidates.append((r, c))
                break
    return Room(frozenset(seen), tuple(doors), tuple(sorted(candidates)))


def with_random_doors(plan: FloorPlan, room: Room, rng: np.random.Generator) -> FloorPlan:
    """The plan with the room's doors redrawn: 1 or 2 doors (equally likely) at random
    wall cells of the room, more than two cells apart so a plank can cover each (mae's door dropout)."""
    grid = [list(row) for row in plan.rows]
    for door in room.doors:
        grid[door.cell[0]][door.cell[1]] = WALL
    candidates = list(room.door_candidates)
    count = min(int(rng.integers(1, 3)), len(candidates))
    chosen: list[tuple[int, int]] = []
    for k in rng.permutation(len(candidates)).tolist():
        r, c = candidates[k]
        if len(chosen) < count and all(abs(r - rr) + abs(c - cc) > 2 for rr, cc in chosen):
            chosen.append((r, c))
    for r, c in chosen:
        grid[r][c] = FLOOR
    return floorplan.parse(["".join(row) for row in grid], name=plan.name, extra_chars=CHARS)
