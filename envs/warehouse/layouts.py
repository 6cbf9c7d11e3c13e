"""The warehouse's floor-plan characters and built-in layouts.

Beyond the core's ``.`` floor and ``#`` rack or wall (:mod:`marl.floorplan`), a warehouse
plan has ``C`` pickup stations (the Cutting department), ``M`` drop stations (the Makeup
department) and ``R`` robot spawn cells. :func:`resolve` turns the env's ``layout``
argument (a built-in name, plan text or rows, a FloorPlan) into a plan.
"""

from __future__ import annotations

from marl import floorplan
from marl.floorplan import FloorPlan

PICKUP = "C"
DROP = "M"
ROBOT_SPAWN = "R"
#: The characters a warehouse plan adds to the core's floor and wall.
CHARS = PICKUP + DROP + ROBOT_SPAWN

#: The built-in layouts by name.
LAYOUTS: dict[str, str] = {
    # The teaching case: the course's 3 x 4 grid with one obstacle at (2, 2)
    # (column 2, row 2 counted from the bottom left), Cutting top left,
    # Makeup top right, one robot waking up bottom left.
    "tiny": """
        C..M
        .#..
        R...
    """,
    # The garment factory: Cutting on the west wall, Makeup on the east wall,
    # four racks in between with aisles, eight spawn cells in the middle bay.
    "garment": """
        ....................
        C..................M
        C..######..######..M
        C..................M
        C..RRRR......RRRR..M
        C..................M
        C..######..######..M
        C..................M
        ....................
    """,
    # Room for scaling: 48 spawn cells, four departments, long racks.
    "large": """
        ..................................
        C................................M
        C..##########......##########....M
        C................................M
        C..RRRRRRRRRRRR....RRRRRRRRRRRR..M
        C................................M
        C..##########......##########....M
        C................................M
        C..RRRRRRRRRRRR....RRRRRRRRRRRR..M
        C................................M
        C..##########......##########....M
        C................................M
        ..................................
    """,
}


def names() -> tuple[str, ...]:
    """Names of the built-in layouts, sorted."""
    return tuple(sorted(LAYOUTS))


def resolve(layout: str | list[str] | tuple[str, ...] | FloorPlan) -> FloorPlan:
    """The plan of a ``layout`` argument: a built-in name, plan text or rows, or a FloorPlan."""
    return floorplan.load(layout, LAYOUTS, CHARS)


def builtin(name: str) -> FloorPlan:
    """The built-in layout called ``name``; a clear error lists the known names."""
    if name not in LAYOUTS:
        raise ValueError(f"layout: unknown layout {name!r}; built-in layouts are {list(names())}")
    return resolve(name)
