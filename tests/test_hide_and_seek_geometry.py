"""The arena additions hide_and_seek_v0 is built on: rotated boxes, segment casts, line of sight, cones,
frozen boxes; the ``rooms`` plan redrawn per seed with the same size and free cells, and its own walls."""

import math

import numpy as np
import pymunk
import pytest

from marl import floorplan as fp
from marl.arena import AgentSpec, Arena, BoxSpec
from marl.geometry import (
    in_cone,
    line_of_sight,
    point_rectangle_distances,
    ray_segment_distances,
    rectangle_corners,
    rectangle_edges,
)

from envs import hide_and_seek_v0, hide_and_seek_v1


def test_ray_segment_distances_hit_miss_parallel_and_skip():
    origins = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 2.0]])
    directions = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    starts = np.array([[3.0, -1.0], [0.0, 2.0]])  # a vertical segment at x = 3, a horizontal one along y = 2
    ends = np.array([[3.0, 1.0], [5.0, 2.0]])
    d = ray_segment_distances(origins, directions, starts, ends, 10.0)
    assert d.tolist() == [3.0, 10.0, 2.0, 10.0]  # hit, behind, the horizontal one, colinear with it: no hit
    skip = np.array([[True, False]] * 4)
    assert ray_segment_distances(origins, directions, starts, ends, 10.0, skip).tolist() == [10.0, 10.0, 2.0, 10.0]


def test_rotated_rectangle_corners_edges_and_point_distances():
    centres, angles, half = np.array([[1.0, 1.0]]), np.array([math.pi / 4]), np.array([[1.0, 1.0]])
    corners = rectangle_corners(centres, angles, half)[0]
    r = math.sqrt(2.0)
    assert corners == pytest.approx(np.array([[1.0, 1.0 - r], [1.0 + r, 1.0], [1.0, 1.0 + r], [1.0 - r, 1.0]]))
    starts, ends = rectangle_edges(centres, angles, half)
    assert ends[:3] == pytest.approx(starts[1:]) and ends[3] == pytest.approx(starts[0])
    points = np.array([[1.0, 1.0], [1.0 + r + 0.5, 1.0], [3.0, 3.0]])
    d = point_rectangle_distances(points, centres, angles, half)[:, 0]
    assert d == pytest.approx([0.0, 0.5, math.hypot(2, 2) - 1.0])


def test_line_of_sight_and_cone():
    walls = np.array([[2.0, -1.0, 3.0, 1.0]])
    origins = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    targets = np.array([[5.0, 0.0], [1.5, 0.0], [5.0, 3.0]])
    assert line_of_sight(origins, targets, walls).tolist() == [False, True, True]
    box_starts, box_ends = rectangle_edges(np.array([[3.0, 2.0]]), np.array([0.3]), np.array([[0.5, 0.5]]))
    blocked = line_of_sight(origins, targets, walls, box_starts, box_ends)
    assert blocked.tolist() == [False, True, False]  # the box at (3, 2) sits on the line to (5, 3)
    # Heading 0 = east; a target 60 degrees off is inside a 67.5-degree cone, 80 degrees off is not.
    heads = np.zeros(3)
    off = np.array([[math.cos(math.radians(60)), -math.sin(math.radians(60))], [math.cos(math.radians(80)), math.sin(math.radians(80))], [-1.0, 0.0]])
    assert in_cone(origins, heads, off, 3 * math.pi / 8).tolist() == [True, False, False]
    assert in_cone(origins, heads, np.array([[5.0, 0.0]] * 3), 0.1, max_range=4.0).tolist() == [False] * 3


def test_box_friction_freeze_and_grab_joint_in_the_arena():
    arena = Arena(fp.parse(["......"]), dt=0.04)
    agent = arena.add_agent((0.5, 0.5), AgentSpec(radius=0.3, max_force=30.0, max_speed=2.0))
    box = arena.add_box((2.0, 0.5), BoxSpec(width=0.8, height=0.8, friction_force=20.0))
    box_body = arena.box_bodies[box]
    box_body.velocity = (1.0, 0.0)  # a kick: floor friction (5 m/s^2 on 4 kg) stops it in 0.2 s
    arena.step(10)
    assert box_body.velocity.length == 0.0 and 2.05 < box_body.position.x < 2.15
    frozen_at = box_body.position.x
    arena.freeze_box(box)
    arena.drive_with_velocity(np.array([[2.0, 0.0]]))  # ram it
    arena.step(50)
    assert arena.positions()[0, 0] == pytest.approx(frozen_at - 0.4 - 0.3, abs=0.01)  # the agent is stopped by it
    assert abs(box_body.position.x - frozen_at) < 1e-3
    arena.unfreeze_box(box)
    joints = arena.join_agent_to_box(agent, box, max_force=100.0)
    arena.drive_with_velocity(np.array([[-1.0, 0.0]]))
    before = box_body.position.x
    arena.step(25)  # 1 s: 30 N against 20 N of friction on 5 kg, then 1 m/s
    assert box_body.position.x < before - 0.3  # pulled back west with the agent
    assert box_body.position.x - arena.positions()[0, 0] == pytest.approx(0.7, abs=0.05)
    arena.remove_joints(joints)
    assert not set(joints) & set(arena.space.constraints)


@pytest.mark.parametrize("n_boxes", [3, 10])
def test_many_rotated_boxes_rays_match_pymunk(n_boxes):
    """Past 8 boxes the edges come from the vectorised path; both must agree with Pymunk."""
    env = hide_and_seek_v0.parallel_env(layout="rooms", n_boxes=n_boxes, prep_fraction=0.0, n_rays=16)
    angles = np.linspace(0.1, 1.4, n_boxes)
    env.reset(seed=2, options={"box_angles": angles})
    rng = np.random.default_rng(2)
    for _ in range(10):
        env.step({a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents})
    pos, heads, rays = env.agent_positions, env.agent_headings, env.rays
    for i in range(len(pos)):
        for k in range(16):
            a = heads[i] + 2 * math.pi * k / 16
            end = pos[i] + 8.0 * np.array([math.cos(a), -math.sin(a)])
            hits = [h.alpha for h in env.arena.space.segment_query(tuple(pos[i]), tuple(end), 0.0, pymunk.ShapeFilter())
                    if h.shape is not env.arena.shapes[i]]
            assert rays[i, k] == pytest.approx(8.0 * min(hits, default=1.0), abs=1e-6)


def test_body_states_batch_read_matches_per_body_reads():
    env = hide_and_seek_v0.parallel_env(prep_fraction=0.0)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(15):
        env.step({a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents})
        agents, boxes = env.arena.body_states()
        assert agents.tolist() == [[*b.position, *b.velocity, b.angle] for b in env.arena.bodies]
        assert boxes.tolist() == [[*b.position, *b.velocity, b.angle] for b in env.arena.box_bodies]


def test_rooms_layout_is_redrawn_per_seed_with_the_same_size_and_free_cells():
    env = hide_and_seek_v0.parallel_env(layout="rooms")
    plans = []
    for seed in range(6):
        env.reset(seed=seed)
        plans.append(env.plan)
    assert len({p.rows for p in plans}) > 1
    assert {(p.width, p.height, len(p.free_cells)) for p in plans} == {(14, 14, 14 * 14 - 27 + 4)}


def test_a_new_plan_gets_its_own_walls():
    from marl.floorplan import thin_wall_rectangles

    env = hide_and_seek_v1.parallel_env(layout="rooms")
    for seed in (1, 2):
        env.reset(seed=seed)
        walls = thin_wall_rectangles(env.plan, env.config.wall_thickness)
        np.testing.assert_array_equal(np.asarray(env.arena.static_boxes)[: len(walls)], walls)
