"""Pure geometry for the arena's senses and drawings: numpy functions of arrays, no Pymunk.

Rays against axis-aligned boxes (the one slab test, :func:`slab_distances`), against
circles and against segments (:func:`segment_distances`); rotated rectangles (corners,
edges, point distances); line of sight and vision cones. Conventions: the world's x grows
east and y grows *south* (screen coordinates, as in the floor plans), and a heading angle
turns from east towards north on the page, so its unit vector is ``(cos a, -sin a)``.
The functions are batched: M rays or pairs at once, K obstacles at once.
"""

from __future__ import annotations

import math

import numpy as np

# --- rays against boxes, circles and segments -------------------------------------------------


def inverse_directions(directions: np.ndarray) -> np.ndarray:
    """1 / direction per component, with exact zeros nudged so the slab test needs no special case."""
    return 1.0 / np.where(np.abs(directions) < 1e-12, 1e-12, directions)


def ray_box_distances(
    origins: np.ndarray,
    directions: np.ndarray,
    boxes: np.ndarray,
    max_range: float,
    inverse: np.ndarray | None = None,
) -> np.ndarray:
    """Distance along each ray to the nearest axis-aligned box (slab method), capped at ``max_range``.

    ``boxes`` is (K, 4) ``x0, y0, x1, y1``; ``inverse`` may pass precomputed
    :func:`inverse_directions`. A ray starting inside a box reports 0.
    """
    inv = inverse_directions(directions) if inverse is None else inverse
    hits = slab_distances(boxes, origins[:, 0], origins[:, 1], inv[:, 0], inv[:, 1])
    return np.minimum(hits, max_range)


def ray_circle_distances(
    origins: np.ndarray,
    directions: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    max_range: float,
    skip: np.ndarray | None = None,
) -> np.ndarray:
    """Distance along each ray to the nearest circle it enters, capped at ``max_range``.

    ``skip`` is an optional (M, N) mask of ray-circle pairs to ignore.
    """
    ocx = centres[None, :, 0] - origins[:, 0:1]  # (M, N)
    ocy = centres[None, :, 1] - origins[:, 1:2]
    b = ocx * directions[:, 0:1] + ocy * directions[:, 1:2]
    c = ocx * ocx + ocy * ocy - np.asarray(radii)[None, :] ** 2
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(c <= 0.0, 0.0, b - root)  # origin inside the circle -> 0
    miss = (disc < 0.0) | (t < 0.0)
    if skip is not None:
        miss |= skip
    t[miss] = np.inf
    return np.minimum(t.min(axis=1), max_range)


def slab_distances(boxes: np.ndarray, ox, oy, inv_x, inv_y) -> np.ndarray:
    """(M,) distance along each ray to the nearest axis-aligned box (slab method), inf where it meets none.

    THE slab test of the library: :func:`ray_box_distances`, :class:`marl.sensing.Senses` and
    the drawing code all call it. ``boxes`` is (K, 4) ``x0, y0, x1, y1``; ``ox, oy`` the (M,)
    ray origins; arrays are laid out (K, M) so the reduction runs along the fast axis. A ray
    starting inside a box reports 0.

    ``inv_x``, ``inv_y`` come from :func:`inverse_directions` (no exact zeros).
    """
    tx0 = (boxes[:, 0:1] - ox) * inv_x
    tx1 = (boxes[:, 2:3] - ox) * inv_x
    ty0 = (boxes[:, 1:2] - oy) * inv_y
    ty1 = (boxes[:, 3:4] - oy) * inv_y
    near = np.maximum(np.maximum(np.minimum(tx0, tx1), np.minimum(ty0, ty1)), 0.0)
    far = np.minimum(np.maximum(tx0, tx1), np.maximum(ty0, ty1))
    return np.where(far >= near, near, np.inf).min(axis=0, initial=np.inf)  # no boxes: inf


def segment_distances(sx, sy, ex, ey, ox, oy, dx, dy, mask=None) -> np.ndarray:
    """(M,) distance along each ray to the nearest of K segments ``s + u e``.

    (K, 1) segment and (M,) ray arrays broadcast to a (K, M) layout; parallel
    pairs miss; ``mask`` (K, M), where given, is False for pairs to ignore.
    """
    wx = sx - ox
    wy = sy - oy
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / (dx * ey - dy * ex)
        t = (wx * ey - wy * ex) * inv
        u = (wx * dy - wy * dx) * inv
    hit = (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    if mask is not None:
        hit &= mask
    return np.where(hit, t, np.inf).min(axis=0)


# --- rotated rectangles, line of sight and vision cones ----------------------------------------


#: Corners of the unit square in the order they are joined into edges.
_UNIT_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
_NEXT_CORNER = np.array([1, 2, 3, 0])
#: Edge k of a rectangle (corner k to k+1) as multiples of its half axes u (row 0) and v (row 1).
_EDGE_UV = np.array([[2.0, 0.0, -2.0, 0.0], [0.0, 2.0, 0.0, -2.0]])


def heading_vectors(headings: np.ndarray) -> np.ndarray:
    """Unit vectors (N, 2) of headings in radians, measured from east towards north on the page.

    The world's y grows south, so the vector of angle ``a`` is ``(cos a, -sin a)``
    (the convention :class:`RayFan` uses too).
    """
    headings = np.asarray(headings, dtype=np.float64)
    return np.stack([np.cos(headings), -np.sin(headings)], axis=-1)


def rectangle_corners(centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
    """(K, 4, 2) world corners of K rectangles rotated by Pymunk body ``angles``."""
    local = _UNIT_CORNERS[None, :, :] * np.asarray(half_extents, dtype=np.float64)[:, None, :]
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    x = local[..., 0] * c - local[..., 1] * s + centres[:, None, 0]
    y = local[..., 0] * s + local[..., 1] * c + centres[:, None, 1]
    return np.stack([x, y], axis=-1)


def rectangle_edges(
    centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The 4K edges of K rotated rectangles as (4K, 2) starts and ends; edges 4k..4k+3 belong to box k."""
    corners = rectangle_corners(centres, angles, half_extents)
    return corners.reshape(-1, 2), corners[:, _NEXT_CORNER].reshape(-1, 2)


def point_rectangle_distances(
    points: np.ndarray, centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray
) -> np.ndarray:
    """(P, K) distance from each point to each rotated rectangle's boundary (0 inside)."""
    dx = points[:, None, 0] - centres[None, :, 0]
    dy = points[:, None, 1] - centres[None, :, 1]
    c, s = np.cos(angles)[None, :], np.sin(angles)[None, :]
    qx = np.abs(dx * c + dy * s) - half_extents[None, :, 0]  # into each box's own frame
    qy = np.abs(-dx * s + dy * c) - half_extents[None, :, 1]
    return np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))


def ray_segment_distances(
    origins: np.ndarray,
    directions: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    max_range: float | np.ndarray,
    skip: np.ndarray | None = None,
) -> np.ndarray:
    """Distance along each of M rays to the nearest of K segments it crosses, capped at ``max_range``.

    Vectorised over all (M, K) ray-segment pairs; ``skip`` is an optional (M, K)
    mask of pairs to ignore. A ray parallel to a segment never hits it (:func:`segment_distances`).
    """
    if len(starts) == 0:
        return np.minimum(np.full(len(origins), np.inf), max_range)
    edge = ends - starts
    mask = None if skip is None else ~np.asarray(skip, dtype=bool).T
    hits = segment_distances(
        starts[:, 0:1], starts[:, 1:2], edge[:, 0:1], edge[:, 1:2],
        origins[:, 0], origins[:, 1], directions[:, 0], directions[:, 1], mask,
    )  # fmt: skip
    return np.minimum(hits, max_range)


def line_of_sight(
    origins: np.ndarray,
    targets: np.ndarray,
    static_boxes: np.ndarray,
    starts: np.ndarray | None = None,
    ends: np.ndarray | None = None,
    skip: np.ndarray | None = None,
) -> np.ndarray:
    """(M,) True where the segment origin -> target crosses no static box and no segment.

    ``starts``/``ends`` are extra occluding segments (e.g. :func:`rectangle_edges`
    of movable boxes); ``skip`` (M, K) ignores some of them per pair (the target's own edges).
    """
    delta = targets - origins
    dist = np.hypot(delta[:, 0], delta[:, 1])
    safe = np.where(dist > 1e-12, dist, 1.0)[:, None]
    directions = np.where(dist[:, None] > 1e-12, delta / safe, np.array([1.0, 0.0]))
    blocked = ray_box_distances(origins, directions, static_boxes, np.inf)
    if starts is not None and len(starts):
        blocked = np.minimum(blocked, ray_segment_distances(origins, directions, starts, ends, np.inf, skip))
    return blocked >= dist - 1e-9


def in_cone(
    origins: np.ndarray, headings: np.ndarray, targets: np.ndarray, half_angle: float, max_range: float = math.inf
) -> np.ndarray:
    """(M,) True where each target lies within ``half_angle`` of its origin's heading and within range."""
    delta = targets - origins
    dist = np.hypot(delta[:, 0], delta[:, 1])
    forward = heading_vectors(headings)
    along = np.einsum("ij,ij->i", delta, forward)
    return ((along >= math.cos(half_angle) * dist) | (dist < 1e-12)) & (dist <= max_range)


def box_edge_columns(centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray):
    """Edges of rotated rectangles as four (4B, 1) columns: start x, start y, edge vector x, y.

    With a box's half axes u = hx (cos a, sin a) and v = hy (-sin a, cos a),
    corner k is ``c + su_k u + sv_k v`` (the :data:`_UNIT_CORNERS` signs) and
    edge k runs from corner k along +2u, +2v, -2u, -2v. For the few boxes of
    an env, plain Python floats beat numpy's per-call overhead on 8-element arrays.
    """
    if len(centres) > 8:
        c, s = np.cos(angles), np.sin(angles)
        hx, hy = half_extents[:, 0], half_extents[:, 1]
        ax = np.stack([c * hx, -s * hy], axis=1)  # x components of u and v
        ay = np.stack([s * hx, c * hy], axis=1)
        px = (ax @ _UNIT_CORNERS.T + centres[:, 0:1]).reshape(-1, 1)
        py = (ay @ _UNIT_CORNERS.T + centres[:, 1:2]).reshape(-1, 1)
        return px, py, (ax @ _EDGE_UV).reshape(-1, 1), (ay @ _EDGE_UV).reshape(-1, 1)
    rows = []
    for (cx, cy), a, (hx, hy) in zip(centres.tolist(), angles.tolist(), half_extents.tolist()):
        c, s = math.cos(a), math.sin(a)
        ux, uy, vx, vy = c * hx, s * hx, -s * hy, c * hy
        rows += (
            (cx - ux - vx, cy - uy - vy, 2 * ux, 2 * uy),
            (cx + ux - vx, cy + uy - vy, 2 * vx, 2 * vy),
            (cx + ux + vx, cy + uy + vy, -2 * ux, -2 * uy),
            (cx - ux + vx, cy - uy + vy, -2 * vx, -2 * vy),
        )
    edges = np.array(rows, dtype=np.float64).reshape(-1, 4)
    return edges[:, 0:1], edges[:, 1:2], edges[:, 2:3], edges[:, 3:4]
