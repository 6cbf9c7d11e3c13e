"""The grid-bucketed ray and neighbour kernels of :mod:`marl.kernels` give the all-pairs results.

The kernels walk a uniform grid instead of testing every pair of robots. They are held
(1) bitwise to an all-pairs reference compiled here from the loops the kernels replaced,
(2) to the numpy twins (:meth:`marl.sensing.RayFan.cast_numpy` to 1e-12, the warehouse's
neighbour features exactly), on seeded fleets of up to 200 robots: spread out, packed in a
corner, on a lattice (ties, centres on cell borders), in a row, on top of each other,
outside the plan, with rays longer than the scene; and (3) end to end on a 96-robot
``large`` warehouse, where the kernels and the numpy twins play the same episode.
"""

import math

import numpy as np
import pytest
from numba import njit

from envs import warehouse_v0
from marl import kernels
from marl.sensing import RayFan


@njit(cache=False)
def all_pairs_rays(centres, radii, directions, n_rays, max_range):
    """Every ray against every other robot's circle: the loop the grid replaced, operation for operation."""
    n = centres.shape[0]
    out = np.empty((n, n_rays))
    for i in range(n):
        for k in range(n_rays):
            dx, dy = directions[i * n_rays + k, 0], directions[i * n_rays + k, 1]
            best = math.inf
            for j in range(n):
                if j == i:
                    continue
                cx = centres[j, 0] - centres[i, 0]
                cy = centres[j, 1] - centres[i, 1]
                bb = cx * dx + cy * dy
                c = cx * cx + cy * cy - radii[j] * radii[j]
                disc = bb * bb - c
                if disc < 0.0:
                    continue
                t = 0.0 if c <= 0.0 else bb - math.sqrt(disc)
                if t >= 0.0 and t < best:
                    best = t
            out[i, k] = min(best, max_range)
    return out


def neighbours_by_sorting(pos, k, span):
    """The k nearest others by a stable sort of the full distance matrix (ties to the lower index)."""
    n = len(pos)
    feats = np.zeros((n, k, 3))
    if n > 1:
        rel = pos[None, :, :] - pos[:, None, :]
        dist = np.einsum("ijk,ijk->ij", rel, rel)
        np.fill_diagonal(dist, np.inf)
        m = min(k, n - 1)
        order = np.argsort(dist, axis=1, kind="stable")[:, :m]
        feats[:, :m, :2] = np.clip(rel[np.arange(n)[:, None], order] / span, -1.0, 1.0)
        feats[:, :m, 2] = 1.0
    return feats.reshape(n, 3 * k)


class Walls:
    """The one attribute :meth:`RayFan.cast` reads from an arena."""

    def __init__(self, boxes):
        self.static_boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)


def fleet(rng: np.random.Generator, kind: str, n: int) -> np.ndarray:
    if kind == "spread":
        return rng.uniform(0.0, rng.uniform(2.0, 40.0), (n, 2))
    if kind == "corner":  # a dense cluster in a large, empty scene
        return np.vstack([rng.uniform(0.0, 2.0, (n - 1, 2)), [[30.0, 12.0]]])[:n]
    if kind == "lattice":  # many equal distances, centres on cell borders
        return np.floor(rng.uniform(0.0, 8.0, (n, 2)) * 2.0) / 2.0
    if kind == "row":  # all on one line: a grid one cell high
        return np.stack([rng.uniform(0.0, 20.0, n), np.full(n, 3.5)], axis=1)
    if kind == "stacked":  # pairs on the same spot: rays start inside other circles
        half = rng.uniform(0.0, 10.0, ((n + 1) // 2, 2))
        return np.repeat(half, 2, axis=0)[:n]
    if kind == "outside":  # robots shoved off the plan, negative coordinates included
        return rng.uniform(-5.0, 5.0, (n, 2))
    raise ValueError(kind)


KINDS = ("spread", "corner", "lattice", "row", "stacked", "outside")


@pytest.mark.parametrize("kind", KINDS)
def test_ray_kernel_equals_all_pairs_and_the_numpy_twin(kind):
    rng = np.random.default_rng(KINDS.index(kind))
    walls = Walls([[0.0, 0.0, 1.0, 1.0], [5.0, 5.0, 6.0, 9.0], [-3.0, 2.0, -2.5, 4.0]])
    hits = 0
    for n in (1, 2, 3, 7, 24, 60, 120, 200):
        n_rays = int(rng.integers(1, 17))
        max_range = float(rng.choice([0.5, 3.0, 5.0, 60.0]))  # 60: longer than any scene
        fan = RayFan(n, n_rays, max_range)
        centres = fleet(rng, kind, n)
        radii = rng.uniform(0.1, 0.6, n) if kind != "lattice" else np.full(n, 0.35)
        static, robots = fan.cast(walls, centres, radii)
        static_ref, robots_ref = fan.cast_numpy(walls, centres, radii)
        np.testing.assert_array_equal(robots, all_pairs_rays(centres, radii, fan.directions, n_rays, max_range))
        np.testing.assert_allclose(robots, robots_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(static, static_ref, rtol=0, atol=1e-12)
        hits += int((robots < max_range).sum())
    assert hits > 20  # rays did hit robots, near and far


def test_rays_along_the_grid_lines_and_from_inside_other_robots():
    """Axis-aligned rays (4 a robot) on a lattice whose cells the rays run along, and overlapping robots."""
    centres = np.array([[x, y] for y in (0.5, 1.5, 2.5) for x in (0.5, 1.5, 2.5, 3.5)] + [[1.5, 1.5], [1.7, 1.5]])
    radii = np.full(len(centres), 0.35)
    fan = RayFan(len(centres), 4, 5.0)
    _, robots = fan.cast(Walls([[10.0, 10.0, 11.0, 11.0]]), centres, radii)
    np.testing.assert_array_equal(robots, all_pairs_rays(centres, radii, fan.directions, 4, 5.0))
    assert robots[0].tolist() == pytest.approx([1.0 - 0.35, 5.0, 5.0, 1.0 - 0.35])  # east, north (off), west (off), south
    assert robots[len(centres) - 1].tolist() == [0.0] * 4  # starts inside the robot it overlaps


@pytest.mark.parametrize("kind", KINDS)
def test_neighbour_kernel_equals_the_sorted_selection_ties_included(kind):
    rng = np.random.default_rng(10 + KINDS.index(kind))
    for n in (1, 2, 3, 5, 24, 60, 120, 200):
        pos = fleet(rng, kind, n)
        for k in (0, 1, 3, 7):
            np.testing.assert_array_equal(kernels.nearest_neighbours(pos, k, 34.0), neighbours_by_sorting(pos, k, 34.0))


def test_neighbour_ties_go_to_the_lower_index_across_cells():
    """Four robots equidistant from robot 0, in different cells, listed in scrambled index order."""
    pos = np.array([[5.0, 5.0], [5.0, 7.0], [3.0, 5.0], [7.0, 5.0], [5.0, 3.0]] + [[0.25 * i, 9.5] for i in range(40)])
    out = kernels.nearest_neighbours(pos, 3, 10.0)
    np.testing.assert_array_equal(out, neighbours_by_sorting(pos, 3, 10.0))
    assert out[0].tolist() == [0.0, 0.2, 1.0, -0.2, 0.0, 1.0, 0.2, 0.0, 1.0]  # robots 1, 2 and 3; robot 4 ties but comes last


def test_96_robots_on_large_play_the_numpy_twins_episode():
    runs = {}
    for use_compiled in (True, False):
        env = warehouse_v0.parallel_env(layout="large", n_robots=96, max_cycles=40)
        env.use_compiled = use_compiled
        rng = np.random.default_rng(5)
        trace = [env.reset(seed=1)]
        while env.agents:
            trace.append(env.step({a: int(rng.integers(5)) for a in env.agents}))
        runs[use_compiled] = (trace, env.kpis())
    (fast, fast_kpis), (reference, reference_kpis) = runs[True], runs[False]
    assert fast_kpis == reference_kpis and fast_kpis["collisions"] > 0
    for step_fast, step_reference in zip(fast, reference, strict=True):
        for agent, obs in step_reference[0].items():
            np.testing.assert_allclose(step_fast[0][agent], obs, rtol=0, atol=1e-6)  # the rays' rounding only
        assert step_fast[1:] == step_reference[1:]
