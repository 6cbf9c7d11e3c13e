"""The fort test of hide-and-seek: does a box the hiders locked close every door of their room to sight?

A door (:class:`envs.hide_and_seek.layouts.Door`) is a 1 m gap in a wall line. It is
*covered* when no sight line through it is left open: every segment from a point outside
the door to a point inside that crosses the opening (between the jambs) is stopped by a
wall or by one of the given boxes (hider-locked ones, in :func:`is_fort`). The segments
run between two fans of points, :data:`DEPTHS` metres out from the wall on either side
and up to :data:`SPREAD` metres along it, so sight lines as slanted as 76 degrees from
the wall's normal are tried. A plank lying across the door against the wall (inside or
out) covers it; one that leaves a gap at a jamb, stands a hand's breadth off the wall,
or is turned end-on does not. The room is a *fort* when every one of its doors is
covered; the env records whether it was one at the end of the preparation phase
(``fort`` in the infos; its mean over episodes is the fort rate).
"""

from __future__ import annotations

import numpy as np

from marl.geometry import ray_box_distances, ray_segment_distances, rectangle_edges

#: Distances (m) from the wall's centre line of the points sight lines start and end at.
DEPTHS = (0.45, 1.0, 2.0, 4.0)
#: How far (m) along the wall, either way from the door's middle, those points reach.
SPREAD = 4.0
#: Points per depth.
ALONG = 17


def sight_lines(door, wall_thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """(starts (M, 2), ends (M, 2)) of the sight lines through ``door``'s opening that the test tries."""
    a, b, normal = door.opening(wall_thickness)
    centre_line = 0.5 * (a + b) - normal * 0.5 * min(wall_thickness, 1.0)
    along = (b - a) / np.linalg.norm(b - a)
    offsets = np.linspace(-SPREAD, SPREAD, ALONG)
    fan = np.array([d * normal + s * along for d in DEPTHS for s in offsets])
    inside, outside = centre_line + fan, centre_line - fan
    starts = np.repeat(outside, len(inside), axis=0)
    ends = np.tile(inside, (len(outside), 1))
    # Keep the segments that cross the wall's centre line within the opening.
    o_n, i_n = (starts - centre_line) @ normal, (ends - centre_line) @ normal
    t = o_n / (o_n - i_n)
    crossing = starts + t[:, None] * (ends - starts)
    s = (crossing - centre_line) @ along
    keep = np.abs(s) < 0.5 * np.linalg.norm(b - a)
    return starts[keep], ends[keep]


def door_covered(door, wall_thickness: float, centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray,
                 walls: np.ndarray | None = None) -> bool:  # fmt: skip
    """True when the boxes given (centres (K, 2), angles (K,), half extents (K, 2)), with the
    ``walls`` (K', 4 rectangles; None: no walls), leave no sight line through ``door`` open."""
    if len(centres) == 0:
        return False
    starts, ends = sight_lines(door, wall_thickness)
    span = ends - starts
    length = np.hypot(span[:, 0], span[:, 1])
    directions = span / length[:, None]
    e0, e1 = rectangle_edges(np.asarray(centres, dtype=np.float64), np.asarray(angles, dtype=np.float64), np.asarray(half_extents, dtype=np.float64))
    hit = ray_segment_distances(starts, directions, e0, e1, np.inf)
    if walls is not None and len(walls):
        hit = np.minimum(hit, ray_box_distances(starts, directions, np.asarray(walls, dtype=np.float64), np.inf))
    return bool((hit < length - 1e-9).all())


def is_fort(room, wall_thickness: float, centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray,
            hider_locked: np.ndarray, walls: np.ndarray | None = None) -> bool:  # fmt: skip
    """True when every door of ``room`` is covered by boxes with ``hider_locked`` True; False without a room."""
    if room is None or not room.doors:
        return False
    mask = np.asarray(hider_locked, dtype=bool)
    c, a, h = np.asarray(centres)[mask], np.asarray(angles)[mask], np.asarray(half_extents)[mask]
    return all(door_covered(door, wall_thickness, c, a, h, walls) for door in room.doors)


def covering_pose(door, wall_thickness: float, box_dimensions: tuple[float, float], gap: float = 0.02) -> tuple[np.ndarray, float]:
    """Centre and angle of a box lying across ``door`` inside the room, ``gap`` metres from the wall.

    Its long side runs along the wall line (the curriculum's start and the scripted fort-builders' target).
    """
    a, b, normal = door.opening(wall_thickness)
    length, width = box_dimensions
    centre = 0.5 * (a + b) + normal * (0.5 * width + gap)
    angle = 0.5 * np.pi if abs(b[1] - a[1]) > abs(b[0] - a[0]) else 0.0  # the long side along the opening
    return centre, angle
