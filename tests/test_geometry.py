"""marl.geometry against cases worked by hand: heading vectors (y grows south), sight cones, lines of
sight past static boxes and movable edges, rays against segments. The kernels are checked against these
functions elsewhere; here the functions themselves are pinned by numbers from outside."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl.geometry import heading_vectors, in_cone, line_of_sight, ray_segment_distances


def test_heading_vectors_turn_from_east_towards_north_on_the_page():
    got = heading_vectors([0, math.pi / 2, math.pi, 3 * math.pi / 2])  # ints and floats: float vectors
    np.testing.assert_allclose(got, [[1, 0], [0, -1], [-1, 0], [0, 1]], atol=1e-15)
    assert got.shape == (4, 2) and got.dtype == np.float64
    assert heading_vectors(np.array([0], dtype=np.int64)).dtype == np.float64
    assert heading_vectors(np.zeros((2, 3))).shape == (2, 3, 2)  # the vector is the last axis


def test_in_cone_takes_the_direction_from_origin_to_target():
    origins = np.array([[5.0, 5.0]] * 6)
    headings = np.zeros(6)  # facing east
    targets = np.array([
        [7.0, 5.0],  # straight ahead
        [3.0, 5.0],  # behind
        [7.0, 3.0],  # 45 degrees to the north-east: on the cone's edge (half angle 45)
        [7.0, 2.9],  # just outside it
        [5.0, 5.0],  # the origin itself: seen
        [9.5, 5.0],  # ahead, beyond the range of 4
    ])
    got = in_cone(origins, headings, targets, math.pi / 4 + 1e-12, max_range=4.0)
    assert got.tolist() == [True, False, True, False, True, False]
    north = in_cone(origins, np.full(6, math.pi / 2), targets, math.pi / 4 + 1e-12)
    assert north.tolist() == [False, False, True, True, True, False]  # facing north (y falls): the two north-east ones
    assert in_cone(origins[:1], headings[:1], np.array([[9.0, 5.0]]), 0.1, max_range=4.0).tolist() == [True]  # at the range


def test_line_of_sight_is_cut_by_boxes_and_segments_between_the_two_points_only():
    wall = np.array([[4.0, 0.0, 5.0, 10.0]])  # x in [4, 5]
    origins = np.array([[1.0, 5.0], [1.0, 5.0], [6.0, 5.0], [1.0, 5.0], [2.0, 2.0]])
    targets = np.array([[8.0, 5.0], [3.0, 5.0], [9.0, 1.0], [4.0, 5.0], [2.0, 2.0]])
    got = line_of_sight(origins, targets, wall)
    assert got.tolist() == [False, True, True, True, True]  # through it; short of it; beyond it; touching it; the point itself
    edge_s, edge_e = np.array([[2.0, 0.0]]), np.array([[2.0, 9.0]])  # a movable edge at x = 2
    cut = line_of_sight(origins, targets, np.zeros((0, 4)), edge_s, edge_e)
    assert cut.tolist() == [False, False, True, False, True]
    skip = np.array([[True], [False], [False], [False], [False]])  # pair 0 ignores the edge (its target's own)
    assert line_of_sight(origins, targets, np.zeros((0, 4)), edge_s, edge_e, skip).tolist() == [True, False, True, False, True]


def test_ray_segment_distances_with_no_segments_or_some():
    origins = np.array([[0.0, 0.0], [0.0, 1.0]])
    east = np.array([[1.0, 0.0], [1.0, 0.0]])
    none = ray_segment_distances(origins, east, np.zeros((0, 2)), np.zeros((0, 2)), 7.5)
    assert none.tolist() == [7.5, 7.5]
    one = ray_segment_distances(origins[:1], east[:1], np.array([[3.0, -1.0]]), np.array([[3.0, 1.0]]), 10.0)
    assert one.tolist() == pytest.approx([3.0])
    far = ray_segment_distances(origins, east, np.array([[3.0, -1.0], [2.0, 0.5]]), np.array([[3.0, 0.5], [2.0, 2.0]]),
                                np.array([10.0, 1.5]))
    assert far.tolist() == pytest.approx([3.0, 1.5])  # ray 1 hits x = 2 at 2.0, capped at its own range 1.5


def test_short_sight_lines_and_exact_edges():
    """Under a metre the sight line still runs from origin to target, at unit speed: a thin box 0.7 along a
    0.8 m line to the south blocks it (a line taken east, or measured in units of the line's own length,
    would pass); a target straight ahead lies in a cone of half angle 0 (the edge belongs to the cone)."""
    box = np.array([[0.5, 5.7, 1.5, 5.75]])
    assert line_of_sight(np.array([[1.0, 5.0]]), np.array([[1.0, 5.8]]), box).tolist() == [False]
    assert line_of_sight(np.array([[1.0, 5.0]]), np.array([[1.0, 5.6]]), box).tolist() == [True]
    assert in_cone(np.array([[0.0, 0.0]]), np.zeros(1), np.array([[2.0, 0.0]]), 0.0).tolist() == [True]
