"""Floor-plan parsing, validation, geometry helpers and built-in layouts."""

import numpy as np
import pytest

from marl import floorplan as fp


def test_parse_strips_indentation_and_blank_lines():
    plan = fp.parse("""

        C.M
        .#.

    """)
    assert plan.rows == ("C.M", ".#.")
    assert (plan.height, plan.width) == (2, 3)
    assert plan.walls.tolist() == [[False, False, False], [False, True, False]]


def test_cells_and_free_cells_in_reading_order():
    plan = fp.parse(["C#M", "R.."])
    assert plan.cells("C") == [(0, 0)]
    assert plan.cells("CM") == [(0, 0), (0, 2)]
    assert plan.free_cells == [(0, 0), (0, 2), (1, 0), (1, 1), (1, 2)]


@pytest.mark.parametrize(
    "rows, message",
    [
        ([], "at least one row"),
        (["C.M", ".."], "same length"),
        (["C.X"], "unknown cell character 'X' at row 0, column 2"),
    ],
)
def test_malformed_plans_raise_clear_errors(rows, message):
    with pytest.raises(ValueError, match=message):
        fp.parse(rows)


def test_extra_chars_allow_gridworld_terminals():
    plan = fp.parse(["..+", ".#-"], extra_chars="+-")
    assert plan.cells("+-") == [(0, 2), (1, 2)]


def test_unknown_builtin_lists_the_known_names():
    with pytest.raises(ValueError, match=r"unknown layout 'nope'.*garment.*large.*tiny"):
        fp.builtin("nope")


def test_distance_map_is_bfs_path_length_around_walls():
    plan = fp.parse(["C#.", "...", ])
    dist = plan.distance_map(plan.cells("C"))
    # (0,2) is 4 steps away going around the wall at (0,1).
    assert dist.tolist() == [[0, -1, 4], [1, 2, 3]]


def test_wall_rectangles_merge_runs_and_rows():
    plan = fp.parse([".###.", ".###.", "....#"])
    rects = plan.wall_rectangles.tolist()
    assert sorted(rects) == [[1.0, 0.0, 4.0, 2.0], [4.0, 2.0, 5.0, 3.0]]
    # The rectangles cover exactly the wall cells.
    covered = np.zeros_like(plan.walls)
    for x0, y0, x1, y1 in rects:
        covered[int(y0):int(y1), int(x0):int(x1)] = True
    assert (covered == plan.walls).all()


@pytest.mark.parametrize("name", fp.builtin_names())
def test_every_builtin_layout_parses_with_its_merged_walls_exact(name):
    plan = fp.builtin(name)
    covered = np.zeros_like(plan.walls)
    for x0, y0, x1, y1 in plan.wall_rectangles:
        covered[int(y0):int(y1), int(x0):int(x1)] = True
    assert (covered == plan.walls).all()


def test_large_layout_has_room_for_32_robots():
    assert len(fp.builtin("large").cells("R")) >= 32


def test_cell_centre_and_cell_of_round_trip():
    assert fp.cell_centre((2, 3)) == (3.5, 2.5)
    assert fp.cell_of(3.5, 2.5) == (2, 3)
    assert fp.cell_of(3.99, 2.01) == (2, 3)


def test_load_tells_one_row_plans_from_layout_names():
    assert fp.load("C..M").rows == ("C..M",)
    assert fp.load("tiny").name == "tiny"
    with pytest.raises(ValueError, match="unknown layout 'garmnet'"):
        fp.load("garmnet")
