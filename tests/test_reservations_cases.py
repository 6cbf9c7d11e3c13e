"""policies.warehouse.cooperative_astar: the space-time search against a reservation table, case by case;
the distances and value iteration behind the heuristic, and the search where moves are refused, shortest
paths tie, or a cheaper way to a queued node turns up.

Hand-solved cases on tiny floor plans (cells are ``row * width + col``; moves are tried stay, north,
south, west, east).
"""

from __future__ import annotations

import numpy as np

from marl.floorplan import parse
from policies.warehouse.cooperative_astar import SearchResult, SpaceTimeGrid


def grid(rows, slip=0.0, robot_weight=2.0, follow_cost=0.0):
    return SpaceTimeGrid(parse(rows), slip=slip, wall_weight=1.0, robot_weight=robot_weight, follow_cost=follow_cost)


def goal_at(g, *cells):
    goal = np.zeros(g.n_cells, dtype=bool)
    goal[list(cells)] = True
    return goal


def search(g, start, goal, table=None, window=10, heuristic=None, costs=None, allow_following=True, max_expansions=10_000):
    return g.search(0, start, 0, window, goal, heuristic, costs, table or {}, {}, allow_following, max_expansions)


def test_moves_list_the_free_side_cells_a_slip_lands_in():
    g = grid(["...", "...", "..."])
    sides = {v: set(s) for _, v, s in g.moves[4]}
    assert sides == {4: set(), 5: {1, 7}, 3: {1, 7}, 1: {3, 5}, 7: {3, 5}}


def test_deterministic_distance_counts_the_moves_to_enter_a_goal():
    g = grid(["....."])
    np.testing.assert_array_equal(g._deterministic_distance(goal_at(g, 4)), [4, 3, 2, 1, 2])


def test_a_loose_tolerance_stops_value_iteration_after_one_sweep_from_the_distances():
    g = grid(["..."], slip=0.1)
    np.testing.assert_allclose(g.expected_cost_to_enter(goal_at(g, 2), tol=1e9), [2.4, 1.4, 2.4], atol=1e-12)


def test_step_costs_price_a_move_by_the_slips_it_risks():
    g = grid(["..."], slip=0.1)
    goal = goal_at(g, 2)
    J = g.expected_cost_to_enter(goal)
    costs = g.step_costs(goal, J)
    priced = {(u, v): c for u in range(3) for (_, v, _), c in zip(g.moves[u], costs[u])}
    expected = {(0, 0): 1.0, (0, 1): 1.5, (1, 1): 1.0, (1, 2): 1.5, (1, 0): 0.9, (2, 2): 1.0, (2, 1): 1.5}
    assert priced.keys() == expected.keys()
    for key, value in expected.items():
        assert priced[key] == np.float64(value) or abs(priced[key] - value) < 1e-8, key


def test_a_path_that_enters_the_goal_reports_the_step_and_its_expansions():
    g = grid(["..."])
    goal = goal_at(g, 2)
    h = list(g._deterministic_distance(goal))
    assert search(g, 0, goal, heuristic=h) == SearchResult([0, 1, 2], 2, 2)
    assert search(g, 1, goal, heuristic=h) == SearchResult([1, 2], 1, 1)
    assert search(g, 0, goal, heuristic=h, max_expansions=2) is not None
    assert search(g, 0, goal, heuristic=h, max_expansions=1) is None


def test_window_1_plans_exactly_the_step_that_executes():
    g = grid(["...."])
    goal = goal_at(g, 3)
    h = list(g._deterministic_distance(goal))
    assert search(g, 0, goal, heuristic=h, window=1) == SearchResult([0, 1], None, 1)
    assert search(g, 2, goal, heuristic=h, window=1).cells == [2, 3]
    assert search(g, 2, goal, heuristic=h, window=1).goal_step == 1


def test_without_a_heuristic_each_space_time_node_is_expanded_once():
    g = grid(["..", ".."])
    result = search(g, 0, goal_at(g), window=3)
    assert len(result.cells) == 4 and result.goal_step is None
    assert result.expanded == 1 + 3 + 4


def test_move_prices_steer_the_path():
    g = grid(["...", "..."])
    costs = [[1.0] * len(m) for m in g.moves]
    costs[0] = [10.0 if v == 1 else 1.0 for _, v, _ in g.moves[0]]
    assert search(g, 0, goal_at(g, 2), costs=costs).cells == [0, 3, 4, 1, 2]
    assert search(g, 0, goal_at(g, 2)).cells == [0, 1, 2]


def test_an_idle_robot_parks_or_drifts_down_its_heuristic():
    g = grid(["...."])
    assert search(g, 1, None, window=3).cells == [1, 1, 1, 1]
    assert search(g, 0, None, window=3, heuristic=[3.0, 2.0, 1.0, 0.0]).cells == [0, 1, 2, 3]


def test_a_blocked_robot_waits_rather_than_take_a_longer_detour_only_when_cheaper():
    # the lane's next cell is held for steps 0..3; a detour through the lower lane costs 5, waiting 6
    g = grid(["....", "...."])
    table = {t * g.n_cells + 1: 1 for t in range(4)}
    assert search(g, 0, goal_at(g, 3), table=table).cells == [0, 4, 5, 6, 2, 3]


LEADER = {t * 6 + cell: 1 for t, cell in enumerate([1, 2, 3, 4, 5])} | {t * 6 + 5: 1 for t in range(5, 12)}


def test_following_is_allowed_at_its_price_or_forbidden():
    g = grid(["......"], follow_cost=0.0)
    assert search(g, 0, goal_at(g, 4), table=LEADER).cells == [0, 1, 2, 3, 4]
    assert search(g, 0, goal_at(g, 4), table=LEADER, allow_following=False).cells == [0, 0, 1, 2, 3, 4]
    priced = grid(["......"], follow_cost=0.5)
    result = search(priced, 0, goal_at(priced, 4), table=LEADER)
    assert result.cells == [0, 0, 1, 2, 3, 4] and result.goal_step == 5


def test_a_swap_through_a_reserved_robot_is_never_planned():
    g = grid(["....", "...."])
    table = {0 * 8 + 1: 1, 1 * 8 + 2: 1} | {t * 8 + 3: 1 for t in range(2, 12)}
    path = search(g, 2, goal_at(g, 0), table=table).cells
    assert path[1] != 1 and path[-1] == 0, path


def test_a_reserved_robot_beside_a_move_adds_its_slip_price():
    # price 1.5 per side robot: held below the last move at the step before it -> wait a step
    g = grid(["...", "..."], slip=0.1, robot_weight=15.0)
    assert search(g, 0, goal_at(g, 2), table={1 * 6 + 4: 1}).cells == [0, 0, 1, 2]
    assert search(g, 0, goal_at(g, 2), table={1 * 6 + 4: 0}).cells == [0, 1, 2]  # its own reservation
    # price 3, held at the step the last move ends -> wait two steps
    g = grid(["...", "..."], slip=0.1, robot_weight=30.0)
    assert search(g, 0, goal_at(g, 2), table={2 * 6 + 4: 1}).cells == [0, 0, 0, 1, 2]
    assert search(g, 0, goal_at(g, 2), table={2 * 6 + 4: 0}).cells == [0, 1, 2]


def test_two_goals_give_each_cell_its_nearer_one_even_cells_at_one_distance_side_by_side():
    """Goals 0 and 3 of a 5-cell corridor: cells 1 and 2 (neighbours) both enter a goal in one move; a goal
    cell itself needs two (out and back in)."""
    g = grid(["....."])
    np.testing.assert_array_equal(g._deterministic_distance(goal_at(g, 0, 3)), [2, 1, 1, 2, 1])
    # One value-iteration sweep from those distances (slip 0.1: a blocked slip costs 2 and stays put):
    # cell 2 tries east: 0.8 * 1 + 2 * 0.1 * (2 + 1) = 1.4; cell 3 tries a side: 0.8 * (1 + 1) + 0.2 * (2 + 2) = 2.4.
    slipping = grid(["....."], slip=0.1)
    np.testing.assert_allclose(slipping.expected_cost_to_enter(goal_at(slipping, 0, 3), tol=1e9),
                               [2.4, 1.4, 1.4, 2.4, 1.4], atol=1e-12)  # fmt: skip


def test_value_iteration_stops_at_the_first_sweep_that_changes_less_than_tol():
    """The corridor's first sweep changes the distances [2, 1, 2] by 0.4: tol 1 stops there, although the
    costs themselves are above 1; tol 1e-9 goes on to J* = [3, 1.5, 3]."""
    g = grid(["..."], slip=0.1)
    goal = goal_at(g, 2)
    np.testing.assert_allclose(g.expected_cost_to_enter(goal, tol=1.0), [2.4, 1.4, 2.4], atol=1e-12)
    np.testing.assert_allclose(g.expected_cost_to_enter(goal, tol=0.5), [2.4, 1.4, 2.4], atol=1e-12)
    np.testing.assert_allclose(g.expected_cost_to_enter(goal, tol=1e-9), [3.0, 1.5, 3.0], atol=1e-8)


def test_a_forbidden_follow_leaves_the_robots_other_moves_open():
    """Robot 1 leaves cell 0 for cell 4 at step 1; robot 0 on cell 1 may not follow it into 0 (tried before
    east), and still heads east at once to its goal 3."""
    g = grid(["....", "...."])
    table = {0 * 8 + 0: 1, 0 * 8 + 1: 0} | {t * 8 + 4: 1 for t in range(1, 12)}
    forbidden = search(g, 1, goal_at(g, 3), table=table, allow_following=False)
    assert forbidden.cells == [1, 2, 3] and forbidden.goal_step == 2
    assert search(g, 1, goal_at(g, 3), table=table, allow_following=True).cells == [1, 2, 3]


def test_a_refused_swap_leaves_the_robots_other_moves_open():
    """Robot 1 moves from cell 0 into robot 0's cell 1 at step 1 and stays: robot 0 must leave, never
    through robot 1 (west, tried before east), and takes the short way east."""
    g = grid(["....", "...."])
    table = {0 * 8 + 0: 1, 0 * 8 + 1: 0} | {t * 8 + 1: 1 for t in range(1, 12)}
    result = search(g, 1, goal_at(g, 3), table=table, allow_following=True)
    assert result.cells == [1, 2, 3] and result.goal_step == 2


def test_tied_shortest_paths_expand_only_the_one_found():
    """2x2 grid, 0 to the opposite corner 3, exact heuristic: south-then-east and east-then-south tie. The
    deeper node (the goal entered) goes first among equal estimates: two expansions, the first path queued."""
    g = grid(["..", ".."])
    goal = goal_at(g, 3)
    h = list(g.expected_cost_to_enter(goal))
    assert h == [2.0, 1.0, 1.0, 2.0]
    assert search(g, 0, goal, heuristic=h) == SearchResult([0, 2, 3], 2, 2)
    assert search(g, 0, goal, heuristic=h, max_expansions=2) == SearchResult([0, 2, 3], 2, 2)


def test_a_node_queued_twice_is_expanded_once_at_its_cheaper_price():
    """Corridor of two cells, no goal entered, window 3, no heuristic; prices: on cell 0 stay 1 and move 1,
    on cell 1 stay 2 and move 3. From cell 1, (step 2, cell 0) is first queued at 2 + 3 = 5 (stay, move),
    then at 3 + 1 = 4 (move, stay): the entry at 5 is dropped unexpanded. Expanded: (0, 1), (1, 1), (1, 0),
    (2, 1), (2, 0); the cheapest window is [1, 0, 0, 0] at 3 + 1 + 1 = 5."""
    g = grid([".."])
    costs = [[1.0, 1.0], [2.0, 3.0]]
    assert [v for _, v, _ in g.moves[0]] == [0, 1] and [v for _, v, _ in g.moves[1]] == [1, 0]
    expected = SearchResult([1, 0, 0, 0], None, 5)
    assert search(g, 1, goal_at(g), window=3, costs=costs) == expected
    assert search(g, 1, goal_at(g), window=3, costs=costs, max_expansions=5) == expected
    assert search(g, 1, goal_at(g), window=3, costs=costs, max_expansions=4) is None
