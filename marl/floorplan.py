"""Text floor plans: one character a cell, the format every env and the MDP layer share.

A floor plan is a list of equal-length rows, top row first. The core knows two
characters, ``.`` floor and ``#`` wall (a static obstacle); each env adds its own
(the warehouse's stations and robot spawns, hide-and-seek's team spawns and boxes: see
``envs/<env>/layouts.py``) through ``extra_chars``, and names its own built-in plans
(:func:`load` resolves a name against the table an env passes). Grid-world specs add
their terminal characters the same way (see :mod:`marl.gridworld`).

Coordinates: a cell is ``(row, col)`` with row 0 at the top. In the world
(metres, one cell = 1 m) the centre of cell ``(row, col)`` is
``(col + 0.5, row + 0.5)``: x grows east, y grows *south* (image order), so
"north" means decreasing row and decreasing y. The arena surrounds the plan
with a boundary wall, so a plan need not draw its own border.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from marl.files import read_text

WALL = "#"
FLOOR = "."

#: Characters every plan may use; an env adds its own (``FloorPlan.extra_chars``).
BASE_CHARS = frozenset({WALL, FLOOR})

#: The four grid neighbours as (d_row, d_col), in the order north, south, west, east.
NEIGHBOUR_OFFSETS = ((-1, 0), (1, 0), (0, -1), (0, 1))

Cell = tuple[int, int]


@dataclass(frozen=True)
class FloorPlan:
    """A parsed, validated floor plan.

    Build one with :func:`parse` (text) or :func:`load` (a layout argument: a name from an
    env's table, text or rows); the constructor validates ``rows`` itself, so a hand-built
    plan is checked too. ``extra_chars``: the characters beyond ``.`` and ``#`` the plan's
    env gives a meaning (its stations, spawns, boxes).
    """

    rows: tuple[str, ...]
    name: str = "custom"
    extra_chars: frozenset[str] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        if not self.rows:
            raise ValueError("layout: a floor plan needs at least one row, got none")
        width = len(self.rows[0])
        if width == 0:
            raise ValueError("layout: rows must not be empty")
        allowed = BASE_CHARS | self.extra_chars
        for r, row in enumerate(self.rows):
            if len(row) != width:
                raise ValueError(
                    f"layout: every row must have the same length; row 0 has {width} "
                    f"cells, row {r} has {len(row)}"
                )
            for c, ch in enumerate(row):
                if ch not in allowed:
                    raise ValueError(
                        f"layout: unknown cell character {ch!r} at row {r}, column {c}; "
                        f"allowed characters are {''.join(sorted(allowed))!r}"
                    )

    @property
    def height(self) -> int:
        return len(self.rows)

    @property
    def width(self) -> int:
        return len(self.rows[0])

    @cached_property
    def walls(self) -> np.ndarray:
        """Boolean (height, width) array, True where the cell is a wall or rack."""
        return np.array([[ch == WALL for ch in row] for row in self.rows], dtype=bool)

    def cells(self, chars: str) -> list[Cell]:
        """All cells whose character is in ``chars``, in reading order."""
        return [
            (r, c)
            for r, row in enumerate(self.rows)
            for c, ch in enumerate(row)
            if ch in chars
        ]

    @cached_property
    def free_cells(self) -> list[Cell]:
        """Every cell that is not a wall, in reading order."""
        return [(r, c) for r in range(self.height) for c in range(self.width) if not self.walls[r, c]]

    def char(self, cell: Cell) -> str:
        return self.rows[cell[0]][cell[1]]

    def in_bounds(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.height and 0 <= cell[1] < self.width

    def is_free(self, cell: Cell) -> bool:
        """True if ``cell`` lies on the plan and is not a wall (the boundary counts as wall)."""
        return self.in_bounds(cell) and not self.walls[cell]

    def distance_map(self, targets: list[Cell]) -> np.ndarray:
        """Shortest 4-connected path length from every cell to the nearest target.

        Breadth-first search over free cells; walls and cells no target can
        reach get ``-1``. Used for reachability checks and for the
        "nearest station" observation.
        """
        dist = np.full((self.height, self.width), -1, dtype=np.int64)
        queue: deque[Cell] = deque()
        for cell in targets:
            if self.is_free(cell) and dist[cell] < 0:
                dist[cell] = 0
                queue.append(cell)
        while queue:
            r, c = queue.popleft()
            for dr, dc in NEIGHBOUR_OFFSETS:
                nxt = (r + dr, c + dc)
                if self.is_free(nxt) and dist[nxt] < 0:
                    dist[nxt] = dist[r, c] + 1
                    queue.append(nxt)
        return dist

    @cached_property
    def wall_rectangles(self) -> np.ndarray:
        """Wall cells merged into axis-aligned rectangles, as (K, 4) ``x0, y0, x1, y1``.

        Runs of wall cells in a row are merged, then identical runs in
        consecutive rows are merged, so a rack of 1 x 6 cells is one box.
        Fewer shapes mean a cheaper Pymunk broad phase and cheaper batched ray casts.
        """
        runs: dict[tuple[int, int], int] = {}  # (c0, c1) -> row where the open rectangle started
        rects: list[tuple[int, int, int, int]] = []
        for r in range(self.height + 1):
            row_runs = set()
            if r < self.height:
                c = 0
                while c < self.width:
                    if self.walls[r, c]:
                        c0 = c
                        while c < self.width and self.walls[r, c]:
                            c += 1
                        row_runs.add((c0, c))
                    else:
                        c += 1
            for run in list(runs):
                if run not in row_runs:
                    rects.append((run[0], runs.pop(run), run[1], r))
            for run in row_runs:
                runs.setdefault(run, r)
        rects.sort(key=lambda rect: (rect[1], rect[0]))
        return np.array(rects, dtype=np.float64).reshape(-1, 4)


def cell_centre(cell: Cell) -> tuple[float, float]:
    """World coordinates (x, y) of a cell's centre."""
    return (cell[1] + 0.5, cell[0] + 0.5)


def cell_of(x: float, y: float) -> Cell:
    """The cell containing world point (x, y)."""
    return (int(np.floor(y)), int(np.floor(x)))


def parse(text: str | list[str] | tuple[str, ...], name: str = "custom", extra_chars: str = "") -> FloorPlan:
    """Parse a floor plan from text (newline-separated) or a list of rows.

    Leading/trailing blank lines and surrounding whitespace on each line are
    ignored, so plans can be written as indented triple-quoted strings.
    """
    if isinstance(text, str):
        lines = [line.strip() for line in text.strip().splitlines()]
    elif isinstance(text, (list, tuple)) and all(isinstance(row, str) for row in text):
        lines = [row.strip() for row in text]
    else:
        raise ValueError(
            f"layout: expected a built-in name, a newline-separated string or a list of row "
            f"strings, got {type(text).__name__}"
        )
    lines = [line for line in lines if line]
    return FloorPlan(tuple(lines), name=name, extra_chars=frozenset(extra_chars))


def load(layout: str | list[str] | tuple[str, ...] | FloorPlan, builtins: Mapping[str, str] | None = None,
         extra_chars: str = "") -> FloorPlan:
    """Resolve an env's ``layout`` argument: a FloorPlan, a name from the env's table ``builtins``
    (name -> plan text), or plan text/rows, parsed with the env's ``extra_chars``.

    A one-line string is a built-in name unless it is made only of plan characters
    (``"C..M"`` is a one-row warehouse plan; ``"garmnet"`` an unknown name, whose error lists
    the names the env knows).
    """
    if isinstance(layout, FloorPlan):
        return layout
    builtins = {} if builtins is None else builtins
    if isinstance(layout, str) and "\n" not in layout.strip():
        text = layout.strip()
        if text in builtins:
            return parse(builtins[text], name=text, extra_chars=extra_chars)
        if not text or not set(text) <= BASE_CHARS | set(extra_chars):
            raise ValueError(f"layout: unknown layout {text!r}; built-in layouts are {sorted(builtins)}")
    return parse(layout, extra_chars=extra_chars)


def layout_argument(value: str):
    """A layout as a user types it: a name (returned as is), or the path of a text file holding a
    floor plan (returned as its rows, leading and trailing whitespace and blank lines dropped).

    Rows, not text, so that a one-row plan is never mistaken for a layout name and a run can
    record the plan itself; the env checks the characters when it builds the plan.
    """
    path = Path(value)
    if path.suffix == ".txt" or path.is_file():
        if not path.is_file():
            raise ValueError(f"layout: no such floor-plan file {value!r}")
        text = read_text(path, "layout")
        rows = [line.strip() for line in text.strip().splitlines() if line.strip()]
        if not rows:
            raise ValueError(f"layout: the floor-plan file {value!r} holds no rows")
        return rows
    return value


def thin_wall_rectangles(plan: FloorPlan, thickness: float) -> np.ndarray:
    """The plan's walls drawn ``thickness`` metres thick along the cells' centre lines, as (K, 4) ``x0, y0, x1, y1``.

    The same text plans, thinner walls (hide_and_seek_v1): every wall cell becomes a
    ``thickness`` square at its centre with an arm towards each wall neighbour and each
    plan edge it touches, so walls still join at corners and meet the boundary. A cell that
    continues a straight line (a wall neighbour on one side and none across) also reaches
    its far cell edge, so a one-cell gap in a wall line (a door) is exactly 1 m wide.
    ``thickness >= 1`` gives :attr:`FloorPlan.wall_rectangles` (the whole cells).
    Rectangles may overlap; runs are merged so a straight wall is one rectangle.
    """
    if thickness >= 1.0:
        return plan.wall_rectangles
    h = 0.5 * thickness
    walls, height, width = plan.walls, plan.height, plan.width

    def wall(r: int, c: int) -> bool:
        return 0 <= r < height and 0 <= c < width and bool(walls[r, c])

    rects: list[tuple[float, float, float, float]] = []
    for r in range(height):
        c = 0
        while c < width:  # horizontal pieces, merged along each row
            if not walls[r, c]:
                c += 1
                continue
            start = c
            while c < width and walls[r, c]:
                c += 1
            end = c - 1  # the run [start, end]
            lone = end == start and not (wall(r - 1, c - 1) or wall(r + 1, c - 1))
            if end == start and not lone:
                continue  # one cell of a vertical wall: the columns draw it
            x0, x1 = start + 0.5 - h, end + 0.5 + h
            y0, y1 = r + 0.5 - h, r + 0.5 + h
            if lone:  # a wall cell on its own meets every plan edge it touches
                y0, y1 = (0.0 if r == 0 else y0), (float(height) if r == height - 1 else y1)
            vertical_start = wall(r - 1, start) or wall(r + 1, start)
            vertical_end = wall(r - 1, end) or wall(r + 1, end)
            if start == 0 or (end > start and not vertical_start):
                x0 = float(start)
            if end == width - 1 or (end > start and not vertical_end):
                x1 = float(end + 1)
            rects.append((x0, y0, x1, y1))
    for c in range(width):
        r = 0
        while r < height:  # vertical pieces, merged along each column
            if not walls[r, c]:
                r += 1
                continue
            start = r
            while r < height and walls[r, c]:
                r += 1
            end = r - 1
            if end == start:
                continue  # one cell of this column: the rows drew it
            y0, y1 = start + 0.5 - h, end + 0.5 + h
            horizontal_start = wall(start, c - 1) or wall(start, c + 1)
            horizontal_end = wall(end, c - 1) or wall(end, c + 1)
            if start == 0 or (end > start and not horizontal_start):
                y0 = float(start)
            if end == height - 1 or (end > start and not horizontal_end):
                y1 = float(end + 1)
            rects.append((c + 0.5 - h, y0, c + 0.5 + h, y1))
    rects.sort(key=lambda rect: (rect[1], rect[0]))
    return np.array(rects, dtype=np.float64).reshape(-1, 4)
