"""The compiled senses (:data:`marl.kernels.sense`) give the numpy twin's results.

:meth:`marl.sensing.Senses.sense` runs one compiled kernel; :meth:`~marl.sensing.Senses.sense_numpy`
is the reference. Both are held together on seeded random scenes, on hand-placed edge
cases (a target at the eye, rays grazing box corners and edges, sight lines parallel to a
box's edges, rotated boxes, no boxes, no rays), and end to end: ``hide_and_seek_v0`` plays
the same episode with the kernel on and off. Distances agree to 1e-12, booleans exactly.
"""

import math

import numpy as np
import pytest

from envs import hide_and_seek_v0
from marl import kernels
from marl.sensing import Senses


def both(senses: Senses, *scene):
    """(kernel result, twin result), checked equal: rays to 1e-12, booleans exactly."""
    assert kernels.sense is not None, "numba is a dependency: the compiled kernel must be there"
    assert senses.use_compiled
    fast, reference = senses.sense(*scene), senses.sense_numpy(*scene)
    for got, want in zip(fast, reference):
        assert got.shape == want.shape and got.dtype == want.dtype
    np.testing.assert_allclose(fast[0], reference[0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fast[1], reference[1])
    np.testing.assert_array_equal(fast[2], reference[2])
    return fast, reference


def random_scene(rng: np.random.Generator):
    n, b, r, k = int(rng.integers(1, 7)), int(rng.integers(0, 11)), int(rng.integers(0, 41)), int(rng.integers(0, 9))
    corner = rng.uniform(0.0, 10.0, (k, 2))
    static = np.hstack([corner, corner + rng.uniform(0.2, 3.0, (k, 2))])
    vision = math.inf if rng.random() < 0.5 else float(rng.uniform(2.0, 12.0))
    senses = Senses(n, b, r, float(rng.uniform(1.0, 15.0)), float(rng.uniform(0.1, math.pi)), vision)
    scene = (
        static,
        rng.uniform(0.0, 10.0, (n, 2)),  # agent centres
        rng.uniform(0.2, 0.6, n),  # radii
        rng.uniform(0.0, 2.0 * math.pi, n),  # headings
        rng.uniform(0.0, 10.0, (b, 2)),  # box centres
        rng.uniform(-math.pi, math.pi, b),  # box angles
        rng.uniform(0.2, 1.0, (b, 2)),  # box half extents
    )
    return senses, scene


def test_random_scenes_match_the_twin():
    """400 seeded scenes of 1-6 agents, 0-10 rotated boxes (beyond 8 the twin's edges take numpy's path), 0-40 rays."""
    rng = np.random.default_rng(13)
    ray_outcomes = set()
    seen = np.zeros(2, dtype=np.int64)  # agent and box sightings, seen and not seen
    unseen = np.zeros(2, dtype=np.int64)
    for _ in range(400):
        senses, scene = random_scene(rng)
        (rays, sees_agents, sees_boxes), _ = both(senses, *scene)
        ray_outcomes.update({"capped" if d == senses.ray_range else "hit" for d in rays.ravel().tolist()})
        off_diagonal = ~np.eye(len(sees_agents), dtype=bool)
        seen += [sees_agents[off_diagonal].sum(), sees_boxes.sum()]
        unseen += [(~sees_agents[off_diagonal]).sum(), (~sees_boxes).sum()]
    # The scenes exercised every outcome: rays hitting something and running to their range,
    # agents and boxes both seen and not seen.
    assert ray_outcomes == {"capped", "hit"}
    assert seen.min() > 50 and unseen.min() > 50


def test_a_target_at_the_eye_is_seen_and_a_ray_from_inside_a_box_stops_at_its_edge():
    senses = Senses(n_agents=2, n_boxes=1, n_rays=4, ray_range=10.0, half_angle=0.3)
    eye = [2.0, 2.0]
    scene = (
        np.zeros((0, 4)),  # no static boxes
        np.array([eye, eye]),  # both agents on the same spot
        np.array([0.3, 0.3]),
        np.array([0.0, math.pi]),
        np.array([eye]),  # the box centred on them too
        np.array([0.0]),
        np.array([[0.5, 0.5]]),
    )
    (rays, sees_agents, sees_boxes), _ = both(senses, *scene)
    assert sees_agents.tolist() == [[False, True], [True, False]]  # zero-length sight lines count as seen
    assert sees_boxes.tolist() == [[True], [True]]  # a box never hides its own centre
    # Each ray starts inside the other agent's circle (t = 0 is behind the entry: no hit)
    # and inside the box: it stops at the box's edge, half a metre away.
    np.testing.assert_allclose(rays, 0.5, rtol=0, atol=1e-12)


def test_rays_grazing_box_edges_and_corners():
    # Agent 0 at the origin's cell centre looks east: ray 0 runs along y = 0.5, the top edge of the
    # static box [2, 0.5, 3, 1.5] (a grazing ray counts as a hit); ray 1 (45 degrees, towards
    # south-east on the page with heading -pi/4) aims at the corner (1.5, 1.5) of a second box.
    senses = Senses(n_agents=2, n_boxes=1, n_rays=8, ray_range=6.0, half_angle=math.pi / 2)
    static = np.array([[2.0, 0.5, 3.0, 1.5], [1.5 + 3.0, 1.5 + 3.0, 6.0, 6.0]])
    # A box turned 45 degrees whose corner lies on agent 1's ray north (heading pi/2).
    half = 0.5
    box_centre = np.array([[8.0, 5.0 - half * math.sqrt(2.0)]])
    scene = (
        static,
        np.array([[0.5, 0.5], [8.0, 9.0]]),
        np.array([0.35, 0.35]),
        np.array([0.0, math.pi / 2]),
        box_centre,
        np.array([math.pi / 4]),
        np.array([[half, half]]),
    )
    (rays, _, _), _ = both(senses, *scene)
    assert rays[0, 0] == pytest.approx(1.5)  # along the top edge, stopped at the box's west face
    assert rays[1, 0] == pytest.approx(9.0 - box_centre[0, 1] - half * math.sqrt(2.0), abs=1e-9)  # the corner
    diagonal = Senses(n_agents=1, n_boxes=0, n_rays=1, ray_range=6.0, half_angle=1.0)
    corner = (np.array([[1.5, 1.5, 2.5, 2.5]]), np.array([[0.5, 0.5]]), np.array([0.35]), np.array([-math.pi / 4]),
              np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))  # fmt: skip
    (ray, _, _), (reference, _, _) = both(diagonal, *corner)
    assert ray[0, 0] == reference[0, 0]  # on the corner itself both round the same way


def test_sight_lines_parallel_to_box_edges_and_rotated_boxes():
    # Agent 0 looks east along y = 0.5 at agent 1; box 0's top and bottom edges are parallel to
    # the line (y = 0.5 and 1.5), its west and east edges end on it. Box 1, turned by a third of
    # pi, sits across agent 0's line to agent 2.
    senses = Senses(n_agents=3, n_boxes=2, n_rays=6, ray_range=8.0, half_angle=math.pi)
    scene = (
        np.zeros((0, 4)),
        np.array([[0.0, 0.5], [4.0, 0.5], [0.0, 4.0]]),
        np.array([0.3, 0.3, 0.3]),
        np.array([0.0, math.pi, math.pi / 2]),
        np.array([[1.5, 1.0], [0.0, 2.2]]),
        np.array([0.0, math.pi / 3]),
        np.array([[0.5, 0.5], [0.8, 0.2]]),
    )
    (_, sees_agents, sees_boxes), _ = both(senses, *scene)
    assert not sees_agents[0, 1] and not sees_agents[1, 0]  # the edges' end points on the line block it
    assert not sees_agents[0, 2] and not sees_agents[2, 0]  # the rotated box is in the way
    assert sees_agents[1, 2] and sees_agents[2, 1]
    # A box's own edges never hide it (half_angle = pi sees all around); box 0 stands on
    # agent 1's line to box 1.
    assert sees_boxes.tolist() == [[True, True], [True, False], [True, True]]


@pytest.mark.parametrize(
    "n_agents, n_boxes, n_rays, n_static",
    [(3, 0, 12, 4), (3, 2, 0, 4), (3, 0, 0, 0), (1, 2, 8, 3), (1, 0, 0, 0), (4, 3, 5, 0)],
)
def test_no_boxes_no_rays_no_walls_one_agent(n_agents, n_boxes, n_rays, n_static):
    rng = np.random.default_rng(n_agents * 100 + n_boxes * 10 + n_rays + n_static)
    senses = Senses(n_agents, n_boxes, n_rays, ray_range=5.0, half_angle=1.2, vision_range=7.0)
    corner = rng.uniform(0, 8, (n_static, 2))
    scene = (np.hstack([corner, corner + 1.0]), rng.uniform(0, 8, (n_agents, 2)), np.full(n_agents, 0.3),
             rng.uniform(0, 6, n_agents), rng.uniform(0, 8, (n_boxes, 2)), rng.uniform(0, 3, n_boxes),
             np.full((n_boxes, 2), 0.4))  # fmt: skip
    (rays, sees_agents, sees_boxes), _ = both(senses, *scene)
    assert rays.shape == (n_agents, n_rays) and sees_agents.shape == (n_agents, n_agents) and sees_boxes.shape == (n_agents, n_boxes)
    assert not sees_agents.diagonal().any()
    if n_rays and not n_static and n_agents == 1 and not n_boxes:
        assert (rays == 5.0).all()


def test_vision_range_and_cone_edges():
    # Agent 1 exactly vision_range away straight ahead (seen: the range is inclusive), agent 2 a hair
    # beyond, agent 3 at right angles with half_angle = pi / 2 (cos(pi / 2) > 0 by rounding: not seen).
    senses = Senses(n_agents=4, n_boxes=0, n_rays=3, ray_range=5.0, half_angle=math.pi / 2, vision_range=3.0)
    scene = (np.zeros((0, 4)), np.array([[0.0, 0.0], [3.0, 0.0], [-3.0000001, 0.0], [0.0, -1.0]]),
             np.full(4, 0.2), np.array([0.0, 0.0, math.pi, 0.0]), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))  # fmt: skip
    (_, sees_agents, _), _ = both(senses, *scene)
    assert sees_agents[0].tolist() == [False, True, False, False]


def test_use_compiled_takes_only_booleans_and_needs_numba(monkeypatch):
    senses = Senses(2, 1, 4, 5.0, 1.0)
    with pytest.raises(ValueError, match="use_compiled: must be True or False, got 1"):
        senses.use_compiled = 1
    env = hide_and_seek_v0.parallel_env()
    with pytest.raises(ValueError, match="use_compiled: must be True or False"):
        env.use_compiled = "yes"
    monkeypatch.setattr(kernels, "sense", None)  # as if numba could not be imported
    senses.use_compiled = False
    with pytest.raises(ValueError, match="use_compiled: the compiled kernels need numba"):
        senses.use_compiled = True


def episode(use_compiled: bool, steps: int = 150, **kwargs):
    env = hide_and_seek_v0.parallel_env(max_cycles=steps, prep_fraction=0.2, **kwargs)
    env.use_compiled = use_compiled
    rng = np.random.default_rng(21)
    trace = [env.reset(seed=13)]
    while env.agents:
        trace.append(env.step({a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents}))
    return trace


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"layout": "rooms", "n_hiders": 3, "n_seekers": 2, "n_boxes": 3, "n_rays": 12, "vision_range": 6.0}],
    ids=["defaults", "rooms, 3v2, 3 boxes, finite vision"],
)
def test_hide_and_seek_plays_the_same_episode_with_the_kernel_on_and_off(kwargs):
    fast, reference = episode(True, **kwargs), episode(False, **kwargs)
    assert len(fast) == len(reference) == 151
    for step_fast, step_reference in zip(fast, reference):
        obs_fast, obs_reference = step_fast[0], step_reference[0]
        for agent in obs_reference:
            assert obs_fast[agent].dtype == obs_reference[agent].dtype
            np.testing.assert_allclose(obs_fast[agent], obs_reference[agent], rtol=0, atol=1e-9)
        assert step_fast[1:] == step_reference[1:]  # rewards, terminations, truncations, infos
    # Sightings came and went: seekers saw a hider in some steps and not in others.
    seen = [info["hider_seen"] for *_, infos in fast[1:] for info in [infos["hider_0"]]]
    assert any(seen) and not all(seen)


def test_without_numba_hide_and_seek_senses_through_numpy_and_plays_the_same(plays_the_same_without_numba):
    script = (
        "import numpy as np\n"
        "from envs import hide_and_seek_v0\n"
        "env = hide_and_seek_v0.parallel_env(max_cycles=40)\n"
        "env.reset(seed=2)\n"
        "assert not env.use_compiled\n"
        "rng = np.random.default_rng(0)\n"
        "while env.agents:\n"
        "    obs, rewards, *_ = env.step({a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents})\n"
        "print(env.agent_positions.round(9).tolist(), rewards, [o.round(6).tolist() for o in obs.values()])\n"
    )
    plays_the_same_without_numba(script)


def test_the_batched_kernel_gives_every_arena_its_own_senses():
    """K arenas in one sense_arenas call, each with its own walls: each arena's rows are the one-arena
    kernel's to the bit and the numpy twin's (rays to 1e-12), whatever the other arenas hold."""
    rng = np.random.default_rng(29)
    for _ in range(40):
        n, b, r, K = int(rng.integers(2, 6)), int(rng.integers(0, 5)), int(rng.integers(0, 20)), int(rng.integers(1, 6))
        senses = Senses(n, b, r, 9.0, float(rng.uniform(0.3, math.pi)), math.inf if rng.random() < 0.5 else 7.0)
        scenes = [random_scene_with(rng, senses) for _ in range(K)]
        walls = [scene[0] for scene in scenes]
        start = np.concatenate([[0], np.cumsum([len(w) for w in walls])]).astype(np.int64)
        stack = [np.ascontiguousarray(np.concatenate([scene[i] for scene in scenes])) for i in range(1, 7)]
        rays, sees_agents, sees_boxes = np.empty((K * n, r)), np.ones((K * n, n), dtype=bool), np.empty((K * n, b), dtype=bool)
        kernels.sense_arenas(np.concatenate(walls), start, *stack, senses._fan_offsets, senses.ray_range, senses._cos_half,
                             senses.vision_range, n, rays, sees_agents, sees_boxes)  # fmt: skip
        for k, scene in enumerate(scenes):
            rows = slice(k * n, (k + 1) * n)
            one, twin = both(senses, *scene)
            assert rays[rows].tobytes() == one[0].tobytes()
            assert np.array_equal(sees_agents[rows], one[1]) and np.array_equal(sees_boxes[rows], one[2])
            assert not sees_agents[rows][np.arange(n), np.arange(n)].any()  # nobody is listed as seeing itself


def random_scene_with(rng: np.random.Generator, senses: Senses):
    """A seeded scene for ``senses``' agent, box and ray counts, with its own walls."""
    n, b, k = senses.n_agents, senses.n_boxes, int(rng.integers(0, 7))
    corner = rng.uniform(0.0, 10.0, (k, 2))
    return (
        np.hstack([corner, corner + rng.uniform(0.2, 3.0, (k, 2))]),
        rng.uniform(0.0, 10.0, (n, 2)), rng.uniform(0.2, 0.6, n), rng.uniform(0.0, 2.0 * math.pi, n),
        rng.uniform(0.0, 10.0, (b, 2)), rng.uniform(-math.pi, math.pi, b), rng.uniform(0.2, 1.0, (b, 2)),
    )  # fmt: skip


def test_each_path_runs_where_it_says(monkeypatch):
    """``use_compiled=False`` runs the twin and never the kernel; on, the kernel; the ray fan falls back to
    numpy where the kernels are not available, with the kernel's numbers (1e-12)."""
    from marl import floorplan
    from marl.arena import AgentSpec, Arena
    from marl.sensing import RayFan

    senses, scene = random_scene(np.random.default_rng(4))
    expected = senses.sense_numpy(*scene)
    calls = []
    real = kernels.sense
    monkeypatch.setattr(kernels, "sense", lambda *args: calls.append(1) or real(*args))
    senses.use_compiled = False
    for got, want in zip(senses.sense(*scene), expected):
        np.testing.assert_array_equal(got, want)
    assert calls == []
    senses.use_compiled = True
    senses.sense(*scene)
    assert calls == [1]

    arena = Arena(floorplan.parse(["#####", ".#...", "....."]), dt=0.03)
    for cell in ((1, 0), (2, 3), (1, 4)):
        arena.add_agent(floorplan.cell_centre(cell), AgentSpec())
    fan = RayFan(n_agents=3, n_rays=6, max_range=4.0)
    compiled = fan.cast(arena, arena.positions(), arena.radii)
    monkeypatch.setattr(kernels, "available", lambda: False)
    monkeypatch.setattr(kernels, "cast_rays", None)  # the fallback must not touch the kernel
    fallback = fan.cast(arena, arena.positions(), arena.radii)
    assert fan.directions.shape == (18, 2)  # one (dx, dy) row a ray of each agent
    for a, b in zip(fallback, compiled):
        assert a.shape == (3, 6)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert (fallback[0] < 4.0).any() and (fallback[1] < 4.0).any()  # walls and agents were hit


def test_rays_point_where_the_heading_and_the_fan_say():
    """Ray k of an agent turns k / n_rays of a circle from its heading, towards north (y grows south): in a
    corridor the four rays of an agent heading east, then of one heading north, have known lengths. Both
    paths share the fan's offsets, so only numbers from outside can pin them."""
    from marl import floorplan
    from marl.arena import Arena

    static = Arena(floorplan.parse(["#####", ".....", "#####"]), dt=0.03).static_boxes
    senses = Senses(1, 0, 4, 10.0, math.pi, math.inf)
    empty = (np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))
    for heading, want in ((0.0, [4.5, 0.5, 0.5, 0.5]), (math.pi / 2, [0.5, 0.5, 0.5, 4.5])):  # east, north, west, south
        for compiled in (True, False):
            senses.use_compiled = compiled
            rays, _, _ = senses.sense(static, np.array([[0.5, 1.5]]), np.array([0.3]), np.array([heading]), *empty)
            np.testing.assert_allclose(rays[0], want, rtol=0, atol=1e-9)
