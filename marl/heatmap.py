"""Traffic heat maps: where the robots of a fleet spend their time and where they collide.

:class:`TrafficRecorder` counts, over the steps of one or more episodes, how
often each cell of a floor plan holds a robot and how many collisions began to
robots standing on it. It reads only the agents' step infos, so any env whose
infos carry ``"cell_row"`` / ``"cell_col"`` (the cell after the step) and a cumulative
``"collisions"`` count per agent can be recorded (``warehouse_v0`` does). A
collision is put on the cell its robot is in after the step: a robot stopped by
a wall or another robot stays in the cell it tried to leave; a robot-robot
collision counts once on each robot's cell, as the env's collision figures do.

:func:`save_traffic_map` draws one PNG with two columns of panels, one row per
policy: occupancy (% of steps a robot is on the cell) and collisions begun per
1,000 env steps. Each column shares one colour scale across policies, so the
rows compare directly. The panels are :mod:`marl.valuemap` panels (the same
colour ramp, walls and the env's station outlines as the value maps of ``marl solve``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from marl.files import write_atomic
from marl.floorplan import FloorPlan
from marl.valuemap import BACKGROUND, Panel, draw_panels


@dataclass
class TrafficRecorder:
    """Per-cell counts of robot presence and collisions, over every recorded step.

    occupancy[r, c]: robot-steps spent on the cell; collisions[r, c]: collisions begun by
    robots on it; steps: env steps recorded.
    """

    plan: FloorPlan
    #: Cell character -> (outline colour, what it marks) on the map (an env's stations), see :class:`marl.valuemap.Panel`.
    outlines: dict = field(default_factory=dict)
    occupancy: np.ndarray = field(init=False)
    collisions: np.ndarray = field(init=False)
    steps: int = field(init=False, default=0)
    _last: dict = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.occupancy = np.zeros((self.plan.height, self.plan.width))
        self.collisions = np.zeros((self.plan.height, self.plan.width))

    def begin(self, infos: dict | None = None) -> None:
        """A new episode starts: collision counters start again from 0."""
        self._last = {}

    def record(self, infos: dict) -> None:
        """Count one env step from its infos (agent -> {"cell_row", "cell_col", "collisions": total so far})."""
        for agent, info in infos.items():
            try:
                row, col = int(info["cell_row"]), int(info["cell_col"])
                total = int(info["collisions"])
            except (KeyError, TypeError, ValueError):
                raise ValueError(
                    f"infos: the traffic map needs 'cell_row', 'cell_col' and 'collisions' in every agent's step infos; "
                    f"{agent!r} has {sorted(info) if isinstance(info, dict) else info!r}"
                ) from None
            self.occupancy[row, col] += 1
            new = total - self._last.get(agent, 0)
            if new:
                self.collisions[row, col] += new
            self._last[agent] = total
        self.steps += 1

    def occupancy_percent(self) -> np.ndarray:
        """% of recorded steps a robot stood on each cell (NaN on walls)."""
        return self._on_floor(100.0 * self.occupancy / max(self.steps, 1))

    def collisions_per_1000_steps(self) -> np.ndarray:
        """Collisions begun on each cell per 1,000 env steps (NaN on walls); they sum to the fleet's figure."""
        return self._on_floor(1000.0 * self.collisions / max(self.steps, 1))

    def _on_floor(self, values: np.ndarray) -> np.ndarray:
        return np.where(self.plan.walls, np.nan, values)

    def summary(self) -> dict:
        """The two maps as nested lists (JSON-ready), with the steps they cover."""
        def rows(values):
            return [[None if not np.isfinite(v) else round(float(v), 4) for v in row] for row in values]

        return {
            "steps": self.steps,
            "occupancy_percent": rows(self.occupancy_percent()),
            "collisions_per_1000_steps": rows(self.collisions_per_1000_steps()),
        }


def _no_actions(plan: FloorPlan) -> list[list[None]]:
    return [[None] * plan.width for _ in range(plan.height)]


def draw_traffic(recorders: dict[str, TrafficRecorder], scale: int = 40) -> Image.Image:
    """Occupancy (left) and collisions (right) of each named recorder, one row per name."""
    if not recorders:
        raise ValueError("recorders: need at least one policy's traffic to draw")
    left = [Panel(f"{name}: robot on cell, % of steps", r.plan, r.occupancy_percent(), _no_actions(r.plan), outlines=r.outlines)
            for name, r in recorders.items()]  # fmt: skip
    right = [Panel(f"{name}: collisions / 1,000 steps", r.plan, r.collisions_per_1000_steps(), _no_actions(r.plan), outlines=r.outlines)
             for name, r in recorders.items()]  # fmt: skip
    images = [draw_panels(left, scale=scale, bar_label="robot on the cell, % of env steps"),
              draw_panels(right, scale=scale, bar_label="collisions begun on the cell per 1,000 env steps")]
    out = Image.new("RGB", (sum(i.width for i in images), max(i.height for i in images)), BACKGROUND)
    x = 0
    for image in images:
        out.paste(image, (x, 0))
        x += image.width
    return out


def save_traffic_map(path: str | os.PathLike, recorders: dict[str, TrafficRecorder], scale: int = 40) -> Path:
    """Draw :func:`draw_traffic` and write it as a PNG, atomically."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"path: the traffic map is a PNG; give a path ending in .png, got {str(path)!r}")
    image = draw_traffic(recorders, scale=scale)
    return write_atomic(path, lambda tmp: image.save(tmp, format="PNG"))
