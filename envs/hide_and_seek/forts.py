"""The fort test of hide-and-seek: is every door of the hiders' room covered by a box the hiders locked?

A door (:class:`envs.hide_and_seek.layouts.Door`) is a 1 m gap in a wall line. It is
*covered* when every point of its opening, on the wall's centre line and reaching
:data:`OVERLAP` past each jamb, lies within ``t/2 + TOLERANCE`` of a hider-locked box
(``t``: the wall thickness): a plank lying across the door against the wall (inside or
out), or a box plugging the doorway. A box turned end-on, one that leaves a gap at a jamb,
or one further than :data:`TOLERANCE` from the wall does not cover it. The room is a
*fort* when every one of its doors is covered; the env records whether it was one at the
end of the preparation phase (``fort`` in the infos; its mean over episodes is the fort rate).
"""

from __future__ import annotations

import numpy as np

from marl.geometry import point_rectangle_distances

#: How far past each jamb (m) the opening must be covered, so that no sight line slips past a plank's end.
OVERLAP = 0.1
#: The largest gap (m) between a covering box and the wall's face.
TOLERANCE = 0.15
#: Points tested along each opening.
SAMPLES = 13


def door_samples(door, wall_thickness: float) -> np.ndarray:
    """(SAMPLES, 2) points along the door's opening on the wall's centre line, OVERLAP past each jamb."""
    a, b, normal = door.opening(wall_thickness)
    centre_shift = -normal * 0.5 * min(wall_thickness, 1.0)  # from the room-side face back to the centre line
    a, b = a + centre_shift, b + centre_shift
    along = (b - a) / np.linalg.norm(b - a)
    t = np.linspace(-OVERLAP, np.linalg.norm(b - a) + OVERLAP, SAMPLES)
    return a[None, :] + t[:, None] * along[None, :]


def door_covered(door, wall_thickness: float, centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray) -> bool:
    """True when the boxes given (centres (K, 2), angles (K,), half extents (K, 2)) cover ``door``."""
    if len(centres) == 0:
        return False
    points = door_samples(door, wall_thickness)
    distance = point_rectangle_distances(points, np.asarray(centres, dtype=np.float64), np.asarray(angles, dtype=np.float64), np.asarray(half_extents, dtype=np.float64))
    reach = 0.5 * min(wall_thickness, 1.0) + TOLERANCE
    return bool((distance.min(axis=1) <= reach).all())


def is_fort(room, wall_thickness: float, centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray, hider_locked: np.ndarray) -> bool:
    """True when every door of ``room`` is covered by boxes with ``hider_locked`` True; False without a room."""
    if room is None or not room.doors:
        return False
    mask = np.asarray(hider_locked, dtype=bool)
    c, a, h = np.asarray(centres)[mask], np.asarray(angles)[mask], np.asarray(half_extents)[mask]
    return all(door_covered(door, wall_thickness, c, a, h) for door in room.doors)


def covering_pose(door, wall_thickness: float, box_dimensions: tuple[float, float], gap: float = 0.02) -> tuple[np.ndarray, float]:
    """Centre and angle of a box lying across ``door`` inside the room, ``gap`` metres from the wall.

    Its long side runs along the wall line (the curriculum's start and the scripted fort-builders' target).
    """
    a, b, normal = door.opening(wall_thickness)
    length, width = box_dimensions
    centre = 0.5 * (a + b) + normal * (0.5 * width + gap)
    angle = 0.5 * np.pi if abs(b[1] - a[1]) > abs(b[0] - a[0]) else 0.0  # the long side along the opening
    return centre, angle
