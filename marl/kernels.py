"""Compiled kernels for the per-step observation work (numba, a dependency).

The numpy versions (:meth:`marl.sensing.RayFan.cast_numpy`, the warehouse's
nearest-neighbour features, :meth:`marl.sensing.Senses.sense_numpy`) are exact
but pay numpy's per-call overhead a few dozen times a step on arrays of a few
hundred numbers; these kernels do the same arithmetic in one compiled loop
each and give the same numbers (up to rounding: about 1e-12 m on the ray
distances; the vision booleans exactly):

- :data:`cast_fan`: the warehouse's range-finder fans, against the static boxes
  and the other robots; the robots through a uniform grid that each ray walks
  cell by cell, so a ray's cost follows the robots near it, not the fleet size;
- :data:`nearest_neighbours_kernel`: each robot's k nearest others, searched in
  rings of grid cells (ties to the lower index, as the numpy twin's stable sort);
- :data:`sense_arenas`: hide-and-seek's senses (range rays around each heading, lines
  of sight and vision cones to agents and boxes) for all agents of K arenas in one call
  (:data:`sense`: one arena's, through the same kernel, so one env and a batch of them
  get the same numbers).

:func:`compiled` is the one switch, and envs compile their own kernels with
it (:mod:`envs.warehouse.kernels`): where numba cannot be imported it gives
None and the numpy twins run instead, unchanged. Each kernel is self-contained
(it calls no other kernel), so numba's disk cache never keeps a stale callee.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # numba missing or broken on this platform: every caller keeps its numpy path
    njit = None


def _slab_nearest_py(boxes, start, stop, ox, oy, inv_x, inv_y):
    """Distance from (ox, oy) along a ray (given by its inverse direction) to the nearest of
    ``boxes[start:stop]`` (axis-aligned rectangles x0, y0, x1, y1), inf when it hits none: the
    slab test of :func:`marl.geometry.slab_distances`, shared by the kernels below."""
    best = math.inf
    for b in range(start, stop):
        tx0 = (boxes[b, 0] - ox) * inv_x
        tx1 = (boxes[b, 2] - ox) * inv_x
        ty0 = (boxes[b, 1] - oy) * inv_y
        ty1 = (boxes[b, 3] - oy) * inv_y
        near = max(max(min(tx0, tx1), min(ty0, ty1)), 0.0)
        far = min(max(tx0, tx1), max(ty0, ty1))
        if far >= near and near < best:
            best = near
    return best


#: Inlined into each kernel that calls it (numba), so the loops compile as before.
_slab_nearest = njit(inline="always")(_slab_nearest_py) if njit is not None else None


def _cast_fan(centres, radii, directions, inverse, boxes, n_rays, max_range, static, agents):
    """Fill ``static`` and ``agents`` (n_agents, n_rays) with the first-hit distances of every ray.

    Static boxes: every ray against every box (the slab test). Other robots: each ray walks
    the cells of a uniform grid in the order it crosses them (Amanatides & Woo) and tests
    only the robots whose disc overlaps a cell it crosses, stopping once no later cell can
    hold a nearer hit, so a ray's cost follows the robots near it, not the fleet's size.
    Every robot it can hit first lies in a crossed cell (discs are registered in every
    cell within ``pad`` of them), so the distances are the all-pairs test's, to the bit.
    """
    n_agents = centres.shape[0]
    for i in range(n_agents):
        ox = centres[i, 0]
        oy = centres[i, 1]
        for k in range(n_rays):
            m = i * n_rays + k
            best = _slab_nearest(boxes, 0, boxes.shape[0], ox, oy, inverse[m, 0], inverse[m, 1])
            static[i, k] = min(best, max_range)
    if n_rays == 0:
        return
    if n_agents < 2:
        agents[:, :] = max_range
        return
    # The grid: cells of about one robot each (never narrower than a disc), over every disc.
    x_lo = math.inf
    y_lo = math.inf
    x_hi = -math.inf
    y_hi = -math.inf
    r_max = 0.0
    for j in range(n_agents):
        r = radii[j]
        x_lo = min(x_lo, centres[j, 0] - r)
        x_hi = max(x_hi, centres[j, 0] + r)
        y_lo = min(y_lo, centres[j, 1] - r)
        y_hi = max(y_hi, centres[j, 1] + r)
        r_max = max(r_max, r)
    pad = 1e-7 * (1.0 + max(max(abs(x_lo), abs(x_hi)), max(abs(y_lo), abs(y_hi))))  # far above rounding
    x_lo -= pad
    y_lo -= pad
    x_hi += pad
    y_hi += pad
    size = max(math.sqrt((x_hi - x_lo) * (y_hi - y_lo) / n_agents), 2.0 * (r_max + pad), (max(x_hi - x_lo, y_hi - y_lo)) / n_agents)
    if size < math.inf:
        nx = int((x_hi - x_lo) / size) + 1
        ny = int((y_hi - y_lo) / size) + 1
    else:  # a centre at infinity or nan: one cell, every pair tested
        nx = ny = 1
    # Every disc (grown by pad) in every cell it overlaps, as compressed rows: cell c holds
    # members[start[c]:start[c + 1]].
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    spans = np.empty((n_agents, 4), dtype=np.int64)
    for j in range(n_agents):
        r = radii[j] + pad
        c0 = min(max(int(math.floor((centres[j, 0] - r - x_lo) / size)), 0), nx - 1)
        c1 = min(max(int(math.floor((centres[j, 0] + r - x_lo) / size)), 0), nx - 1)
        r0 = min(max(int(math.floor((centres[j, 1] - r - y_lo) / size)), 0), ny - 1)
        r1 = min(max(int(math.floor((centres[j, 1] + r - y_lo) / size)), 0), ny - 1)
        spans[j, 0], spans[j, 1], spans[j, 2], spans[j, 3] = c0, c1, r0, r1
        for row in range(r0, r1 + 1):
            for col in range(c0, c1 + 1):
                start[row * nx + col + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    members = np.empty(start[nx * ny], dtype=np.int64)
    fill = start[:-1].copy()
    for j in range(n_agents):
        for row in range(spans[j, 2], spans[j, 3] + 1):
            for col in range(spans[j, 0], spans[j, 1] + 1):
                members[fill[row * nx + col]] = j
                fill[row * nx + col] += 1
    tested = np.full(n_agents, -1, dtype=np.int64)  # the last ray that tested robot j
    for i in range(n_agents):
        ox = centres[i, 0]
        oy = centres[i, 1]
        col0 = min(max(int(math.floor((ox - x_lo) / size)), 0), nx - 1)
        row0 = min(max(int(math.floor((oy - y_lo) / size)), 0), ny - 1)
        for k in range(n_rays):
            m = i * n_rays + k
            dx = directions[m, 0]
            dy = directions[m, 1]
            col = col0
            row = row0
            if dx > 0.0:
                step_x, next_x, delta_x = 1, (x_lo + (col + 1) * size - ox) / dx, size / dx
            elif dx < 0.0:
                step_x, next_x, delta_x = -1, (x_lo + col * size - ox) / dx, -size / dx
            else:
                step_x, next_x, delta_x = 0, math.inf, math.inf
            if dy > 0.0:
                step_y, next_y, delta_y = 1, (y_lo + (row + 1) * size - oy) / dy, size / dy
            elif dy < 0.0:
                step_y, next_y, delta_y = -1, (y_lo + row * size - oy) / dy, -size / dy
            else:
                step_y, next_y, delta_y = 0, math.inf, math.inf
            best = math.inf
            for _ in range(nx + ny):  # a ray crosses at most nx + ny - 1 cells
                c = row * nx + col
                for slot in range(start[c], start[c + 1]):
                    j = members[slot]
                    if j == i or tested[j] == m:
                        continue
                    tested[j] = m
                    cx = centres[j, 0] - ox
                    cy = centres[j, 1] - oy
                    bb = cx * dx + cy * dy
                    cc = cx * cx + cy * cy - radii[j] * radii[j]
                    disc = bb * bb - cc
                    if disc < 0.0:
                        continue
                    t = 0.0 if cc <= 0.0 else bb - math.sqrt(disc)
                    if t >= 0.0 and t < best:
                        best = t
                leave = min(next_x, next_y)  # where the ray leaves this cell
                if best <= leave - pad or leave > max_range + pad:
                    break  # later cells hold no nearer hit, or lie beyond the range
                if next_x < next_y:
                    col += step_x
                    next_x += delta_x
                else:
                    row += step_y
                    next_y += delta_y
                if col < 0 or col >= nx or row < 0 or row >= ny:
                    break
            agents[i, k] = min(best, max_range)


def _nearest_neighbours(pos, k, span, out):
    """``out[i]`` = (dx, dy, 1) of robot i's k nearest others (by distance, ties to the lower index), zeros after.

    Robots are bucketed by centre in a uniform grid of about one robot a cell; robot i's
    search visits rings of cells around its own (ring r: Chebyshev distance r) and stops
    once every robot outside the rings seen is strictly farther than its k-th nearest so
    far, so the k kept are the all-pairs selection's, ties included (kept in order of
    squared distance, then index).
    """
    n = pos.shape[0]
    m = min(k, n - 1)
    out[:, :] = 0.0
    if m <= 0:
        return
    x_lo = math.inf
    y_lo = math.inf
    x_hi = -math.inf
    y_hi = -math.inf
    for j in range(n):
        x_lo = min(x_lo, pos[j, 0])
        x_hi = max(x_hi, pos[j, 0])
        y_lo = min(y_lo, pos[j, 1])
        y_hi = max(y_hi, pos[j, 1])
    pad = 1e-7 * (1.0 + max(max(abs(x_lo), abs(x_hi)), max(abs(y_lo), abs(y_hi))))
    width = x_hi - x_lo
    height = y_hi - y_lo
    size = max(math.sqrt(width * height / n), max(width, height) / n, pad)
    if size < math.inf:
        nx = int(width / size) + 1
        ny = int(height / size) + 1
    else:  # a centre at infinity or nan: one cell, every pair compared
        nx = ny = 1
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    cell = np.empty(n, dtype=np.int64)
    for j in range(n):
        col = min(max(int(math.floor((pos[j, 0] - x_lo) / size)), 0), nx - 1)
        row = min(max(int(math.floor((pos[j, 1] - y_lo) / size)), 0), ny - 1)
        cell[j] = row * nx + col
        start[cell[j] + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    members = np.empty(n, dtype=np.int64)
    fill = start[:-1].copy()
    for j in range(n):
        members[fill[cell[j]]] = j
        fill[cell[j]] += 1
    best_d = np.empty(m)
    best_j = np.empty(m, dtype=np.int64)
    for i in range(n):
        col0 = cell[i] % nx
        row0 = cell[i] // nx
        found = 0
        ring = 0
        while True:
            for row in range(max(row0 - ring, 0), min(row0 + ring, ny - 1) + 1):
                edge_row = row == row0 - ring or row == row0 + ring
                for col in range(max(col0 - ring, 0), min(col0 + ring, nx - 1) + 1):
                    if not edge_row and col != col0 - ring and col != col0 + ring:
                        continue  # inside the ring: seen already
                    c = row * nx + col
                    for slot in range(start[c], start[c + 1]):
                        j = members[slot]
                        if j == i:
                            continue
                        dx = pos[j, 0] - pos[i, 0]
                        dy = pos[j, 1] - pos[i, 1]
                        d = dx * dx + dy * dy
                        if found == m and (d > best_d[m - 1] or (d == best_d[m - 1] and j > best_j[m - 1])):
                            continue
                        at = found if found < m else m - 1  # insert (d, j) in order, dropping the last
                        while at > 0 and (best_d[at - 1] > d or (best_d[at - 1] == d and best_j[at - 1] > j)):
                            best_d[at] = best_d[at - 1]
                            best_j[at] = best_j[at - 1]
                            at -= 1
                        best_d[at] = d
                        best_j[at] = j
                        if found < m:
                            found += 1
            # Robots beyond ring r are at least r cells away in x or y.
            reach = ring * size - pad
            if found == m and reach > 0.0 and best_d[m - 1] < reach * reach:
                break
            if row0 - ring <= 0 and col0 - ring <= 0 and row0 + ring >= ny - 1 and col0 + ring >= nx - 1:
                break  # the rings cover the whole grid
            ring += 1
        for slot in range(m):
            j = best_j[slot]
            out[i, 3 * slot] = min(max((pos[j, 0] - pos[i, 0]) / span, -1.0), 1.0)
            out[i, 3 * slot + 1] = min(max((pos[j, 1] - pos[i, 1]) / span, -1.0), 1.0)
            out[i, 3 * slot + 2] = 1.0


def _sense_arenas(static_boxes, static_start, positions, radii, headings, box_centres, box_angles, box_half_extents,
                  ray_offsets, ray_range, cos_half, vision_range, n, rays, sees_agents, sees_boxes):
    """Range rays, lines of sight and vision cones of :class:`marl.sensing.Senses`, for K arenas in one call.

    Arena a holds agents ``a*n .. a*n+n-1`` (rows of ``positions``, ``radii``, ``headings``), boxes
    ``a*B .. a*B+B-1`` (rows of the box arrays; B = len(box_centres) // K) and the static boxes
    ``static_boxes[static_start[a]:static_start[a+1]]``; agents see and hit only their own
    arena's. Writes ``rays`` (K*n, R), ``sees_agents`` (K*n, n: column j is agent j of the same
    arena) and ``sees_boxes`` (K*n, B). The arithmetic is :meth:`marl.sensing.Senses.sense_numpy`'s,
    operation for operation and in the same order (no fused multiply-adds: numba's default is
    IEEE arithmetic), so the distances agree to the last bits and the booleans exactly; an
    arena's results do not depend on the others in the batch, so one arena alone gets the
    batch's numbers to the bit.
    """
    n_arenas = static_start.shape[0] - 1
    n_boxes = box_centres.shape[0] // max(n_arenas, 1)
    n_rays = ray_offsets.shape[0]
    px = np.empty(4 * n_boxes)
    py = np.empty(4 * n_boxes)
    ex = np.empty(4 * n_boxes)
    ey = np.empty(4 * n_boxes)
    for arena in range(n_arenas):
        a0 = arena * n
        b0 = arena * n_boxes
        s0 = static_start[arena]
        n_static = static_start[arena + 1] - s0
        # The movable boxes' edges as in marl.geometry.box_edge_columns: start (px, py), vector (ex, ey).
        for b in range(n_boxes):
            cx = box_centres[b0 + b, 0]
            cy = box_centres[b0 + b, 1]
            c = math.cos(box_angles[b0 + b])
            s = math.sin(box_angles[b0 + b])
            hx = box_half_extents[b0 + b, 0]
            hy = box_half_extents[b0 + b, 1]
            ux = c * hx
            uy = s * hx
            vx = -s * hy
            vy = c * hy
            e = 4 * b
            px[e], py[e], ex[e], ey[e] = cx - ux - vx, cy - uy - vy, 2 * ux, 2 * uy
            px[e + 1], py[e + 1], ex[e + 1], ey[e + 1] = cx + ux - vx, cy + uy - vy, 2 * vx, 2 * vy
            px[e + 2], py[e + 2], ex[e + 2], ey[e + 2] = cx + ux + vx, cy + uy + vy, -2 * ux, -2 * uy
            px[e + 3], py[e + 3], ex[e + 3], ey[e + 3] = cx - ux + vx, cy - uy + vy, -2 * vx, -2 * vy
        # Rows as in the twin: every agent's range rays, then its sight lines to the other agents
        # (target < n) and to the boxes (target n + b); -1 marks a range ray.
        n_lines = n_rays + (n - 1) + n_boxes
        for i in range(n):
            ox = positions[a0 + i, 0]
            oy = positions[a0 + i, 1]
            h = headings[a0 + i]
            cos_h = math.cos(h)
            sin_h = math.sin(h)
            sees_agents[a0 + i, i] = False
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
                        sx = positions[a0 + target, 0] - ox
                        sy = positions[a0 + target, 1] - oy
                    else:
                        target = n + target - (n - 1)
                        sx = box_centres[b0 + target - n, 0] - ox
                        sy = box_centres[b0 + target - n, 1] - oy
                    dist = math.hypot(sx, sy)
                    scale = 1.0 / max(dist, 1e-12)  # a zero-length sight line gets direction (0, 0)
                    dx = sx * scale
                    dy = sy * scale
                inv_x = 1.0 / (1e-12 if dx == 0.0 else dx)
                inv_y = 1.0 / (1e-12 if dy == 0.0 else dy)
                best = _slab_nearest(static_boxes, s0, s0 + n_static, ox, oy, inv_x, inv_y)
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
                        cx = positions[a0 + j, 0] - ox
                        cy = positions[a0 + j, 1] - oy
                        along = cx * dx + cy * dy
                        disc = along * along - cx * cx - cy * cy + radii[a0 + j] * radii[a0 + j]
                        if disc >= 0.0:
                            t = along - math.sqrt(disc)
                            if t >= 0.0 and t < best:
                                best = t
                    rays[a0 + i, row] = min(best, ray_range)
                    continue
                seen = best >= dist - 1e-9 and dist <= vision_range
                if seen:
                    seen = dx * cos_h - dy * sin_h >= cos_half or dist <= 1e-12
                if target < n:
                    sees_agents[a0 + i, target] = seen
                else:
                    sees_boxes[a0 + i, target - n] = seen


def _sense_one(static_boxes, positions, radii, headings, box_centres, box_angles, box_half_extents,
               ray_offsets, ray_range, cos_half, vision_range):
    """:data:`sense_arenas` for one arena: returns ``(rays (N, R), sees_agents (N, N), sees_boxes (N, B))``."""
    n, n_boxes = positions.shape[0], box_centres.shape[0]
    rays = np.empty((n, ray_offsets.shape[0]))
    sees_agents = np.zeros((n, n), dtype=np.bool_)
    sees_boxes = np.zeros((n, n_boxes), dtype=np.bool_)
    sense_arenas(static_boxes, np.array([0, static_boxes.shape[0]], dtype=np.int64), positions, radii, headings,
                 box_centres, box_angles, box_half_extents, ray_offsets, ray_range, cos_half, vision_range, n,
                 rays, sees_agents, sees_boxes)  # fmt: skip
    return rays, sees_agents, sees_boxes


def _cast_fans(centres, radii, directions, inverse, boxes, n_rays, max_range, group, static, agents):
    """:func:`_cast_fan` for each arena of ``group`` agents (rows ``k * group ..``) in turn: agents
    see only their own arena's agents; the arenas share ``boxes`` and the fan of one arena."""
    for start in range(0, centres.shape[0], group):
        stop = start + group
        _cast_fan_one(centres[start:stop], radii[start:stop], directions, inverse, boxes, n_rays, max_range,
                      static[start:stop], agents[start:stop])  # fmt: skip


def _nearest_neighbours_groups(pos, k, span, group, out):
    """:func:`_nearest_neighbours` for each arena of ``group`` agents (rows ``k * group ..``) in turn."""
    for start in range(0, pos.shape[0], group):
        _nearest_neighbours_one(pos[start : start + group], k, span, out[start : start + group])


#: The one-arena kernels as the grouped ones call them (same file, so numba's cache sees changes).
_cast_fan_one = njit(_cast_fan) if njit is not None else None
_nearest_neighbours_one = njit(_nearest_neighbours) if njit is not None else None


def compiled(kernel):
    """``kernel`` compiled by numba (cached on disk), or None without numba."""
    return njit(cache=True, nogil=True)(kernel) if njit is not None else None


#: The compiled kernels, or None without numba.
cast_fan = compiled(_cast_fan)
nearest_neighbours_kernel = compiled(_nearest_neighbours)
sense_arenas = compiled(_sense_arenas)
#: Ray fans and nearest neighbours of K arenas of ``group`` agents in one call (the warehouse fleet).
cast_fans = compiled(_cast_fans)
nearest_neighbours_groups = compiled(_nearest_neighbours_groups)
#: Hide-and-seek's senses of one arena through :data:`sense_arenas` (None without numba).
sense = _sense_one if sense_arenas is not None else None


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
