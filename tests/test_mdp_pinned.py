"""Behaviour of marl.mdp that the mutation benchmark (benchmarks/mutation.py) found unpinned:
every field of a solver's result, the bad-input messages, the example MDPs' structure."""

from __future__ import annotations

import numpy as np
import pytest

from marl.mdp import MDP, finite_horizon
from marl.mdp.backup import backup_error


def two_state() -> MDP:
    # s0: a0 stays (reward 1), a1 -> s1 (reward 0). s1: a0 stays (reward 3), a1 -> s0 (reward 0).
    P = np.array([[[1, 0], [0, 1]], [[0, 1], [1, 0]]], dtype=float)
    return MDP.from_arrays(P, np.array([[1.0, 0.0], [3.0, 0.0]]), 1.0)


# --- finite horizon ---------------------------------------------------------------------------


def test_finite_horizon_result_fields_and_final_values():
    # V[3] = (10, 0): t=2: s0 max(1+10, 0+0) = 11 (stay), s1 max(3+0, 0+10) = 10 (move).
    result = finite_horizon(two_state(), 3, final_values=[10, 0])
    np.testing.assert_array_equal(result.V[3], [10, 0])
    np.testing.assert_allclose(result.V[2], [11, 10])
    np.testing.assert_array_equal(result.policy[2], [0, 1])
    assert result.V.dtype == np.float64 and result.policy.dtype == np.int64
    assert result.iterations == 3 and result.method == "finite_horizon" and result.converged is True
    assert result.residual == 0.0 and result.policy_gap == 0.0 and result.history == []
    assert "backward induction over 3 stages" in result.guarantee
    assert f"{result.error_bound:.3g}" in result.guarantee
    # an integer list of final values is read as floats, not truncated
    half = finite_horizon(two_state(), 1, final_values=np.array([0.5, 0.25]))
    np.testing.assert_allclose(half.V[0], [1.5, 3.25])


def test_finite_horizon_error_bound_accumulates_each_stage_backup_error():
    mdp = MDP.from_arrays(np.array([[[0.1, 0.9], [0.7, 0.3]], [[0.3, 0.7], [0.2, 0.8]]]),
                          np.array([[0.3, 1.1], [2.7, -0.4]]), 0.9)
    result = finite_horizon(mdp, 40)
    growth = max(1.0, mdp.gamma * mdp.row_sum_range[1])
    bound = 0.0
    for t in range(39, -1, -1):
        bound = bound * growth + backup_error(mdp, float(np.abs(result.V[t + 1]).max()))
    assert result.error_bound == pytest.approx(bound, rel=1e-12)
    assert 0.0 < result.error_bound < 40 * backup_error(mdp, float(np.abs(result.V).max()))
    # the bound scales with the values: a millionth of the rewards, a millionth of the bound
    small = MDP.from_arrays(mdp.to_arrays(dense=True)[0], mdp.R * 1e-6, 0.9)
    assert finite_horizon(small, 40).error_bound == pytest.approx(result.error_bound * 1e-6, rel=1e-6)


@pytest.mark.parametrize("horizon", [0, -1, 2.0, True, "3"])
def test_finite_horizon_rejects_a_horizon_that_is_not_a_positive_integer(horizon):
    with pytest.raises(ValueError, match=rf"horizon: must be a positive integer number of stages, got {horizon!r}"):
        finite_horizon(two_state(), horizon)


def test_finite_horizon_takes_one_stage_and_numpy_integers():
    np.testing.assert_allclose(finite_horizon(two_state(), 1).V, [[1, 3], [0, 0]])
    assert finite_horizon(two_state(), np.int64(2)).V.shape == (3, 2)


@pytest.mark.parametrize("final", [[1.0], [1.0, 2.0, 3.0], [0.0, np.inf], [np.nan, 0.0]])
def test_finite_horizon_rejects_bad_final_values(final):
    with pytest.raises(ValueError, match=r"final_values: must be a finite array of shape \(2,\), got \("):
        finite_horizon(two_state(), 2, final_values=final)


# --- the example mazes ------------------------------------------------------------------------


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
