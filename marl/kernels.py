"""Compiled kernels for the per-step observation work (numba, a dependency).

The numpy versions (:meth:`marl.sensing.RayFan.cast_numpy`, the warehouse's
nearest-neighbour features) are exact but pay numpy's per-call overhead a few
dozen times a step on arrays of a few hundred numbers; these kernels do the
same arithmetic in one compiled loop each and give the same numbers (up to
rounding: about 1e-12 m on the ray distances).

:func:`compiled` is the one switch, and envs compile their own kernels with
it (:mod:`envs.warehouse.kernels`): where numba cannot be imported it gives
None and the numpy twins run instead, unchanged.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # numba missing or broken on this platform: every caller keeps its numpy path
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


def _nearest_neighbours(pos, k, span, out):
    """``out[i]`` = (dx, dy, 1) of robot i's k nearest others (by distance, ties to the lower index), zeros after."""
    n = pos.shape[0]
    m = min(k, n - 1)
    taken = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        out[i, :] = 0.0
        taken[:] = False
        taken[i] = True
        for slot in range(m):
            best_j = -1
            best_d = math.inf
            for j in range(n):
                if taken[j]:
                    continue
                dx = pos[j, 0] - pos[i, 0]
                dy = pos[j, 1] - pos[i, 1]
                d = dx * dx + dy * dy
                if d < best_d:
                    best_d = d
                    best_j = j
            taken[best_j] = True
            out[i, 3 * slot] = min(max((pos[best_j, 0] - pos[i, 0]) / span, -1.0), 1.0)
            out[i, 3 * slot + 1] = min(max((pos[best_j, 1] - pos[i, 1]) / span, -1.0), 1.0)
            out[i, 3 * slot + 2] = 1.0


def compiled(kernel):
    """``kernel`` compiled by numba (cached on disk), or None without numba."""
    return njit(cache=True, nogil=True)(kernel) if njit is not None else None


#: The compiled kernels, or None without numba.
cast_fan = compiled(_cast_fan)
nearest_neighbours_kernel = compiled(_nearest_neighbours)


def available() -> bool:
    return cast_fan is not None


def nearest_neighbours(pos: np.ndarray, k: int, span: float) -> np.ndarray:
    """(N, 3k) nearest-neighbour features through the compiled kernel."""
    out = np.empty((pos.shape[0], 3 * k))
    nearest_neighbours_kernel(np.ascontiguousarray(pos, dtype=np.float64), k, float(span), out)
    return out


def cast_rays(centres: np.ndarray, radii: np.ndarray, directions: np.ndarray, inverse: np.ndarray, boxes: np.ndarray, n_rays: int, max_range: float):
    """(n_agents, n_rays) static and agent distances through the compiled kernel."""
    n = centres.shape[0]
    static = np.empty((n, n_rays))
    agents = np.empty((n, n_rays))
    cast_fan(np.ascontiguousarray(centres, dtype=np.float64), np.ascontiguousarray(radii, dtype=np.float64), directions, inverse, boxes, n_rays, float(max_range), static, agents)
    return static, agents
