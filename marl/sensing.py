"""What agents perceive, for all agents at once: range-finder fans and vision.

:class:`RayFan` casts rays in fixed world directions from every agent (the warehouse's
range finders); :class:`Senses` casts rays around each agent's heading plus the lines of
sight and vision cones between agents and boxes (hide-and-seek). Each runs one compiled
kernel of :mod:`marl.kernels` a call, with a numpy twin built from the pure functions of
:mod:`marl.geometry` (the reference the kernels are tested against, and the path where numba
cannot be imported). The world they look at is an :class:`marl.arena.Arena` (its static
boxes) plus the bodies' current state, passed in as arrays.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from marl import kernels
from marl.geometry import (
    box_edge_columns,
    inverse_directions,
    ray_box_distances,
    ray_circle_distances,
    segment_distances,
    slab_distances,
)

if TYPE_CHECKING:  # type hints only: sensing reads an arena's arrays, it never builds one
    from marl.arena import Arena


class RayFan:
    """Range-finder rays in fixed world directions, cast from every agent at once.

    Everything that does not change between calls (the tiled directions, their
    inverses for the slab test, which circle each ray must skip) is computed
    once here, so a call is a handful of numpy operations for all agents' rays.
    """

    def __init__(self, n_agents: int, n_rays: int, max_range: float):
        angles = 2.0 * np.pi * np.arange(n_rays) / max(n_rays, 1)
        # Angles turn from east towards north; y grows south, hence the minus.
        self.directions = np.tile(np.stack([np.cos(angles), -np.sin(angles)], axis=1), (n_agents, 1))
        self.inverse = inverse_directions(self.directions)
        self.n_agents, self.n_rays, self.max_range = n_agents, n_rays, float(max_range)
        owner = np.repeat(np.arange(n_agents), n_rays)
        self.skip_own = owner[:, None] == np.arange(n_agents)[None, :]

    def cast(self, arena: "Arena", centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n_agents, n_rays) distances to the nearest static box and to the nearest other agent.

        Runs the compiled kernel of :mod:`marl.kernels`, or numpy where numba cannot be imported.
        """
        if kernels.available():
            return kernels.cast_rays(centres, radii, self.directions, self.inverse, arena.static_boxes, self.n_rays, self.max_range)
        return self.cast_numpy(arena, centres, radii)

    def cast_numpy(self, arena: "Arena", centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The numpy path of :meth:`cast` (always available; the reference the kernel is tested against)."""
        origins = np.repeat(centres, self.n_rays, axis=0)
        static = ray_box_distances(origins, self.directions, arena.static_boxes, self.max_range, self.inverse)
        agents = ray_circle_distances(
            origins, self.directions, centres, radii, self.max_range, self.skip_own
        )
        shape = (self.n_agents, self.n_rays)
        return static.reshape(shape), agents.reshape(shape)


class Senses:
    """Everything agents with a heading perceive, for all agents in one call.

    Per agent: ``n_rays`` range-finder rays spread evenly around its heading
    (ray 0 straight ahead, then counter-clockwise on the page), stopped by
    static boxes, movable rotated boxes and other agents; and vision: agent i
    sees agent j (or box b) when the target's centre lies within
    ``half_angle`` of i's heading, within ``vision_range``, and the segment
    between the centres crosses no wall and no box (a box never hides its own
    centre; agents never block sight). All range rays and all sight lines go
    through the same two tests (slab test against the static boxes,
    ray-segment test against the movable boxes' edges). :meth:`sense` runs
    them as one compiled loop (:data:`marl.kernels.sense`, about a tenth of
    the numpy batch's time for 2v2); :meth:`sense_numpy` as a few dozen
    numpy operations laid out (obstacles, rays) so numpy reduces along the
    fast axis.
    """

    def __init__(
        self,
        n_agents: int,
        n_boxes: int,
        n_rays: int,
        ray_range: float,
        half_angle: float,
        vision_range: float = math.inf,
    ):
        self.n_agents, self.n_boxes, self.n_rays = n_agents, n_boxes, n_rays
        self.ray_range, self.half_angle, self.vision_range = float(ray_range), float(half_angle), float(vision_range)
        n, b, r = n_agents, n_boxes, n_rays
        self._ray_offsets = np.tile(2.0 * np.pi * np.arange(r) / max(r, 1), n)  # (n*r,)
        self._ray_owner = np.repeat(np.arange(n), r)
        pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
        self._pair_i = np.array([i for i, _ in pairs], dtype=np.int64)
        self._pair_j = np.array([j for _, j in pairs], dtype=np.int64)
        self._box_i = np.repeat(np.arange(n), b)
        self._box_b = np.tile(np.arange(b), n)
        self._owner = np.concatenate([self._ray_owner, self._pair_i, self._box_i])
        self._sight_owner = self._owner[n * r :]
        self._target = np.concatenate([self._pair_j, n + self._box_b])  # into [agents..., boxes...]
        self._radii_cache = None
        self._n_pairs = len(pairs)
        rows = n * r + len(pairs) + n * b
        # (4B, rows): a sight line to box k is not stopped by box k's own edges (4k .. 4k+3).
        edge_box = np.repeat(np.arange(b), 4)
        self._may_block = np.ones((4 * b, rows), dtype=bool)
        self._may_block[:, n * r + len(pairs) :] = edge_box[:, None] != self._box_b[None, :]
        self._cos_half = math.cos(self.half_angle)
        self._fan_offsets = np.ascontiguousarray(self._ray_offsets[:r])  # one agent's ray offsets
        self._use_compiled = kernels.sense is not None

    @property
    def use_compiled(self) -> bool:
        """Sense through the compiled kernel :data:`marl.kernels.sense` (on whenever numba imports).

        :meth:`sense_numpy` is the reference: tests and the benchmark switch this off
        to compare. It cannot be switched on without numba.
        """
        return self._use_compiled

    @use_compiled.setter
    def use_compiled(self, value: bool) -> None:
        if not isinstance(value, bool):
            raise ValueError(f"use_compiled: must be True or False, got {value!r}")
        if value and kernels.sense is None:
            raise ValueError("use_compiled: the compiled kernels need numba, which cannot be imported here")
        self._use_compiled = value

    def sense(
        self,
        static_boxes: np.ndarray,
        positions: np.ndarray,
        radii: np.ndarray,
        headings: np.ndarray,
        box_centres: np.ndarray,
        box_angles: np.ndarray,
        box_half_extents: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns ``(rays (N, n_rays) distances, sees_agents (N, N) bool, sees_boxes (N, B) bool)``.

        One call of the compiled kernel, or :meth:`sense_numpy` where numba cannot be
        imported (or :attr:`use_compiled` is off); both give the same results.
        """
        if not self._use_compiled:
            return self.sense_numpy(static_boxes, positions, radii, headings, box_centres, box_angles, box_half_extents)
        return kernels.sense(
            static_boxes, positions, radii, headings, box_centres, box_angles, box_half_extents,
            self._fan_offsets, self.ray_range, self._cos_half, self.vision_range,
        )  # fmt: skip

    def sense_arenas(
        self,
        static_boxes: np.ndarray,
        static_start: np.ndarray,
        positions: np.ndarray,
        radii: np.ndarray,
        headings: np.ndarray,
        box_centres: np.ndarray,
        box_angles: np.ndarray,
        box_half_extents: np.ndarray,
        rays: np.ndarray,
        sees_agents: np.ndarray,
        sees_boxes: np.ndarray,
    ) -> None:
        """:meth:`sense` for K arenas of this many agents and boxes, written into ``rays`` (K*n, n_rays),
        ``sees_agents`` (K*n, n) and ``sees_boxes`` (K*n, B). Arena a holds agent rows ``a*n ..``, box
        rows ``a*B ..`` and the static boxes ``static_boxes[static_start[a]:static_start[a+1]]``.
        One call of :data:`marl.kernels.sense_arenas`, or :meth:`sense_numpy` arena by arena; an
        arena's numbers are those :meth:`sense` gives it alone, to the bit."""
        if self._use_compiled:
            kernels.sense_arenas(
                static_boxes, static_start, positions, radii, headings, box_centres, box_angles, box_half_extents,
                self._fan_offsets, self.ray_range, self._cos_half, self.vision_range, self.n_agents, rays, sees_agents,
                sees_boxes,
            )  # fmt: skip
            return
        n, b = self.n_agents, self.n_boxes
        for a in range(len(static_start) - 1):
            agents, boxes = slice(a * n, (a + 1) * n), slice(a * b, (a + 1) * b)
            rays[agents], sees_agents[agents], sees_boxes[agents] = self.sense_numpy(
                static_boxes[static_start[a] : static_start[a + 1]], positions[agents], radii[agents], headings[agents],
                box_centres[boxes], box_angles[boxes], box_half_extents[boxes],
            )  # fmt: skip

    def sense_numpy(
        self,
        static_boxes: np.ndarray,
        positions: np.ndarray,
        radii: np.ndarray,
        headings: np.ndarray,
        box_centres: np.ndarray,
        box_angles: np.ndarray,
        box_half_extents: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The numpy path of :meth:`sense` (always available; the reference the kernel is tested against)."""
        n, b, r = self.n_agents, self.n_boxes, self.n_rays
        nr = n * r
        # Rows: range rays, then sight lines to other agents, then to boxes; 1-D coordinate arrays.
        x = np.concatenate([positions[:, 0], box_centres[:, 0]])
        y = np.concatenate([positions[:, 1], box_centres[:, 1]])
        ox, oy = x[self._owner], y[self._owner]
        sx = x[self._target] - ox[nr:]
        sy = y[self._target] - oy[nr:]
        dist = np.hypot(sx, sy)
        scale = 1.0 / np.maximum(dist, 1e-12)  # a zero-length sight line gets direction (0, 0)
        sx *= scale
        sy *= scale
        angles = headings[self._ray_owner] + self._ray_offsets
        dx = np.concatenate([np.cos(angles), sx])
        dy = np.concatenate([np.sin(angles), sy])
        dy[:nr] *= -1.0  # angles turn from east towards north; y grows south
        inv_x = 1.0 / np.where(dx == 0.0, 1e-12, dx)
        inv_y = 1.0 / np.where(dy == 0.0, 1e-12, dy)
        hit = slab_distances(static_boxes, ox, oy, inv_x, inv_y)
        if b:
            px, py, ex, ey = box_edge_columns(box_centres, box_angles, box_half_extents)
            hit = np.minimum(hit, segment_distances(px, py, ex, ey, ox, oy, dx, dy, self._may_block))
        rays = hit[:nr]
        if r:
            # Range-finder rays also stop at other agents: the first entry into a circle; the
            # ray's own agent is never hit (its origin is inside, so the entry lies behind).
            cx = positions[:, 0:1] - ox[:nr]  # (n, n*r)
            cy = positions[:, 1:2] - oy[:nr]
            along = cx * dx[:nr] + cy * dy[:nr]
            with np.errstate(invalid="ignore"):
                t = along - np.sqrt(along * along - cx * cx - cy * cy + self._radii_sq(radii))
            rays = np.minimum(rays, np.where(t >= 0.0, t, np.inf).min(axis=0))
            rays = np.minimum(rays, self.ray_range)
        # Vision: a clear line, within range, within the cone (a target at the eye counts as seen).
        dist_pairs = dist
        seen = hit[nr:] >= dist_pairs - 1e-9
        if self.vision_range < math.inf:
            seen &= dist_pairs <= self.vision_range
        h = headings[self._sight_owner]
        along = sx * np.cos(h) - sy * np.sin(h)
        seen &= (along >= self._cos_half) | (dist_pairs <= 1e-12)
        sees_agents = np.zeros((n, n), dtype=bool)
        sees_agents[self._pair_i, self._pair_j] = seen[: self._n_pairs]
        return rays.reshape(n, r), sees_agents, seen[self._n_pairs :].reshape(n, b)

    def _radii_sq(self, radii: np.ndarray) -> np.ndarray:
        if self._radii_cache is None or not np.array_equal(self._radii_cache[0], radii):
            self._radii_cache = (np.array(radii, dtype=np.float64), (np.asarray(radii, dtype=np.float64) ** 2)[:, None])
        return self._radii_cache[1]
