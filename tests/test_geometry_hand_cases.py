"""marl.geometry on cases worked by hand, at the edges of each test: the slab test's nudged inverses,
rays that start on a circle's rim or graze it, rays that start on a segment or run along it,
rotated rectangles with unequal half extents (corners, edges, point distances), and the edge
columns the senses build, with the dtypes they hand back. The numbers come from the geometry,
not from the functions."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from marl.geometry import (
    box_edge_columns,
    inverse_directions,
    line_of_sight,
    point_rectangle_distances,
    ray_box_distances,
    ray_circle_distances,
    ray_segment_distances,
    rectangle_corners,
    rectangle_edges,
)

NO_BOXES = np.zeros((0, 4))


# --- the slab test's inverses -----------------------------------------------------------------


def test_inverse_directions_nudges_only_components_smaller_than_1e_12_and_keeps_the_others_sign():
    """Zeros and components below 1e-12 in size become +1e-12 (inverse +1e12); a component of exactly
    -1e-12 is kept, so its inverse stays negative."""
    got = inverse_directions(np.array([[0.0, -0.0], [1e-13, -1e-13], [1e-12, -1e-12], [2.0, -0.5]]))
    big = 1.0 / 1e-12
    assert got.tolist() == [[big, big], [big, big], [big, -big], [0.5, -2.0]]


def test_a_ray_leaning_west_by_1e_12_per_metre_leaves_a_thin_box_before_reaching_its_far_part():
    """Direction (-1e-12, 1) from the origin: at depth y the ray is at x = -1e-12 y. The box x in
    [-5e-12, 1] is left through its west side at y = 5, so the part y in [6, 10] is missed; the part
    y in [2, 10] is entered at y = 2 (where x = -2e-12 is inside)."""
    origins = np.zeros((2, 2))
    directions = np.array([[-1e-12, 1.0]] * 2)
    boxes_far, boxes_near = np.array([[-5e-12, 6.0, 1.0, 10.0]]), np.array([[-5e-12, 2.0, 1.0, 10.0]])
    assert ray_box_distances(origins[:1], directions[:1], boxes_far, 20.0).tolist() == [20.0]
    assert ray_box_distances(origins[:1], directions[:1], boxes_near, 20.0).tolist() == pytest.approx([2.0])


def test_ray_box_distances_uses_a_precomputed_inverse_as_given():
    """RayFan and the fort checks pass the inverse they computed once; the slab test then works from
    it alone (the directions are not inverted again), here the inverse of east for a box 3 m east."""
    origins = np.array([[0.0, 0.0]])
    east_inverse = inverse_directions(np.array([[1.0, 0.0]]))
    box = np.array([[3.0, -1.0, 4.0, 1.0]])
    assert ray_box_distances(origins, np.array([[1.0, 0.0]]), box, 10.0, east_inverse).tolist() == [3.0]
    placeholder = np.zeros((1, 2))  # not read when the inverse is given
    assert ray_box_distances(origins, placeholder, box, 10.0, east_inverse).tolist() == [3.0]


# --- rays against circles -----------------------------------------------------------------------


def test_a_ray_starting_on_a_circles_rim_reads_zero_whichever_way_it_points():
    """The rim counts as inside: from (1, 0) on the unit circle about the origin, east (away), west
    (in) and north (along the tangent) all report 0."""
    origins = np.array([[1.0, 0.0]] * 3)
    directions = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, -1.0]])
    got = ray_circle_distances(origins, directions, np.array([[0.0, 0.0]]), np.array([1.0]), 5.0)
    assert got.tolist() == [0.0, 0.0, 0.0]


def test_a_ray_tangent_to_a_circle_hits_it_at_the_touching_point():
    """From (-3, 0) east, the unit circle about (0, 1) touches the ray at (0, 0): a hit at 3. A circle
    a hair further off (about (0, 1 + 1e-9)) is missed."""
    origins = np.array([[-3.0, 0.0]])
    east = np.array([[1.0, 0.0]])
    touching = ray_circle_distances(origins, east, np.array([[0.0, 1.0]]), np.array([1.0]), 10.0)
    assert touching.tolist() == [3.0]
    clear = ray_circle_distances(origins, east, np.array([[0.0, 1.0 + 1e-9]]), np.array([1.0]), 10.0)
    assert clear.tolist() == [10.0]


# --- rays against segments ----------------------------------------------------------------------


def test_a_ray_starting_on_a_segment_hits_it_at_distance_zero():
    """From (2, 0), on the segment x = 2 between y = -1 and 1, east and west both read 0; from (1, 0)
    east it is 1 away, west it is behind (the range, 5)."""
    origins = np.array([[2.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    directions = np.array([[1.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])
    got = ray_segment_distances(origins, directions, np.array([[2.0, -1.0]]), np.array([[2.0, 1.0]]), 5.0)
    assert got.tolist() == [0.0, 0.0, 1.0, 5.0]


def test_parallel_and_collinear_segments_miss_without_floating_point_warnings():
    """East from the origin: a segment along y = 1 (parallel: 1 / 0) and one along the ray itself on
    y = 0 (collinear: 0 * inf) both miss, silently; a crossing one at x = 4 is hit."""
    origins = np.zeros((1, 2))
    east = np.array([[1.0, 0.0]])
    starts = np.array([[0.0, 1.0], [1.0, 0.0], [4.0, -1.0]])
    ends = np.array([[5.0, 1.0], [2.0, 0.0], [4.0, 1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ray_segment_distances(origins, east, starts[:2], ends[:2], 7.0).tolist() == [7.0]
        assert ray_segment_distances(origins, east, starts, ends, 7.0).tolist() == [4.0]
        assert line_of_sight(np.zeros((1, 2)), np.array([[3.0, 0.0]]), NO_BOXES, starts[:2], ends[:2]).tolist() == [True]


def test_the_skip_mask_may_be_given_as_zeros_and_ones():
    """``skip`` is read as booleans: 1 skips the pair, 0 keeps it, whether bools or integers."""
    origins = np.array([[0.0, 0.0], [0.0, 1.0]])
    east = np.array([[1.0, 0.0], [1.0, 0.0]])
    starts, ends = np.array([[3.0, -1.0]]), np.array([[3.0, 2.0]])  # crosses both rays at x = 3
    for skip in (np.array([[1], [0]]), [[1], [0]], np.array([[True], [False]])):
        assert ray_segment_distances(origins, east, starts, ends, 9.0, skip).tolist() == [9.0, 3.0]
    targets = np.array([[5.0, 0.0], [5.0, 1.0]])
    assert line_of_sight(origins, targets, NO_BOXES, starts, ends, np.array([[1], [0]])).tolist() == [True, False]


# --- rotated rectangles -------------------------------------------------------------------------

CENTRE = np.array([[1.0, 2.0]])
HALF = np.array([[2.0, 0.5]])  # 4 m along the box's own x, 1 m across


def test_rectangle_corners_and_edges_of_a_long_box_unturned_and_turned_a_quarter():
    """Half extents (2, 0.5) about (1, 2): unturned, corners (-1, 1.5), (3, 1.5), (3, 2.5), (-1, 2.5);
    turned by pi/2 (Pymunk's angle: local x goes to world y) the long side runs along y."""
    flat = rectangle_corners(CENTRE, np.array([0.0]), HALF)
    assert flat.shape == (1, 4, 2)
    assert flat[0].tolist() == [[-1.0, 1.5], [3.0, 1.5], [3.0, 2.5], [-1.0, 2.5]]
    turned = rectangle_corners(CENTRE, np.array([math.pi / 2]), HALF)
    np.testing.assert_allclose(turned[0], [[1.5, 0.0], [1.5, 4.0], [0.5, 4.0], [0.5, 0.0]], rtol=0, atol=1e-12)
    starts, ends = rectangle_edges(np.vstack([CENTRE, CENTRE + 10.0]), np.array([0.0, 0.0]), np.vstack([HALF, HALF]))
    assert starts.shape == ends.shape == (8, 2)
    assert starts[:4].tolist() == flat[0].tolist()
    assert ends[:4].tolist() == [[3.0, 1.5], [3.0, 2.5], [-1.0, 2.5], [-1.0, 1.5]]  # corner k to k + 1
    assert (starts[4:] - starts[:4]).tolist() == [[10.0, 10.0]] * 4  # edges 4..7 are box 1's


@pytest.mark.parametrize("dtype", [np.int64, np.float32, np.longdouble])
def test_rectangle_corners_are_float64_whatever_the_half_extents_type(dtype):
    got = rectangle_corners(CENTRE, np.array([0.0]), np.array([[2, 1]], dtype=dtype))
    assert got.dtype == np.float64
    assert got[0].tolist() == [[-1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [-1.0, 3.0]]


def test_point_rectangle_distances_to_a_long_box_unturned_and_turned():
    """Box half extents (2, 0.5) about (1, 2). Unturned: (5, 1) is 2 east and 0.5 north of the corner
    (3, 1.5), sqrt(4.25) away; (1, 4) is 1.5 south of the long side; (2, 2) is inside (0). Turned a
    quarter (x in [0.5, 1.5], y in [0, 4]): (5, 1) is 3.5 east of it, (1, 4) on its end, (2, 2) 0.5 east
    of the side, (1, 5) 1 beyond the end."""
    points = np.array([[5.0, 1.0], [1.0, 4.0], [2.0, 2.0], [1.0, 5.0]])
    flat = point_rectangle_distances(points, CENTRE, np.array([0.0]), HALF)
    assert flat.shape == (4, 1)
    assert flat[:, 0].tolist() == pytest.approx([math.sqrt(4.25), 1.5, 0.0, 2.5])
    turned = point_rectangle_distances(points, CENTRE, np.array([math.pi / 2]), HALF)
    assert turned[:, 0].tolist() == pytest.approx([3.5, 0.0, 0.5, 1.0], abs=1e-12)


# --- edge columns of the senses -----------------------------------------------------------------


def test_box_edge_columns_of_a_long_box_run_corner_to_corner():
    """Edge k starts at corner k and runs along +2u, +2v, -2u, -2v: for the unturned (2, 0.5) box about
    (1, 2), from (-1, 1.5) by (4, 0), from (3, 1.5) by (0, 1), from (3, 2.5) by (-4, 0), from
    (-1, 2.5) by (0, -1). Ten copies (numpy's path beyond 8 boxes) give the same, to rounding."""
    px, py, ex, ey = box_edge_columns(CENTRE, np.array([0.0]), HALF)
    assert all(col.shape == (4, 1) and col.dtype == np.float64 for col in (px, py, ex, ey))
    assert np.hstack([px, py, ex, ey]).tolist() == [
        [-1.0, 1.5, 4.0, 0.0], [3.0, 1.5, 0.0, 1.0], [3.0, 2.5, -4.0, 0.0], [-1.0, 2.5, 0.0, -1.0],
    ]  # fmt: skip
    many = box_edge_columns(np.repeat(CENTRE, 10, axis=0), np.zeros(10), np.repeat(HALF, 10, axis=0))
    assert all(col.shape == (40, 1) for col in many)
    np.testing.assert_allclose(np.hstack(many), np.tile(np.hstack([px, py, ex, ey]), (10, 1)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("dtype", [np.int64, np.float32, np.longdouble])
def test_box_edge_columns_are_float64_whatever_the_input_type(dtype):
    """An env's few boxes given as integers, float32 or long doubles: the columns are float64."""
    cols = box_edge_columns(np.array([[1, 2]], dtype=dtype), np.array([0], dtype=dtype), np.array([[2, 1]], dtype=dtype))
    assert [col.dtype for col in cols] == [np.float64] * 4
    assert np.hstack(cols)[0].tolist() == [-1.0, 1.0, 4.0, 0.0]


def test_box_edge_columns_of_up_to_eight_boxes_are_each_boxs_own_to_the_bit():
    """With an env's few boxes (up to 8) the columns are worked in Python floats box by box, as the
    compiled kernel works them: corner k is c + su_k u + sv_k v added left to right, so each box's
    four edges are bit for bit those of the box alone, and those of that formula."""
    rng = np.random.default_rng(5)
    centres, angles, half = rng.uniform(0, 10, (8, 2)), rng.uniform(-3, 3, 8), rng.uniform(0.2, 1.0, (8, 2))
    together = np.hstack(box_edge_columns(centres, angles, half))
    for k in range(8):
        alone = np.hstack(box_edge_columns(centres[k : k + 1], angles[k : k + 1], half[k : k + 1]))
        assert together[4 * k : 4 * k + 4].tobytes() == alone.tobytes()
        (cx, cy), (hx, hy) = centres[k].tolist(), half[k].tolist()
        c, s = math.cos(angles[k]), math.sin(angles[k])
        ux, uy, vx, vy = c * hx, s * hx, -s * hy, c * hy
        for corner, (su, sv) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)]):
            assert together[4 * k + corner, 0] == cx + su * ux + sv * vx
            assert together[4 * k + corner, 1] == cy + su * uy + sv * vy
