"""Where warehouse robots start an episode: the plan's spawn cells in a seeded order, or the
state ``reset(options=...)`` asks for, checked option by option.

``options["start_cells"]``: one ``(row, col)`` pair of integers per robot, each a free
cell, no two the same. ``options["loaded"]``: one boolean per robot. Anything else is
refused with a ValueError naming the option and what it allows: a float cell is never
truncated, a string never parsed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from envs.warehouse.layouts import ROBOT_SPAWN
from marl.floorplan import FloorPlan
from marl.validation import is_number


def check_start_options(options: dict, plan: FloorPlan, n_robots: int) -> dict:
    """``options`` with ``start_cells`` / ``loaded`` (where given) checked and normalised (a list of
    int pairs, a list of bools); a ValueError naming the option otherwise. Uses no randomness,
    so a reset checks its options before it changes anything."""
    options = dict(options)
    if "start_cells" in options:
        options["start_cells"] = start_cells(options["start_cells"], plan, n_robots)
    if "loaded" in options:
        options["loaded"] = loaded_flags(options["loaded"], n_robots)
    return options


def start_state(options: dict, plan: FloorPlan, n_robots: int, rng: np.random.Generator):
    """``(cells, loaded)``: a (row, col) per robot and a bool per robot (``options`` as
    :func:`check_start_options` returns them)."""
    if "start_cells" in options:
        cells = list(options["start_cells"])
    else:
        spawns = plan.cells(ROBOT_SPAWN)
        others = [cell for cell in plan.free_cells if cell not in set(spawns)]
        order = [spawns[i] for i in rng.permutation(len(spawns))]
        if n_robots > len(order):
            order += [others[i] for i in rng.permutation(len(others))]
        cells = order[:n_robots]
    loaded = list(options.get("loaded", [False] * n_robots))
    return cells, loaded


def _is_sequence(value) -> bool:
    return isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, (str, bytes))


def start_cells(value, plan: FloorPlan, n_robots: int) -> list[tuple[int, int]]:
    what = f"one (row, col) pair of integers per robot ({n_robots})"
    if not _is_sequence(value):
        raise ValueError(f"options['start_cells']: must be {what}, got {value!r}")
    if len(value) != n_robots:
        raise ValueError(f"options['start_cells']: need {n_robots} cells (one per robot), got {len(value)}")
    cells = []
    for cell in value:
        if not _is_sequence(cell) or len(cell) != 2 or not all(is_number(v, integer=True) for v in cell):
            raise ValueError(f"options['start_cells']: must be {what}, got the cell {cell!r}")
        cell = (int(cell[0]), int(cell[1]))
        if not plan.is_free(cell):
            raise ValueError(f"options['start_cells']: {cell} is not a free cell of {plan.name!r}")
        cells.append(cell)
    if len(set(cells)) != n_robots:
        raise ValueError("options['start_cells']: two robots cannot start on the same cell")
    return cells


def loaded_flags(value, n_robots: int) -> list[bool]:
    ok = _is_sequence(value) and len(value) == n_robots and all(isinstance(v, (bool, np.bool_)) for v in value)
    if not ok:
        raise ValueError(f"options['loaded']: need {n_robots} booleans (one per robot), got {value!r}")
    return [bool(v) for v in value]
