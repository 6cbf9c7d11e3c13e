"""The example MDPs of marl.mdp: perfect mazes, grid MDPs on the shared motion model (walls, the plan's
edge, terminals), the seeded grid maze, and the textbook forest, gambler and chain with their
defaults, labels and the input they refuse."""

from __future__ import annotations

import numpy as np
import pytest

# --- mazes and grids ------------------------------------------------------------------------------


def free_graph_edges(free: np.ndarray) -> int:
    """The number of free-free neighbour pairs (4-neighbourhood) of a mask."""
    return int((free[:, 1:] & free[:, :-1]).sum() + (free[1:, :] & free[:-1, :]).sum())


def reachable(free: np.ndarray, start: tuple[int, int]) -> int:
    seen, todo = {start}, [start]
    while todo:
        r, c = todo.pop()
        for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if free[nr, nc] and (nr, nc) not in seen:
                seen.add((nr, nc))
                todo.append((nr, nc))
    return len(seen)


@pytest.mark.parametrize("side, seed", [(2, 0), (5, 3), (9, 11)])
def test_maze_layout_is_a_perfect_maze(side, seed):
    from marl.mdp.examples import maze_layout

    free = maze_layout(side, seed)
    assert free.dtype == bool and free.shape == (2 * side + 1, 2 * side + 1)
    assert not free[0].any() and not free[-1].any() and not free[:, 0].any() and not free[:, -1].any()
    assert free[1::2, 1::2].all() and not free[::2, ::2].any()  # every room open, no corner post open
    n_free = int(free.sum())
    assert n_free == 2 * side * side - 1  # side^2 rooms and the side^2 - 1 doors of a spanning tree
    assert reachable(free, (1, 1)) == n_free  # connected ...
    assert free_graph_edges(free) == n_free - 1  # ... and without a cycle: a tree
    np.testing.assert_array_equal(free, maze_layout(side, seed))


def test_maze_layouts_differ_between_seeds():
    from marl.mdp.examples import maze_layout

    layouts = {maze_layout(6, seed).tobytes() for seed in range(6)}
    assert len(layouts) == 6
    np.testing.assert_array_equal(maze_layout(6), maze_layout(6, 0))  # seed 0 by default


def test_grid_mdp_moves_follow_the_shared_motion_model():
    from marl import floorplan, motion
    from marl.mdp.examples import grid_mdp

    rows = ["#######", "#..#..#", "#.....#", "##.#..#", "#######"]
    free = np.array([[ch == "." for ch in row] for row in rows])
    plan = floorplan.parse(rows)
    mdp = grid_mdp(free, {(1, 5): 1.0, (3, 2): -1.0}, -0.04, 0.9, slip=0.15)
    cells = [tuple(int(x) for x in cell) for cell in np.argwhere(free)]
    assert mdp.state_labels == cells and mdp.action_labels == ["north", "south", "west", "east"]
    assert mdp.gamma == 0.9 and mdp.shape == (len(cells), 4)
    index = {cell: i for i, cell in enumerate(cells)}
    P = mdp.P.toarray()
    for s, cell in enumerate(cells):
        terminal = cell in ((1, 5), (3, 2))
        assert mdp.terminal[s] == terminal
        for a, action in enumerate([motion.Action.NORTH, motion.Action.SOUTH, motion.Action.WEST, motion.Action.EAST]):
            row = P[s * 4 + a]
            if terminal:
                assert not row.any()
                continue
            expected = np.zeros(len(cells))
            for nxt, p in motion.transition(plan, cell, action, 0.15).items():
                expected[index[nxt]] += p
            np.testing.assert_allclose(row, expected, atol=1e-15, err_msg=f"{cell} {action.name}")
    np.testing.assert_array_equal(mdp.R[index[(1, 5)]], 1.0)
    np.testing.assert_array_equal(mdp.R[index[(3, 2)]], -1.0)
    np.testing.assert_array_equal(mdp.R[index[(2, 1)]], -0.04)


def test_grid_mdp_without_slip_stores_only_the_intended_moves():
    from marl.mdp.examples import grid_mdp

    free = np.zeros((4, 5), dtype=bool)
    free[1:3, 1:4] = True  # a 2 x 3 room
    mdp = grid_mdp(free, {}, 0.0, 0.5, slip=0.0)
    assert mdp.P.nnz == 6 * 4 and np.all(mdp.P.data == 1.0)
    with pytest.raises(ValueError, match=r"terminals: cell \(0, 0\) is not a free cell"):
        grid_mdp(free, {(0, 0): 1.0}, 0.0, 0.5)
    default = grid_mdp(free, {}, 0.0, 0.5)  # slip 0.1 by default: 0.8 ahead, 0.1 to each side
    assert default.P[0 * 4 + 3, 1] == pytest.approx(0.8) and default.P[0 * 4 + 3, 3] == pytest.approx(0.1)


def test_grid_mdp_without_border_walls_keeps_moves_off_the_edge_in_place():
    from marl.mdp.examples import grid_mdp

    free = np.ones((2, 2), dtype=bool)  # no wall around: the plan's edge blocks
    mdp = grid_mdp(free, {(0, 0): 5.0}, 0.0, 0.9, slip=0.0)  # the first state can be terminal too
    assert mdp.terminal.tolist() == [True, False, False, False] and np.all(mdp.R[0] == 5.0)
    P = mdp.P.toarray()
    # from (1, 1) = state 3: south and east run off the edge and stay; north reaches (0, 1), west (1, 0)
    np.testing.assert_array_equal(P[3 * 4 + 1], [0, 0, 0, 1])
    np.testing.assert_array_equal(P[3 * 4 + 3], [0, 0, 0, 1])
    np.testing.assert_array_equal(P[3 * 4 + 0], [0, 1, 0, 0])
    np.testing.assert_array_equal(P[3 * 4 + 2], [0, 0, 1, 0])
    # from (0, 1) = state 1: north and east stay
    np.testing.assert_array_equal(P[1 * 4 + 0], [0, 1, 0, 0])
    np.testing.assert_array_equal(P[1 * 4 + 3], [0, 1, 0, 0])
    # from (1, 0) = state 2: south and west stay
    np.testing.assert_array_equal(P[2 * 4 + 1], [0, 0, 1, 0])
    np.testing.assert_array_equal(P[2 * 4 + 2], [0, 0, 1, 0])


@pytest.mark.parametrize("n_states, seed", [(100, 0), (500, 4)])
def test_grid_maze_has_a_goal_far_corner_pits_and_a_safe_start(n_states, seed):
    from marl.mdp import grid_maze
    from marl.mdp.examples import maze_layout

    mdp = grid_maze(n_states, gamma=0.95, slip=0.2, n_pits=6, seed=seed, living_reward=-0.02)
    side = max(2, int(round((np.sqrt(2 * n_states) - 1) / 2)))
    free = maze_layout(side, seed)
    cells = [tuple(int(x) for x in cell) for cell in np.argwhere(free)]
    assert mdp.state_labels == cells and mdp.n_states == 2 * side * side - 1
    assert abs(mdp.n_states - n_states) <= 2 * np.sqrt(2 * n_states) + 2
    assert mdp.gamma == 0.95
    goal = cells.index((2 * side - 1, 2 * side - 1))
    assert mdp.terminal[goal] and np.all(mdp.R[goal] == 1.0)
    pits = [s for s in range(mdp.n_states) if mdp.terminal[s] and s != goal]
    assert 1 <= len(pits) <= 6 and all(np.all(mdp.R[s] == -1.0) for s in pits)
    assert not mdp.terminal[cells.index((1, 1))]
    live = ~mdp.terminal
    np.testing.assert_array_equal(mdp.R[live], -0.02)
    # slip 0.2: an intended move into an open corridor carries 0.6
    assert np.isclose(mdp.P.max(), 1.0) and np.any(np.isclose(mdp.P.data, 0.6))
    np.testing.assert_array_equal(grid_maze(n_states, seed=seed).P.toarray(), grid_maze(n_states, seed=seed).P.toarray())


def test_grid_maze_pits_are_the_seeded_draw():
    from marl.mdp import grid_maze

    pits = [frozenset(s for s in range(m.n_states) if m.terminal[s]) for m in (grid_maze(300, seed=k) for k in range(4))]
    assert len(set(pits)) == 4 and all(2 <= len(p) <= 11 for p in pits)  # the goal and at most 10 pits


@pytest.mark.parametrize("seed", range(8))
def test_grid_maze_never_puts_a_pit_on_the_goal_or_the_start(seed):
    from marl.mdp import grid_maze

    mdp = grid_maze(9, n_pits=100, seed=seed)  # 7 cells: 5 pits drawn, the goal and start skipped if drawn
    goal, start = mdp.state_labels.index((3, 3)), mdp.state_labels.index((1, 1))
    assert np.all(mdp.R[goal] == 1.0) and not mdp.terminal[start]
    assert 3 <= int(mdp.terminal.sum()) - 1 <= 5


def test_grid_maze_defaults():
    from marl.mdp import grid_maze

    mdp = grid_maze(200)
    np.testing.assert_array_equal(mdp.terminal, grid_maze(200, seed=0).terminal)  # seed 0 by default
    assert mdp.gamma == 0.99
    assert np.any(np.isclose(mdp.P.data, 0.8)) and np.any(np.isclose(mdp.P.data, 0.1))
    assert np.sum(mdp.terminal) >= 2 and np.all(mdp.R[~mdp.terminal] == -0.01)


@pytest.mark.parametrize("n_states", [8, 0, 9.5, True, "100"])
def test_grid_maze_rejects_bad_sizes(n_states):
    from marl.mdp import grid_maze

    with pytest.raises(ValueError, match=rf"n_states: must be an integer >= 9, got {n_states!r}"):
        grid_maze(n_states)


def test_grid_maze_smallest_is_a_two_by_two_maze():
    from marl.mdp import grid_maze

    mdp = grid_maze(9, n_pits=0)
    assert mdp.n_states == 7 and int(mdp.terminal.sum()) == 1  # side 2, the goal only


# --- the textbook examples: defaults, labels, bad input ----------------------------------------


def test_forest_defaults_are_pymdptoolbox_defaults():
    mdptoolbox_example = pytest.importorskip("mdptoolbox.example")
    from marl.mdp import forest

    P, R = mdptoolbox_example.forest()
    ours = forest()
    P_ours, R_ours = ours.to_arrays(dense=True)
    np.testing.assert_allclose(P_ours, P)
    np.testing.assert_allclose(R_ours, R)
    assert ours.gamma == 0.9 and ours.action_labels == ["wait", "cut"]


@pytest.mark.parametrize("kwargs, message", [
    ({"S": 1}, "S: must be an integer >= 2, got 1"),
    ({"S": 3.0}, "S: must be an integer >= 2, got 3.0"),
    ({"S": True}, "S: must be an integer >= 2, got True"),
    ({"p": -0.01}, "p: must lie in [0, 1], got -0.01"),
    ({"p": 1.5}, "p: must lie in [0, 1], got 1.5"),
])
def test_forest_rejects_bad_input(kwargs, message):
    from marl.mdp import forest

    with pytest.raises(ValueError) as error:
        forest(**kwargs)
    assert str(error.value) == message


def test_forest_accepts_the_edges_of_its_ranges():
    from marl.mdp import forest

    assert forest(S=2).n_states == 2
    never = forest(p=0.0)  # no fire: waiting ages the forest for sure
    assert never.P[0 * 2 + 0, 1] == 1.0
    always = forest(p=1.0)  # fire every year: waiting always resets
    assert always.P[1 * 2 + 0, 0] == 1.0


def test_gambler_defaults_labels_and_mask():
    from marl.mdp import gambler

    mdp = gambler()
    assert mdp.n_states == 101 and mdp.n_actions == 50 and mdp.gamma == 1.0
    assert mdp.action_labels[0] == "stake 1" and mdp.action_labels[-1] == "stake 50"
    assert mdp.state_labels == list(range(101))
    assert mdp.P[50 * 50 + 49, 100] == pytest.approx(0.4) and mdp.P[50 * 50 + 49, 0] == pytest.approx(0.6)
    assert mdp.action_mask[50].all() and mdp.action_mask[1].sum() == 1
    small = gambler(p_heads=0.25, goal=2)  # the smallest game: one stake from 1
    assert small.shape == (3, 1) and small.P[1, 2] == pytest.approx(0.25) and small.P[1, 0] == pytest.approx(0.75)


@pytest.mark.parametrize("kwargs, message", [
    ({"p_heads": 0.0}, "p_heads: must lie in (0, 1), got 0.0"),
    ({"p_heads": 1.0}, "p_heads: must lie in (0, 1), got 1.0"),
    ({"p_heads": 1.5}, "p_heads: must lie in (0, 1), got 1.5"),
    ({"p_heads": True}, "p_heads: must lie in (0, 1), got True"),
    ({"p_heads": "0.4"}, "p_heads: must lie in (0, 1), got '0.4'"),
    ({"goal": 1}, "goal: must be an integer >= 2, got 1"),
    ({"goal": 10.0}, "goal: must be an integer >= 2, got 10.0"),
    ({"goal": True}, "goal: must be an integer >= 2, got True"),
])
def test_gambler_rejects_bad_input(kwargs, message):
    from marl.mdp import gambler

    with pytest.raises(ValueError) as error:
        gambler(**kwargs)
    assert str(error.value) == message


def test_chain_is_a_corridor_with_its_goal_at_the_end():
    from marl.mdp import chain

    mdp = chain(4, gamma=0.8, p_forward=0.7, living_reward=-0.5)
    assert mdp.action_labels == ["back", "forward"] and mdp.gamma == 0.8
    P = mdp.P.toarray()
    np.testing.assert_allclose(P[0 * 2 + 0], [0.7, 0.3, 0, 0])  # back from the first cell bumps
    np.testing.assert_allclose(P[0 * 2 + 1], [0.3, 0.7, 0, 0])
    np.testing.assert_allclose(P[2 * 2 + 0], [0, 0.7, 0, 0.3])  # back from cell 2 reaches cell 1
    np.testing.assert_allclose(P[2 * 2 + 1], [0, 0.3, 0, 0.7])
    np.testing.assert_allclose(P[1 * 2 + 0], [0.7, 0, 0.3, 0])
    assert not P[3 * 2:].any() and list(mdp.terminal) == [False, False, False, True]
    np.testing.assert_array_equal(mdp.R, [[-0.5, -0.5], [-0.5, -0.5], [-0.5, -0.5], [1.0, 1.0]])
    assert chain(2).n_states == 2


@pytest.mark.parametrize("n_states", [1, 0, 3.0, True])
def test_chain_rejects_bad_sizes(n_states):
    from marl.mdp import chain

    with pytest.raises(ValueError) as error:
        chain(n_states)
    assert str(error.value) == f"n_states: must be an integer >= 2, got {n_states!r}"
