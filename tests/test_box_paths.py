"""The raiders' fine-grid paths round walls and boxes (policies/hide_and_seek/box_paths.py)."""

import math

import numpy as np

from envs import hide_and_seek_v1
from policies.hide_and_seek.box_paths import RESOLUTION, BoxPaths
from policies.hide_and_seek.plank_handling import door_poses


def quadrant():
    env = hide_and_seek_v1.parallel_env()
    env.reset(seed=0)
    paths = BoxPaths(env.plan.height, env.plan.width, env.arena.static_boxes, env.config.agent_radius)
    return env, paths


def test_the_door_keeps_a_lane_and_the_walls_none():
    """The quadrant's door (in the room's east wall, the 0.3 m wall along x = 5.5, row 2: y 2-3)
    is 1 m wide: an agent of 0.3 m gets through it, and nowhere else through that wall."""
    env, paths = quadrant()
    free = paths.free(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))
    wall_line = np.abs(paths.centres[:, 0] - (5.5 + 0.5 * RESOLUTION)) < 1e-9  # path cells on the wall's centre line
    crossing = paths.centres[wall_line & free & (paths.centres[:, 1] < 5.0)]
    assert len(crossing) and (crossing[:, 1] > 2.0).all() and (crossing[:, 1] < 3.0).all()
    distances, _ = paths.search(free, (8.5, 2.5))
    inside, _ = paths.nearest_reachable(distances, (1.5, 1.5))
    # The way in runs through the door: longer than the straight line, shorter than 1.5 times it.
    assert math.hypot(7.0, 1.0) / RESOLUTION < distances[inside] < 1.5 * math.hypot(7.0, 1.0) / RESOLUTION


def test_a_plank_across_the_door_closes_the_room_and_one_aside_does_not():
    """A plank in its covering pose (flat on the room's side of the door, as the fort builders lock
    it) leaves no way in; the same plank lying in the middle of the room leaves the door open."""
    env, paths = quadrant()
    half = env.box_half_extents[:1]
    pose = door_poses(env.room.doors[0], env.config.wall_thickness, 2.0 * half[0])["cover"]
    covering = paths.free(pose[None], np.array([math.pi / 2]), half)
    distances, _ = paths.search(covering, (8.5, 2.5))
    assert not np.isfinite(distances[paths.cell((1.5, 1.5))])
    aside = paths.free(np.array([[2.5, 3.5]]), np.array([0.0]), half)
    distances, predecessors = paths.search(aside, (8.5, 2.5))
    assert np.isfinite(distances[paths.cell((1.5, 1.5))])
    # The first aim from outside points west, towards the door.
    aim = paths.aim(predecessors, paths.cell((1.5, 1.5)))
    assert aim[0] < 8.5 and abs(aim[1] - 2.5) < 1.0
