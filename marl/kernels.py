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


def _sense(static_boxes, positions, radii, headings, box_centres, box_angles, box_half_extents,
           ray_offsets, ray_range, cos_half, vision_range):
    """Range rays, lines of sight and vision cones of :class:`marl.sensing.Senses`, in one loop.

    The arithmetic is :meth:`marl.sensing.Senses.sense_numpy`'s, operation for operation
    and in the same order (no fused multiply-adds: numba's default is IEEE arithmetic), so
    the distances agree to the last bits and the booleans exactly. Returns ``(rays (N, R),
    sees_agents (N, N), sees_boxes (N, B))``.
    """
    n = positions.shape[0]
    n_boxes = box_centres.shape[0]
    n_rays = ray_offsets.shape[0]
    n_static = static_boxes.shape[0]
    # The movable boxes' edges as in marl.geometry.box_edge_columns: start (px, py), vector (ex, ey).
    px = np.empty(4 * n_boxes)
    py = np.empty(4 * n_boxes)
    ex = np.empty(4 * n_boxes)
    ey = np.empty(4 * n_boxes)
    for b in range(n_boxes):
        cx = box_centres[b, 0]
        cy = box_centres[b, 1]
        c = math.cos(box_angles[b])
        s = math.sin(box_angles[b])
        hx = box_half_extents[b, 0]
        hy = box_half_extents[b, 1]
        ux = c * hx
        uy = s * hx
        vx = -s * hy
        vy = c * hy
        e = 4 * b
        px[e], py[e], ex[e], ey[e] = cx - ux - vx, cy - uy - vy, 2 * ux, 2 * uy
        px[e + 1], py[e + 1], ex[e + 1], ey[e + 1] = cx + ux - vx, cy + uy - vy, 2 * vx, 2 * vy
        px[e + 2], py[e + 2], ex[e + 2], ey[e + 2] = cx + ux + vx, cy + uy + vy, -2 * ux, -2 * uy
        px[e + 3], py[e + 3], ex[e + 3], ey[e + 3] = cx - ux + vx, cy - uy + vy, -2 * vx, -2 * vy
    rays = np.empty((n, n_rays))
    sees_agents = np.zeros((n, n), dtype=np.bool_)
    sees_boxes = np.zeros((n, n_boxes), dtype=np.bool_)
    # Rows as in the twin: every agent's range rays, then its sight lines to the other agents
    # (target < n) and to the boxes (target n + b); -1 marks a range ray.
    n_lines = n_rays + (n - 1) + n_boxes
    for i in range(n):
        ox = positions[i, 0]
        oy = positions[i, 1]
        h = headings[i]
        cos_h = math.cos(h)
        sin_h = math.sin(h)
        for row in range(n_lines):
            if row < n_rays:
                target = -1
                angle = h + ray_offsets[row]
                dx = math.cos(angle)
                dy = -math.sin(angle)
                dist = 0.0
            else:
                target = row - n_rays
                if target < n - 1:
                    if target >= i:
                        target += 1  # the pairs skip the agent itself
                    sx = positions[target, 0] - ox
                    sy = positions[target, 1] - oy
                else:
                    target = n + target - (n - 1)
                    sx = box_centres[target - n, 0] - ox
                    sy = box_centres[target - n, 1] - oy
                dist = math.hypot(sx, sy)
                scale = 1.0 / max(dist, 1e-12)  # a zero-length sight line gets direction (0, 0)
                dx = sx * scale
                dy = sy * scale
            inv_x = 1.0 / (1e-12 if dx == 0.0 else dx)
            inv_y = 1.0 / (1e-12 if dy == 0.0 else dy)
            best = math.inf
            for k in range(n_static):  # the slab test of marl.geometry.slab_distances
                tx0 = (static_boxes[k, 0] - ox) * inv_x
                tx1 = (static_boxes[k, 2] - ox) * inv_x
                ty0 = (static_boxes[k, 1] - oy) * inv_y
                ty1 = (static_boxes[k, 3] - oy) * inv_y
                near = max(max(min(tx0, tx1), min(ty0, ty1)), 0.0)
                far = min(max(tx0, tx1), max(ty0, ty1))
                if far >= near and near < best:
                    best = near
            own_box = target - n  # a sight line to box b is not stopped by b's own edges
            for e in range(4 * n_boxes):  # the ray-segment test of marl.geometry.segment_distances
                if e // 4 == own_box:
                    continue
                denom = dx * ey[e] - dy * ex[e]
                if denom == 0.0:
                    continue  # parallel: numpy's inf or nan, a miss either way
                inv = 1.0 / denom
                wx = px[e] - ox
                wy = py[e] - oy
                t = (wx * ey[e] - wy * ex[e]) * inv
                u = (wx * dy - wy * dx) * inv
                if t >= 0.0 and u >= 0.0 and u <= 1.0 and t < best:
                    best = t
            if target < 0:
                # Range rays also stop at other agents' circles (the own circle's entry lies behind).
                for j in range(n):
                    cx = positions[j, 0] - ox
                    cy = positions[j, 1] - oy
                    along = cx * dx + cy * dy
                    disc = along * along - cx * cx - cy * cy + radii[j] * radii[j]
                    if disc >= 0.0:
                        t = along - math.sqrt(disc)
                        if t >= 0.0 and t < best:
                            best = t
                rays[i, row] = min(best, ray_range)
                continue
            seen = best >= dist - 1e-9 and dist <= vision_range
            if seen:
                seen = dx * cos_h - dy * sin_h >= cos_half or dist <= 1e-12
            if target < n:
                sees_agents[i, target] = seen
            else:
                sees_boxes[i, target - n] = seen
    return rays, sees_agents, sees_boxes


def compiled(kernel):
    """``kernel`` compiled by numba (cached on disk), or None without numba."""
    return njit(cache=True, nogil=True)(kernel) if njit is not None else None


#: The compiled kernels, or None without numba.
cast_fan = compiled(_cast_fan)
nearest_neighbours_kernel = compiled(_nearest_neighbours)
sense = compiled(_sense)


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
