"""The Pymunk arena: static geometry, joint-driven agents, collisions, batched ray casts."""

import numpy as np
import pytest

from envs.warehouse import layouts as warehouse_layouts
from marl import floorplan as fp
from marl.arena import AgentSpec, Arena
from marl.geometry import ray_box_distances, ray_circle_distances
from marl.sensing import RayFan


def test_agent_driven_to_a_free_point_arrives_and_stops():
    arena = Arena(fp.parse(["....."]), dt=0.03)
    arena.add_agent((0.5, 0.5), AgentSpec())
    arena.drive_to(np.array([[3.5, 0.5]]))
    arena.step(40)
    agents, _ = arena.body_states()
    pos, vel = agents[:, 0:2], agents[:, 2:4]
    assert pos[0] == pytest.approx([3.5, 0.5], abs=1e-3)
    assert np.abs(vel).max() < 1e-2
    assert arena.collisions_begun.tolist() == [0]


def test_wall_stops_agent_by_collision_and_counts_it():
    arena = Arena(fp.parse([".#."]), dt=0.03)
    spec = AgentSpec()
    arena.add_agent((0.5, 0.5), spec)
    arena.drive_to(np.array([[1.5, 0.5]]))  # the centre of the wall cell
    arena.step(30)
    x = arena.positions()[0, 0]
    assert x == pytest.approx(1.0 - spec.radius, abs=0.02)  # pressed against the wall face
    assert arena.collisions_begun.tolist() == [1]


def test_boundary_keeps_agents_inside_the_plan():
    arena = Arena(fp.parse([".."]), dt=0.03)
    arena.add_agent((0.5, 0.5), AgentSpec())
    arena.drive_to(np.array([[-3.0, -3.0]]))
    arena.step(60)
    x, y = arena.positions()[0]
    assert 0.3 < x < 0.4 and 0.3 < y < 0.4
    assert arena.collisions_begun[0] >= 1


def test_two_agents_contesting_a_cell_stop_each_other():
    arena = Arena(fp.parse(["..."]), dt=0.03)
    for x in (0.5, 2.5):
        arena.add_agent((x, 0.5), AgentSpec())
    arena.drive_to(np.array([[1.5, 0.5], [1.5, 0.5]]))
    arena.step(20)
    left, right = arena.positions()[:, 0]
    assert right - left == pytest.approx(0.7, abs=0.03)  # two radii: touching, not overlapping
    assert arena.collisions_begun.tolist() == [1, 1]


def test_contacts_recorded_only_when_asked():
    for record in (False, True):
        arena = Arena(fp.parse([".#"]), dt=0.03, record_contacts=record)
        arena.add_agent((0.5, 0.5), AgentSpec())
        arena.drive_to(np.array([[1.5, 0.5]]))
        arena.step(20)
        assert bool(arena.contact_points) is record
    (x, y), = arena.contact_points
    # At the wall face, give or take one substep of travel (discrete collision detection).
    assert x == pytest.approx(1.0, abs=0.15) and y == pytest.approx(0.5, abs=0.02)


def test_ray_box_distances_by_hand():
    boxes = np.array([[2.0, 0.0, 3.0, 1.0], [0.0, 3.0, 1.0, 4.0]])
    origins = np.array([[0.5, 0.5]] * 4 + [[2.5, 0.5]])
    s = np.sqrt(0.5)
    dirs = np.array([[1, 0], [-1, 0], [0, 1], [s, s], [1, 0]], dtype=float)
    got = ray_box_distances(origins, dirs, boxes, max_range=10.0)
    # east hits x=2 at 1.5; west: nothing; south hits y=3 at 2.5; the diagonal passes
    # over the first box (y > 1 by x = 2) and below the second; inside a box -> 0.
    assert got.tolist() == pytest.approx([1.5, 10.0, 2.5, 10.0, 0.0])
    assert ray_box_distances(origins[:1], dirs[:1], boxes, max_range=1.0).tolist() == [1.0]


def test_ray_circle_distances_by_hand_with_skip():
    centres = np.array([[3.0, 0.0], [6.0, 0.0]])
    radii = np.array([0.5, 0.5])
    origins = np.zeros((3, 2))
    dirs = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    skip = np.array([[False, False], [True, False], [False, False]])
    got = ray_circle_distances(origins, dirs, centres, radii, 10.0, skip)
    assert got.tolist() == pytest.approx([2.5, 5.5, 10.0])


def test_ray_fan_matches_single_ray_geometry_in_a_corridor():
    plan = fp.parse(["#####", ".....", "#####"])
    arena = Arena(plan, dt=0.03)
    for x in (0.5, 3.5):
        arena.add_agent((x, 1.5), AgentSpec())
    fan = RayFan(n_agents=2, n_rays=4, max_range=10.0)  # east, north, west, south
    static, agents = fan.cast(arena, arena.positions(), arena.radii)
    # Agent 0: east runs to the boundary at x=5, north/south hit the wall rows, west the boundary.
    assert static[0].tolist() == pytest.approx([4.5, 0.5, 0.5, 0.5])
    # It sees agent 1 to the east (3.0 between centres minus a radius), not itself.
    assert agents[0].tolist() == pytest.approx([3.0 - 0.35, 10.0, 10.0, 10.0])
    assert agents[1].tolist() == pytest.approx([10.0, 10.0, 3.0 - 0.35, 10.0])


def test_compiled_ray_kernel_matches_numpy():
    from marl import kernels

    plan = warehouse_layouts.builtin("garment")
    arena = Arena(plan, dt=0.03)
    rng = np.random.default_rng(11)
    cells = [plan.free_cells[i] for i in rng.choice(len(plan.free_cells), 8, replace=False)]
    for r, c in cells:
        arena.add_agent((c + rng.uniform(0.2, 0.8), r + rng.uniform(0.2, 0.8)), AgentSpec())
    fan = RayFan(n_agents=8, n_rays=12, max_range=6.0)
    compiled = fan.cast(arena, arena.positions(), arena.radii)
    reference = fan.cast_numpy(arena, arena.positions(), arena.radii)
    assert kernels.available()
    for a, b in zip(compiled, reference):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert (reference[1] < 6.0).any() and (reference[0] < 6.0).any()  # the scene has hits of both kinds


def test_substeps_through_chipmunk_directly_match_pymunks_own_step_to_the_bit():
    """Arena.step calls cpSpaceStep for all but the first substep: same states, same collision counts."""

    def scene():
        arena = Arena(fp.parse(["......", ".#..#.", "......"]), dt=0.03)
        for x, y in ((0.5, 0.5), (1.5, 0.5), (3.5, 1.5), (5.5, 2.5)):
            arena.add_agent((x, y), AgentSpec())
        return arena

    fast, reference = scene(), scene()
    rng = np.random.default_rng(3)
    for _ in range(30):
        targets = rng.uniform(0.0, 6.0, size=(4, 2)) * [1.0, 0.5]
        for arena in (fast, reference):
            arena.drive_to(targets)
        fast.step(16)
        for _ in range(16):
            reference.space.step(reference.dt)
        assert fast.body_states()[0].tobytes() == reference.body_states()[0].tobytes()
    assert fast.collisions_begun.tolist() == reference.collisions_begun.tolist()
    assert fast.collisions_begun.sum() > 0  # the scene did collide
