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
(``fort`` in the infos; its mean over episodes is the fort rate). :func:`door_potential`
says how far the boxes are from that (for the curriculum's ``door_shaping``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from marl.geometry import inverse_directions, ray_box_distances, ray_segment_distances, rectangle_edges

#: Distances (m) from the wall's centre line of the points sight lines start and end at.
DEPTHS = (0.45, 1.0, 2.0, 4.0)
#: How far (m) along the wall, either way from the door's middle, those points reach.
SPREAD = 4.0
#: Points per depth.
ALONG = 17


def sight_lines(door, wall_thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """(starts (M, 2), ends (M, 2)) of the sight lines through ``door``'s opening that the test tries."""
    starts, ends, *_ = _lines(door, float(wall_thickness))
    return starts.copy(), ends.copy()


@lru_cache(maxsize=256)
def _lines(door, wall_thickness: float) -> tuple[np.ndarray, ...]:
    """(starts, ends, unit directions, their inverses, lengths) of :func:`sight_lines`, read-only and kept per door:
    they depend on the door and the wall alone, and the env tests its doors every step."""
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
    starts, ends = starts[keep], ends[keep]
    span = ends - starts
    length = np.hypot(span[:, 0], span[:, 1])
    directions = span / length[:, None]
    inverse = inverse_directions(directions)
    for array in (starts, ends, directions, inverse, length):
        array.flags.writeable = False
    return starts, ends, directions, inverse, length


def door_covered(door, wall_thickness: float, centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray,
                 walls: np.ndarray | None = None) -> bool:  # fmt: skip
    """True when the boxes given (centres (K, 2), angles (K,), half extents (K, 2)), with the
    ``walls`` (K', 4 rectangles; None: no walls), leave no sight line through ``door`` open."""
    if len(centres) == 0:
        return False
    starts, directions, length = _open_lines(door, float(wall_thickness), _walls_key(walls))
    if not len(starts):
        return True
    e0, e1 = rectangle_edges(np.asarray(centres, dtype=np.float64), np.asarray(angles, dtype=np.float64), np.asarray(half_extents, dtype=np.float64))
    hit = ray_segment_distances(starts, directions, e0, e1, np.inf)
    return bool((hit < length - 1e-9).all())


def _walls_key(walls) -> tuple | None:
    if walls is None or not len(walls):
        return None
    walls = np.ascontiguousarray(walls, dtype=np.float64)
    return walls.shape, walls.tobytes()


@lru_cache(maxsize=256)
def _open_lines(door, wall_thickness: float, walls_key: tuple | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts, directions, lengths) of the sight lines through ``door`` that no wall stops: only
    these are left for the boxes to stop (the walls never move, so this is kept per door and plan)."""
    starts, _, directions, inverse, length = _lines(door, wall_thickness)
    if walls_key is not None:
        shape, data = walls_key
        walls = np.frombuffer(data, dtype=np.float64).reshape(shape)
        open_ = ~(ray_box_distances(starts, directions, walls, np.inf, inverse) < length - 1e-9)
        starts, directions, length = starts[open_], directions[open_], length[open_]
    for array in (starts, directions, length):
        array.flags.writeable = False
    return starts, directions, length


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


def door_potential(room, wall_thickness: float, centres: np.ndarray, angles: np.ndarray, box_dimensions: tuple[float, float]) -> float:
    """Minus how far the boxes are from covering the room's doors: per door, the distance (m) of the
    nearest box from its :func:`covering_pose` (centre distance plus half the box's length times
    the sine of its turn away from the pose's angle), summed over doors; 0 when every door has a
    box lying in its covering pose, and 0 without a room or boxes."""
    if room is None or not len(centres):
        return 0.0
    total = 0.0
    for door in room.doors:
        pose, angle = covering_pose(door, wall_thickness, box_dimensions)
        gap = np.hypot(centres[:, 0] - pose[0], centres[:, 1] - pose[1]) + 0.5 * box_dimensions[0] * np.abs(np.sin(angles - angle))
        total += float(gap.min())
    return -total
