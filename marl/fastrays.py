"""A compiled kernel for :class:`marl.arena.RayFan`, used when numba is installed (the ``fast`` extra).

The numpy ray casts are exact but pay numpy's per-call overhead about thirty
times a step on arrays of a few hundred numbers; this kernel does the same
slab and circle tests in one compiled loop. It computes the same distances
(up to floating-point rounding), so it is a drop-in; without numba the numpy
path runs unchanged.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # the optional accelerator is absent: RayFan keeps its numpy path
    njit = None


def _cast_fan(centres, radii, directions, inverse, boxes, n_rays, max_range, static, agents):
    """Fill ``static`` and ``agents`` (n_agents, n_rays) with the first-hit distances of every ray."""
    n_agents = centres.shape[0]
    for i in range(n_agents):
        ox = centres[i, 0]
        oy = centres[i, 1]
        for k in range(n_rays):
            m = i * n_rays + k
            dx = directions[m, 0]
            dy = directions[m, 1]
            ix = inverse[m, 0]
            iy = inverse[m, 1]
            best = math.inf
            for b in range(boxes.shape[0]):
                tx0 = (boxes[b, 0] - ox) * ix
                tx1 = (boxes[b, 2] - ox) * ix
                ty0 = (boxes[b, 1] - oy) * iy
                ty1 = (boxes[b, 3] - oy) * iy
                near = max(max(min(tx0, tx1), min(ty0, ty1)), 0.0)
                far = min(max(tx0, tx1), max(ty0, ty1))
                if far >= near and near < best:
                    best = near
            static[i, k] = min(best, max_range)
            best = math.inf
            for j in range(n_agents):
                if j == i:
                    continue
                cx = centres[j, 0] - ox
                cy = centres[j, 1] - oy
                bb = cx * dx + cy * dy
                c = cx * cx + cy * cy - radii[j] * radii[j]
                disc = bb * bb - c
                if disc < 0.0:
                    continue
                t = 0.0 if c <= 0.0 else bb - math.sqrt(disc)
                if t >= 0.0 and t < best:
                    best = t
            agents[i, k] = min(best, max_range)


#: The compiled kernel, or None without numba.
cast_fan = njit(cache=True, nogil=True)(_cast_fan) if njit is not None else None


def available() -> bool:
    return cast_fan is not None


def cast(centres: np.ndarray, radii: np.ndarray, directions: np.ndarray, inverse: np.ndarray, boxes: np.ndarray, n_rays: int, max_range: float):
    """(n_agents, n_rays) static and agent distances through the compiled kernel."""
    n = centres.shape[0]
    static = np.empty((n, n_rays))
    agents = np.empty((n, n_rays))
    cast_fan(np.ascontiguousarray(centres, dtype=np.float64), np.ascontiguousarray(radii, dtype=np.float64), directions, inverse, boxes, n_rays, float(max_range), static, agents)
    return static, agents
