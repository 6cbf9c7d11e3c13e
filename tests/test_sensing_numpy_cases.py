"""The numpy senses (:meth:`marl.sensing.Senses.sense_numpy`, the reference the compiled kernel is
held to, and :meth:`~marl.sensing.Senses.sense_arenas` arena by arena) on cases worked by hand at
the edges of each rule: the 1e-9 tolerance of a clear line, a target at the eye (1e-12), the cone's
edge, a ray starting on another agent's rim, vertical sight lines (an exact zero direction
component) beside a wall, and no floating-point warnings from misses. These run without numba."""

from __future__ import annotations

import math
import warnings

import numpy as np

from marl.sensing import Senses

NO_WALLS = np.zeros((0, 4))
NO_BOXES = (np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))


def twin(n_agents: int, n_boxes: int = 0, n_rays: int = 0, ray_range: float = 10.0, half_angle: float = 1.0, **kw):
    senses = Senses(n_agents, n_boxes, n_rays, ray_range, half_angle, **kw)
    senses.use_compiled = False  # the numpy path, with or without numba
    return senses


def two_agents(a, b, heading_a=0.0, heading_b=math.pi):
    return np.array([a, b], dtype=np.float64), np.array([0.25, 0.25]), np.array([heading_a, heading_b])


def test_a_wall_within_1e_9_of_the_target_does_not_hide_it_and_one_further_does():
    """A looks east at B 4 m away. A wall whose face is at B's centre, or 1e-9 short of it (the
    tolerance), leaves B seen; a face 2e-9 short hides B. B looks back west from on or inside the
    wall (a line starting in a box is stopped at 0) and never sees A."""
    senses = twin(2, half_angle=0.5)
    positions, radii, headings = two_agents([0.0, 0.0], [4.0, 0.0])
    for face, seen in [(4.0, True), (4.0 - 1e-9, True), (4.0 - 2e-9, False), (3.0, False)]:
        wall = np.array([[face, -1.0, 5.0, 1.0]])
        _, sees_agents, _ = senses.sense_numpy(wall, positions, radii, headings, *NO_BOXES)
        assert sees_agents.tolist() == [[False, seen], [False, False]], face


def test_a_target_within_1e_12_of_the_eye_is_seen_even_behind_the_looker():
    """A looks east; B exactly 1e-12 behind it (west) counts as at the eye and is seen, B 2e-12 behind is
    not (outside a half angle of 1). B, looking east too, sees A ahead either way."""
    senses = twin(2)
    for behind, seen in [(1e-12, True), (2e-12, False)]:
        positions, radii, headings = two_agents([0.0, 0.0], [-behind, 0.0], heading_b=0.0)
        _, sees_agents, _ = senses.sense_numpy(NO_WALLS, positions, radii, headings, *NO_BOXES)
        assert sees_agents.tolist() == [[False, seen], [True, False]], behind


def test_a_target_straight_ahead_lies_in_a_cone_of_half_angle_zero():
    """The cone's edge belongs to the cone: with half angle 0, A facing east sees B and the box
    straight ahead of it (B on the line does not hide the box: agents never block sight); B, facing
    north, sees neither A nor the box."""
    senses = twin(2, n_boxes=1, half_angle=0.0)
    positions, radii, headings = two_agents([0.0, 0.0], [4.0, 0.0], heading_b=math.pi / 2)
    box = (np.array([[8.0, 0.0]]), np.array([0.0]), np.array([[0.5, 0.5]]))
    _, sees_agents, sees_boxes = senses.sense_numpy(NO_WALLS, positions, radii, headings, *box)
    assert sees_agents.tolist() == [[False, True], [False, False]]
    assert sees_boxes.tolist() == [[True], [False]]


def test_a_ray_starting_on_another_agents_rim_reads_zero():
    """A (radius 0.25) stands with its centre on the rim of B (radius 1, centre 1 m east): A's ray
    straight ahead enters B at once and reads 0; its ray pointing west runs to the range, its own
    circle never stopping it."""
    senses = twin(2, n_rays=2, ray_range=6.0)
    positions, headings = np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.0, 0.0])
    rays, _, _ = senses.sense_numpy(NO_WALLS, positions, np.array([0.25, 1.0]), headings, *NO_BOXES)
    assert rays[0].tolist() == [0.0, 6.0]


def test_misses_and_vertical_sight_lines_raise_no_floating_point_warnings():
    """Rays that miss the other agent's circle (a negative discriminant) and sight lines straight north
    and south (an exact zero x component) are worked without any warning; they see each other."""
    senses = twin(2, n_boxes=1, n_rays=8, half_angle=0.5)
    positions, radii, headings = two_agents([0.0, 0.0], [0.0, 10.0], heading_a=-math.pi / 2, heading_b=math.pi / 2)
    walls = np.array([[20.0, 20.0, 21.0, 21.0]])
    box = (np.array([[5.0, 5.0]]), np.array([0.3]), np.array([[0.5, 0.5]]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rays, sees_agents, _ = senses.sense_numpy(walls, positions, radii, headings, *box)
    assert sees_agents.tolist() == [[False, True], [True, False]]
    assert rays.shape == (2, 8) and np.isfinite(rays).all()


def test_a_wall_beside_a_vertical_sight_line_does_not_block_it():
    """A at the origin looks south (y grows south: heading -pi/2) at B 10 m away on the same x. The
    wall x in [1, 2], y in [1.5, 5] stands a metre beside the line: A and B see each other. A wall
    across the line (x in [-1, 1]) hides them from each other."""
    senses = twin(2, half_angle=0.5)
    positions, radii, headings = two_agents([0.0, 0.0], [0.0, 10.0], heading_a=-math.pi / 2, heading_b=math.pi / 2)
    for wall, seen in [([1.0, 1.5, 2.0, 5.0], True), ([-1.0, 1.5, 1.0, 5.0], False), ([-2.0, 1.5, -1.0, 5.0], True)]:
        _, sees_agents, _ = senses.sense_numpy(np.array([wall]), positions, radii, headings, *NO_BOXES)
        assert sees_agents.tolist() == [[False, seen], [seen, False]], wall


def arena_scene(rng: np.random.Generator, n: int, b: int, n_walls: int):
    corner = rng.uniform(0.0, 8.0, (n_walls, 2))
    return (
        np.hstack([corner, corner + rng.uniform(0.5, 3.0, (n_walls, 2))]),
        rng.uniform(0.0, 10.0, (n, 2)), rng.uniform(0.2, 0.6, n), rng.uniform(0.0, 2.0 * math.pi, n),
        rng.uniform(0.0, 10.0, (b, 2)), rng.uniform(-math.pi, math.pi, b), rng.uniform(0.3, 1.0, (b, 2)),
    )  # fmt: skip


def test_sense_arenas_on_the_numpy_path_gives_each_arena_its_own_senses():
    """Three arenas of 2 agents and 2 boxes, with 3, 1 and 2 walls of their own: each arena's rows are
    those sense_numpy gives it alone, to the bit, and the arenas' answers differ."""
    rng = np.random.default_rng(31)
    n, b, r = 2, 2, 12
    senses = twin(n, n_boxes=b, n_rays=r, ray_range=9.0, half_angle=2.0)
    scenes = [arena_scene(rng, n, b, k) for k in (3, 1, 2)]
    walls = [scene[0] for scene in scenes]
    start = np.concatenate([[0], np.cumsum([len(w) for w in walls])]).astype(np.int64)
    stack = [np.concatenate([scene[i] for scene in scenes]) for i in range(1, 7)]
    K = len(scenes)
    rays, sees_agents, sees_boxes = np.full((K * n, r), -1.0), np.ones((K * n, n), bool), np.ones((K * n, b), bool)
    senses.sense_arenas(np.concatenate(walls), start, *stack, rays, sees_agents, sees_boxes)
    alone = [senses.sense_numpy(*scene) for scene in scenes]
    for k, (one_rays, one_agents, one_boxes) in enumerate(alone):
        rows = slice(k * n, (k + 1) * n)
        assert rays[rows].tobytes() == one_rays.tobytes()
        assert sees_agents[rows].tolist() == one_agents.tolist() and sees_boxes[rows].tolist() == one_boxes.tolist()
    assert len({one[0].tobytes() for one in alone}) == K
    # Each arena's walls matter: without them, or with the whole batch's, its rays change.
    for k, scene in enumerate(scenes):
        assert senses.sense_numpy(NO_WALLS, *scene[1:])[0].tobytes() != alone[k][0].tobytes()
        assert senses.sense_numpy(np.concatenate(walls), *scene[1:])[0].tobytes() != alone[k][0].tobytes()
