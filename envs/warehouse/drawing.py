"""How a warehouse frame is drawn: station colours, the legend, the caption.

The core draws the floor, the robots and the contact points (:mod:`marl.render`); the
warehouse gives the colours of its stations and a legend, so a frame reads without the
README: Cutting blue, Makeup green, a gold square on a robot carrying a part, red dots
where bodies touch, and a caption with the step, deliveries and collisions.
"""

from __future__ import annotations

import numpy as np

from envs.warehouse.layouts import DROP, PICKUP
from marl import render as rendering
from marl.floorplan import WALL

PICKUP_RGB = (120, 170, 235)  # Cutting department
DROP_RGB = (130, 205, 140)  # Makeup department

#: Cell colours of a warehouse plan (other cells are floor).
CELL_COLOURS = {WALL: rendering.WALL_RGB, PICKUP: PICKUP_RGB, DROP: DROP_RGB}

#: The legend under every frame: (what, colour, shape) for :func:`marl.render.with_caption`.
LEGEND = (
    ("Cutting (pick up)", PICKUP_RGB, "square"),
    ("Makeup (deliver)", DROP_RGB, "square"),
    ("part carried", rendering.LOAD_RGB, "square"),
    ("collision", rendering.CONTACT_RGB, "dot"),
)

#: Outlines of the station cells on a value or traffic map (:class:`marl.valuemap.Panel`): colour, key label.
STATION_OUTLINES = {PICKUP: ((40, 90, 200), "Cutting (pick up)"), DROP: ((30, 140, 60), "Makeup (deliver)")}


def floor(plan):
    """The static layer of a warehouse plan: floor, racks and stations."""
    return rendering.draw_floor(plan, cell_colours=CELL_COLOURS)


def frame(floor_image, positions: np.ndarray, radii: np.ndarray, loaded, contacts, step: int, max_cycles: int, kpis: dict) -> np.ndarray:
    """One frame: the robots on ``floor_image``, with the caption and the legend below."""
    image = rendering.draw_agents(floor_image, positions, radii, loaded, contacts)
    status = (f"step {step}/{max_cycles}", f"deliveries {kpis['deliveries']}", f"collisions {kpis['collisions']}")
    return rendering.with_caption(image, status, LEGEND)
