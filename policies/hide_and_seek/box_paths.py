"""Shortest paths round the boxes as well as the walls, on a grid finer than the floor plan.

:class:`policies.hide_and_seek.scripted.RaidingSeekers` follow the plan's cells, which know the walls only:
a plank standing between a raider and a hider stops the raider, which presses on it and never
looks round it (``tests/test_scripted.py`` sets up that scene). :class:`BoxPaths` plans on
cells of ``RESOLUTION`` metres instead, free where an agent's disc touches no wall and no box
as they stand this step, so a raider walks round a loose plank and only a shelter that leaves
no way in keeps it out.

The search is scipy's Dijkstra over the free cells, 8-connected (a diagonal step only where
both cells beside it are free, so no path cuts a corner), steps of 1 and sqrt(2) cells.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from marl.geometry import point_rectangle_distances

#: Side of a path cell, in metres: four to a plan cell, so a 1 m door keeps a lane for a 0.3 m
#: agent (its free centres lie more than ``radius + CLEARANCE`` from both door posts).
RESOLUTION = 0.25
#: Room kept between an agent's disc and a wall or box on a path (metres).
CLEARANCE = 0.02
#: How many path cells ahead a mover aims (1 m): far enough to drive straight along a lane,
#: near enough not to cut round a box's corner.
LOOKAHEAD = 4

#: Half-width, in path cells, of the window round a point searched first for its nearest reachable
#: cell: every cell outside it lies more than ``(WINDOW + 0.5) * RESOLUTION`` from the point.
WINDOW = 2
#: How many searches on one graph are kept (start cells); then they are dropped and made again.
SEARCHES_KEPT = 32

_STEPS = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]


class BoxPaths:
    """Shortest paths for an agent of ``radius`` metres over a ``height`` x ``width`` metre arena
    whose walls are ``walls`` (``x0, y0, x1, y1`` rows, as ``Arena.static_boxes``)."""

    def __init__(self, height: float, width: float, walls: np.ndarray, radius: float):
        self.shape = (int(math.ceil(height / RESOLUTION)), int(math.ceil(width / RESOLUTION)))
        rows, cols = np.indices(self.shape)
        self.centres = np.stack([(cols.ravel() + 0.5) * RESOLUTION, (rows.ravel() + 0.5) * RESOLUTION], axis=1)
        self.reach = radius + CLEARANCE
        inside = (self.centres >= self.reach).all(axis=1) & (self.centres <= np.array([width, height]) - self.reach).all(axis=1)
        walls = np.asarray(walls, dtype=np.float64).reshape(-1, 4)
        if len(walls):
            centres, half = 0.5 * (walls[:, :2] + walls[:, 2:]), 0.5 * (walls[:, 2:] - walls[:, :2])
            inside &= point_rectangle_distances(self.centres, centres, np.zeros(len(walls)), half).min(axis=1) > self.reach
        self.wall_free = inside
        self._edges = self._all_edges()
        self._graph_of: tuple[bytes, object] | None = None  # the last free cells' graph (every seeker of a step shares it)
        self._free_of: tuple[bytes, np.ndarray] | None = None  # the last box poses' free cells (boxes rest most steps)
        self._searched: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # per start cell, its search on that graph

    def _all_edges(self) -> tuple[np.ndarray, ...]:
        """Every step between grid neighbours: (from, to, the two cells beside a diagonal, length),
        sorted by (from, to), the order of a canonical CSR matrix's rows and columns."""
        h, w = self.shape
        index = np.arange(h * w).reshape(h, w)
        parts = []
        for dr, dc in _STEPS:
            r0, r1 = max(0, -dr), h - max(0, dr)
            c0, c1 = max(0, -dc), w - max(0, dc)
            src = index[r0:r1, c0:c1].ravel()
            dst = index[r0 + dr : r1 + dr, c0 + dc : c1 + dc].ravel()
            # Beside a diagonal step: the two cells it passes between (for a straight step, itself).
            side_a = index[r0 + dr : r1 + dr, c0:c1].ravel()
            side_b = index[r0:r1, c0 + dc : c1 + dc].ravel()
            parts.append((src, dst, side_a, side_b, np.full(len(src), math.hypot(dr, dc))))
        columns = [np.concatenate(column) for column in zip(*parts)]
        order = np.lexsort((columns[1], columns[0]))
        return tuple(column[order] for column in columns)

    def cell(self, point) -> int:
        """The path cell (flat index) holding ``point`` (x, y), clipped to the grid."""
        col = min(max(int(point[0] / RESOLUTION), 0), self.shape[1] - 1)
        row = min(max(int(point[1] / RESOLUTION), 0), self.shape[0] - 1)
        return row * self.shape[1] + col

    def free(self, box_positions, box_angles, box_half_extents) -> np.ndarray:
        """(cells,) bool: where an agent's centre may pass with the boxes as given (read-only: the
        array of the last poses is handed out again while the boxes stay where they were)."""
        poses = [np.asarray(a, dtype=np.float64) for a in (box_positions, box_angles, box_half_extents)]
        key = b"".join(a.tobytes() for a in poses)
        if self._free_of is not None and self._free_of[0] == key:
            return self._free_of[1]
        free = self.wall_free.copy()
        if len(poses[0]):
            free &= point_rectangle_distances(self.centres, *poses).min(axis=1) > self.reach
        free.flags.writeable = False
        self._free_of = (key, free)
        return free

    def search(self, free: np.ndarray, start) -> tuple[np.ndarray, np.ndarray]:
        """Path lengths (path cells; inf where unreachable) and predecessors from ``start`` (x, y)
        over ``free`` cells; the start's own cell counts as free (an agent pressed on a box)."""
        source = self.cell(start)
        if free[source]:  # the usual case: the graph of these free cells, built once for every search on them
            key = free.tobytes()
            if self._graph_of is None or self._graph_of[0] != key:
                self._graph_of = (key, self._graph(free))
                self._searched = {}
            if source not in self._searched:  # (a mover stays in its cell for a few steps: its search is kept)
                if len(self._searched) >= SEARCHES_KEPT:
                    self._searched.clear()
                found = dijkstra(self._graph_of[1], indices=source, return_predecessors=True)
                for array in found:
                    array.flags.writeable = False  # handed out again: nobody may change it
                self._searched[source] = found
            return self._searched[source]
        else:
            free = free.copy()
            free[source] = True
            graph = self._graph(free)
        return dijkstra(graph, indices=source, return_predecessors=True)

    def _graph(self, free: np.ndarray):
        """The steps between free cells as a canonical CSR matrix, built straight from the sorted
        edges (what ``csr_matrix((data, (row, col)))`` would give, without its sort)."""
        src, dst, side_a, side_b, length = self._edges
        keep = free[src] & free[dst] & free[side_a] & free[side_b]
        n = free.size
        indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(src[keep], minlength=n), out=indptr[1:])
        return csr_matrix((length[keep], dst[keep].astype(np.int32), indptr), shape=(n, n))

    def nearest_reachable(self, distances: np.ndarray, point) -> tuple[int, float]:
        """The reachable cell nearest ``point`` (x, y) and its distance from it in metres (inf: none)."""
        cells, gaps = self.nearest_reachable_to(distances, np.asarray(point, dtype=np.float64)[None, :])
        return int(cells[0]), float(gaps[0])

    def nearest_reachable_to(self, distances: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each of ``points`` (N, 2): the reachable cell nearest it (-1: none) and its distance in
        metres (inf: none); the first such cell in index order on a tie."""
        h, w = self.shape
        cells, gaps = np.full(len(points), -1), np.full(len(points), math.inf)
        for n, (x, y) in enumerate(points):  # first the cells round the point: near a mover, the answer is there
            row, col = min(max(int(y / RESOLUTION), 0), h - 1), min(max(int(x / RESOLUTION), 0), w - 1)
            if not (WINDOW <= row < h - WINDOW and WINDOW <= col < w - WINDOW):
                break
            window = (np.arange(row - WINDOW, row + WINDOW + 1)[:, None] * w + np.arange(col - WINDOW, col + WINDOW + 1)).ravel()
            window = window[np.isfinite(distances[window])]  # (in index order, as the whole grid's ties are broken)
            if not len(window):
                break
            near = np.hypot(self.centres[window, 0] - x, self.centres[window, 1] - y)
            k = int(np.argmin(near))
            if near[k] >= (WINDOW + 0.5) * RESOLUTION:  # a cell outside the window could be as near
                break
            cells[n], gaps[n] = window[k], near[k]
        else:
            return cells, gaps
        reachable = np.flatnonzero(np.isfinite(distances))
        if not len(reachable):
            return np.full(len(points), -1), np.full(len(points), math.inf)
        centres = self.centres[reachable]
        gaps = np.hypot(centres[None, :, 0] - points[:, None, 0], centres[None, :, 1] - points[:, None, 1])
        k = np.argmin(gaps, axis=1)
        return reachable[k], gaps[np.arange(len(points)), k]

    def aim(self, predecessors: np.ndarray, goal: int, lookahead: int = LOOKAHEAD) -> np.ndarray:
        """The point (x, y) to drive at: the centre of the path cell ``lookahead`` steps from the
        start on the way to cell ``goal`` (the goal itself when it is nearer)."""
        path = [goal]
        while predecessors[path[-1]] >= 0:
            path.append(int(predecessors[path[-1]]))
        path.reverse()  # start ... goal
        return self.centres[path[min(lookahead, len(path) - 1)]]
