"""The one motion model of grid moves, shared by the simulator and the MDP layer.

A move action is executed in its intended direction with probability
``1 - 2 * slip`` and veers to each perpendicular side with probability
``slip`` (the textbook grid world: 0.8 / 0.1 / 0.1 at the default slip 0.1).
"Stay" never slips. A move into a wall or off the plan leaves the robot in
its cell. :mod:`envs.warehouse` samples the actual direction here and lets
the physics execute it; :mod:`envs.warehouse.mdp` reads the same distribution to
build transition probabilities, so the two cannot drift apart.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from marl.floorplan import Cell, FloorPlan
from marl.validation import is_number

DEFAULT_SLIP = 0.1


class Action(IntEnum):
    """Grid actions, in the order of the envs' ``Discrete(5)`` action space."""

    STAY = 0
    NORTH = 1
    SOUTH = 2
    WEST = 3
    EAST = 4


#: (d_row, d_col) per action; north is up the page (decreasing row).
OFFSETS: dict[Action, tuple[int, int]] = {
    Action.STAY: (0, 0),
    Action.NORTH: (-1, 0),
    Action.SOUTH: (1, 0),
    Action.WEST: (0, -1),
    Action.EAST: (0, 1),
}

#: The two perpendicular directions a move can slip to: (left of heading, right of heading).
SIDES: dict[Action, tuple[Action, Action]] = {
    Action.NORTH: (Action.WEST, Action.EAST),
    Action.SOUTH: (Action.EAST, Action.WEST),
    Action.WEST: (Action.SOUTH, Action.NORTH),
    Action.EAST: (Action.NORTH, Action.SOUTH),
}

#: Lookup tables for vectorised sampling: intended, left side, right side per action.
_INTENDED = np.array([int(a) for a in Action], dtype=np.int64)
_LEFT = np.array([0] + [int(SIDES[a][0]) for a in list(Action)[1:]], dtype=np.int64)
_RIGHT = np.array([0] + [int(SIDES[a][1]) for a in list(Action)[1:]], dtype=np.int64)
OFFSET_ARRAY = np.array([OFFSETS[a] for a in Action], dtype=np.int64)
#: The same offsets as world (dx, dy) in metres per cell (x east, y south), for driving to cell centres.
OFFSET_XY = OFFSET_ARRAY[:, ::-1].astype(np.float64)


def check_slip(slip: float, name: str = "slip") -> float:
    """Validate a slip probability: each side gets ``slip``, so it must lie in [0, 0.5)."""
    if not is_number(slip) or not math.isfinite(slip):
        raise ValueError(f"{name}: must be a number in [0, 0.5), got {slip!r}")
    if not 0.0 <= slip < 0.5:
        raise ValueError(
            f"{name}: must lie in [0, 0.5) (probability of veering to EACH side; the intended "
            f"move keeps 1 - 2*slip), got {slip}"
        )
    return float(slip)


def direction_distribution(action: int, slip: float) -> list[tuple[Action, float]]:
    """The directions an action is actually executed in, with their probabilities.

    Zero-probability outcomes are left out; probabilities sum to 1.
    """
    action = Action(action)
    if action is Action.STAY:
        return [(Action.STAY, 1.0)]
    left, right = SIDES[action]
    outcomes = [(action, 1.0 - 2.0 * slip), (left, slip), (right, slip)]
    return [(d, p) for d, p in outcomes if p > 0.0]


def sample_directions(actions: np.ndarray, slip: float, rng: np.random.Generator) -> np.ndarray:
    """Sample the executed direction for each robot's action at once.

    Draws exactly one uniform number per robot whatever the actions, so the
    random stream (and with it every later draw) does not depend on the actions taken.
    """
    actions = np.asarray(actions, dtype=np.int64)
    return executed_directions(actions, rng.random(actions.shape), slip)


def executed_directions(actions: np.ndarray, u: np.ndarray, slip: float) -> np.ndarray:
    """The executed direction of each action given one uniform draw ``u`` per action in [0, 1):
    intended below ``1 - 2*slip``, the left side below ``1 - slip``, else the right side."""
    return np.where(
        u < 1.0 - 2.0 * slip,
        _INTENDED[actions],
        np.where(u < 1.0 - slip, _LEFT[actions], _RIGHT[actions]),
    )


def neighbour(cell: Cell, direction: int) -> Cell:
    """The cell one step in ``direction`` (no wall check)."""
    dr, dc = OFFSETS[Action(direction)]
    return (cell[0] + dr, cell[1] + dc)


def successor(plan: FloorPlan, cell: Cell, direction: int) -> Cell:
    """Where a lone robot ends after moving in ``direction``: blocked moves stay put."""
    target = neighbour(cell, direction)
    return target if plan.is_free(target) else cell


def transition(plan: FloorPlan, cell: Cell, action: int, slip: float) -> dict[Cell, float]:
    """Next-cell distribution of a lone robot taking ``action`` in ``cell``.

    Outcomes landing on the same cell (e.g. two blocked directions) are summed.
    """
    result: dict[Cell, float] = {}
    for direction, p in direction_distribution(action, slip):
        nxt = successor(plan, cell, direction)
        result[nxt] = result.get(nxt, 0.0) + p
    return result
