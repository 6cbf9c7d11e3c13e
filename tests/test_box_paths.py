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


def test_the_shortcuts_give_what_the_plain_computations_give():
    """The graph built straight from the sorted edges is the matrix scipy builds from the triplets;
    a search or a free mask handed out again is the one computed afresh; the nearest reachable
    cell found in the window round a point is the one found over the whole grid (ties included,
    at points on cell corners and centres)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    env, paths = quadrant()
    rng = np.random.default_rng(0)
    half = env.box_half_extents
    cover = door_poses(env.room.doors[0], env.config.wall_thickness, 2.0 * half[0])["cover"]
    for trial in range(7):
        poses = rng.uniform([1.0, 1.0], [11.0, 11.0], size=(len(half), 2))
        angles = rng.uniform(-math.pi, math.pi, size=len(half))
        if trial == 0:  # the room closed: from outside, its cells are metres from any reachable one
            poses[0], angles[0] = cover, math.pi / 2
        free = paths.free(poses, angles, half)
        assert paths.free(poses.copy(), angles.copy(), half) is free and not free.flags.writeable
        plain = paths.wall_free & (point_gaps(paths, poses, angles, half) > paths.reach)
        assert np.array_equal(free, plain)
        src, dst, side_a, side_b, length = paths._edges
        keep = free[src] & free[dst] & free[side_a] & free[side_b]
        expected = csr_matrix((length[keep], (src[keep], dst[keep])), shape=(free.size, free.size))
        built = paths._graph(free)
        for part in ("data", "indices", "indptr"):
            assert np.array_equal(getattr(built, part), getattr(expected, part))
        start = (8.5, 2.5) if trial == 0 else paths.centres[rng.choice(np.flatnonzero(free))]
        distances, predecessors = paths.search(free, start)
        again = paths.search(free, start)
        fresh = dijkstra(expected, indices=paths.cell(start), return_predecessors=True)
        assert np.array_equal(distances, fresh[0]) and np.array_equal(predecessors, fresh[1])
        assert all(a is b for a, b in zip(again, (distances, predecessors)))
        corners = np.floor(rng.uniform(0.0, 12.0, size=(40, 2)) / RESOLUTION) * RESOLUTION
        points = np.concatenate([rng.uniform(-0.5, 12.5, size=(200, 2)), corners, corners + 0.5 * RESOLUTION])
        if trial == 0:  # a fine sweep over the closed room's wall and door, where reachable cells end
            xs, ys = np.meshgrid(np.arange(3.5, 7.5, RESOLUTION / 4), np.arange(0.0, 6.0, RESOLUTION / 4))
            points = np.concatenate([points, np.stack([xs.ravel(), ys.ravel()], axis=1)])
        cells, gaps = paths.nearest_reachable_to(distances, points)
        reachable = np.flatnonzero(np.isfinite(distances))
        every = np.hypot(paths.centres[reachable, 0][None, :] - points[:, :1], paths.centres[reachable, 1][None, :] - points[:, 1:])
        assert np.array_equal(cells, reachable[np.argmin(every, axis=1)]) and np.array_equal(gaps, every.min(axis=1))


def point_gaps(paths, poses, angles, half):
    from marl.geometry import point_rectangle_distances

    return point_rectangle_distances(paths.centres, poses, angles, half).min(axis=1)
