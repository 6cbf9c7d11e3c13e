"""Floor-plan parsing, validation, geometry helpers and built-in layouts."""

import numpy as np
import pytest

from envs.hide_and_seek import layouts as hide_and_seek_layouts
from envs.warehouse import layouts as warehouse_layouts
from marl import floorplan as fp

WAREHOUSE = warehouse_layouts.CHARS


def test_parse_strips_indentation_and_blank_lines():
    plan = fp.parse("""

        C.M
        .#.

    """, extra_chars=WAREHOUSE)
    assert plan.rows == ("C.M", ".#.")
    assert (plan.height, plan.width) == (2, 3)
    assert plan.walls.tolist() == [[False, False, False], [False, True, False]]


def test_cells_and_free_cells_in_reading_order():
    plan = fp.parse(["C#M", "R.."], extra_chars=WAREHOUSE)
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
        fp.parse(rows, extra_chars=WAREHOUSE)


def test_the_core_knows_floor_and_wall_only_and_each_env_adds_its_characters():
    """No env's character is the core's: a warehouse station is unknown to a bare plan."""
    assert fp.BASE_CHARS == {".", "#"}
    with pytest.raises(ValueError, match=r"unknown cell character 'C' at row 0, column 0; allowed characters are '#\.'"):
        fp.parse(["C.M"])
    assert fp.parse(["H.S", "B.."], extra_chars=hide_and_seek_layouts.CHARS).cells("B") == [(1, 0)]
    with pytest.raises(ValueError, match="unknown cell character 'C'"):
        fp.parse(["C.M"], extra_chars=hide_and_seek_layouts.CHARS)


def test_each_env_names_only_its_own_layouts():
    with pytest.raises(ValueError, match=r"unknown layout 'quadrant'; built-in layouts are \['garment', 'large', 'tiny'\]"):
        warehouse_layouts.resolve("quadrant")
    with pytest.raises(ValueError, match=r"unknown layout 'garment'; layouts are \['rooms', 'quadrant'\]"):
        hide_and_seek_layouts.resolve("garment")


def test_extra_chars_allow_gridworld_terminals():
    plan = fp.parse(["..+", ".#-"], extra_chars="+-")
    assert plan.cells("+-") == [(0, 2), (1, 2)]


def test_unknown_builtin_lists_the_known_names():
    with pytest.raises(ValueError, match=r"unknown layout 'nope'.*garment.*large.*tiny"):
        warehouse_layouts.builtin("nope")


def test_distance_map_is_bfs_path_length_around_walls():
    plan = fp.parse(["C#.", "...", ], extra_chars=WAREHOUSE)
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


@pytest.mark.parametrize("name", warehouse_layouts.names())
def test_every_builtin_layout_parses_with_its_merged_walls_exact(name):
    plan = warehouse_layouts.builtin(name)
    covered = np.zeros_like(plan.walls)
    for x0, y0, x1, y1 in plan.wall_rectangles:
        covered[int(y0):int(y1), int(x0):int(x1)] = True
    assert (covered == plan.walls).all()


def test_large_layout_has_room_for_32_robots():
    assert len(warehouse_layouts.builtin("large").cells("R")) >= 32


def test_cell_centre_and_cell_of_round_trip():
    assert fp.cell_centre((2, 3)) == (3.5, 2.5)
    assert fp.cell_of(3.5, 2.5) == (2, 3)
    assert fp.cell_of(3.99, 2.01) == (2, 3)


def test_load_tells_one_row_plans_from_layout_names():
    assert warehouse_layouts.resolve("C..M").rows == ("C..M",)
    assert warehouse_layouts.resolve("tiny").name == "tiny"
    with pytest.raises(ValueError, match="unknown layout 'garmnet'"):
        warehouse_layouts.resolve("garmnet")
