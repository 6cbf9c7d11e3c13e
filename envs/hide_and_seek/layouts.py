"""Floor plans of ``hide_and_seek_v0``: the fixed ``quadrant`` room and the per-seed ``rooms`` generator.

Both names belong to this env (:func:`resolve` knows them; the core's table of
built-in plans is left alone, so which layouts exist never depends on what was
imported first); the warehouse's built-in plans work here too. ``rooms`` is not one plan but
a family: :func:`rooms_plan` draws a fresh one from the episode's generator
at every reset, always of the same size and with the same number of free
cells, so observation scaling and spawn-count checks do not depend on the seed.
"""

from __future__ import annotations

import numpy as np

from marl import floorplan
from marl.floorplan import FLOOR, WALL, FloorPlan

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
    return floorplan.parse(["".join(r) for r in grid], name=ROOMS)


def resolve(layout, rng: np.random.Generator | None = None) -> FloorPlan:
    """The plan of ``layout``: ``"rooms"`` (drawn from ``rng``; seed 0 when None), a built-in name, text or a FloorPlan."""
    name = layout.strip() if isinstance(layout, str) else None
    if name == ROOMS:
        return rooms_plan(np.random.default_rng(0) if rng is None else rng)
    if name in LAYOUTS:
        return floorplan.parse(LAYOUTS[name], name=name)
    if name is not None and "\n" not in name and name not in floorplan.builtin_names():
        raise ValueError(
            f"layout: unknown layout {layout!r}; layouts are {[ROOMS, *LAYOUTS, *floorplan.builtin_names()]}, "
            f"a floor plan as text, or a FloorPlan"
        )
    return floorplan.load(layout)
