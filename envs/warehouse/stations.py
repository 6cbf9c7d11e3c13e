"""The warehouse's rules about its stations, written once for the env, its MDP and its planners.

* :func:`after_move`: an empty robot that *enters* a Cutting cell (``C``) picks up a part;
  a loaded robot that enters a Makeup cell (``M``) delivers it; staying on a station does
  nothing. (The env's compiled arrivals kernel, :mod:`envs.warehouse.kernels`, applies the
  same rule to the whole fleet at once, held to it by the tests.)
* :func:`delivery_potential`: minus the path left in a robot's delivery cycle, the
  potential of the env's opt-in reward shaping and of the MDP's shaped rewards.
"""

from __future__ import annotations

import numpy as np

from envs.warehouse.layouts import DROP, PICKUP
from marl.floorplan import Cell, FloorPlan


def after_move(plan: FloorPlan, cell: Cell, loaded: bool, nxt: Cell) -> tuple[bool, bool]:
    """``(loaded after, delivered)`` for a robot moving from ``cell`` to ``nxt`` (``nxt == cell``: no move)."""
    entered = nxt != cell
    picks = entered and not loaded and plan.char(nxt) == PICKUP
    delivers = entered and loaded and plan.char(nxt) == DROP
    return (loaded or picks) and not delivers, delivers


def delivery_potential(plan: FloorPlan) -> np.ndarray:
    """Minus the path length left in the current delivery cycle, per (load, cell): shape (2, H, W).

    Loaded (index 1): ``-(path to the nearest drop cell)``. Empty (index 0):
    ``-(path to the nearest pickup cell + the shortest pickup-to-drop path)``,
    so picking a part up costs no potential and the whole drop in potential
    falls on the delivery step. Used as the potential of the warehouse's
    opt-in reward shaping; walls and unreachable cells get 0.
    """
    pickups, drops = plan.cells(PICKUP), plan.cells(DROP)
    to_pickup, to_drop = plan.distance_map(pickups), plan.distance_map(drops)
    carry = min((int(to_drop[c]) for c in pickups if to_drop[c] >= 0), default=0)
    empty = np.where(to_pickup >= 0, -(to_pickup + carry), 0)
    loaded = np.where(to_drop >= 0, -to_drop, 0)
    return np.stack([empty, loaded]).astype(np.float64)
