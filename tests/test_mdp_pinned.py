"""Behaviour of marl.mdp that the mutation benchmark (benchmarks/tools/mutation.py) found unpinned:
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
    assert result.error_bound == pytest.approx(bound, rel=1e-12, abs=0.0)
    assert 0.0 < result.error_bound < 40 * backup_error(mdp, float(np.abs(result.V).max()))
    # the bound scales with the values: a millionth of the rewards, a millionth of the bound
    small = MDP.from_arrays(mdp.to_arrays(dense=True)[0], mdp.R * 1e-6, 0.9)
    assert finite_horizon(small, 40).error_bound == pytest.approx(result.error_bound * 1e-6, rel=1e-6, abs=0.0)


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


# --- average reward: bad input --------------------------------------------------------------


def cycle() -> MDP:
    # 0 -> 1 -> 0 for sure; staying in 1 earns 2, moving 1 each
    P = np.array([[[0, 1], [0, 1]], [[0, 1], [1, 0]]], dtype=float)
    return MDP.from_arrays(P, np.array([[1.0, 1.0], [2.0, 1.0]]), 1.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"tol": 0.0}, "tol: must be a positive finite number, got 0.0"),
    ({"tol": -1e-3}, "tol: must be a positive finite number, got -0.001"),
    ({"tol": float("inf")}, "tol: must be a positive finite number, got inf"),
    ({"tol": True}, "tol: must be a positive finite number, got True"),
    ({"tol": "1e-6"}, "tol: must be a positive finite number, got '1e-6'"),
    ({"tau": 0.0}, "tau: must lie in (0, 1] (the aperiodicity transform's weight), got 0.0"),
    ({"tau": 1.5}, "tau: must lie in (0, 1] (the aperiodicity transform's weight), got 1.5"),
    ({"tau": True}, "tau: must lie in (0, 1] (the aperiodicity transform's weight), got True"),
    ({"tau": "0.5"}, "tau: must lie in (0, 1] (the aperiodicity transform's weight), got '0.5'"),
    ({"ref": 2}, "ref: must be a state index in [0, 1], got 2"),
    ({"ref": -1}, "ref: must be a state index in [0, 1], got -1"),
    ({"ref": True}, "ref: must be a state index in [0, 1], got True"),
    ({"ref": 1.0}, "ref: must be a state index in [0, 1], got 1.0"),
    ({"max_iter": 0}, "max_iter: must be a positive integer, got 0"),
    ({"max_iter": True}, "max_iter: must be a positive integer, got True"),
    ({"max_iter": 5.0}, "max_iter: must be a positive integer, got 5.0"),
])
def test_relative_value_iteration_rejects_bad_input(kwargs, message):
    from marl.mdp import relative_value_iteration

    with pytest.raises(ValueError) as error:
        relative_value_iteration(cycle(), **kwargs)
    assert str(error.value) == message


def test_relative_value_iteration_refuses_terminal_states_and_takes_the_edge_values():
    from marl.mdp import chain, relative_value_iteration

    with pytest.raises(ValueError) as error:
        relative_value_iteration(chain(3))
    assert str(error.value) == "mdp: average reward needs an MDP without terminal states (a terminal ends the long run)"
    result = relative_value_iteration(cycle(), tau=1.0, ref=1, max_iter=10_000)  # tau 1: the plain iteration
    assert result.gain == pytest.approx(2.0, abs=1e-7) and result.V[1] == 0.0
    assert result.error_bound <= 1e-8 and result.converged  # the default tol is 1e-8
    from marl.warnings import MarlWarning

    with pytest.warns(MarlWarning, match="relative_value_iteration: 1 sweeps did not reach tol=1e-08"):
        one = relative_value_iteration(cycle(), max_iter=1)
    assert one.iterations == 1 and not one.converged


# --- near-optimal actions -------------------------------------------------------------------


def test_near_optimal_actions_margins_and_ties():
    from marl.mdp import near_optimal_actions

    Q = np.array([[1.0, 0.5, 1.0], [2.0, -np.inf, 1.9]])
    np.testing.assert_array_equal(near_optimal_actions(Q), [[True, False, True], [True, False, False]])
    np.testing.assert_array_equal(near_optimal_actions(Q, margin=0.1), [[True, False, True], [True, False, True]])
    np.testing.assert_array_equal(near_optimal_actions([[3, 2]], margin=1), [[True, True]])  # ints, exactly on the margin
    # the round-off slack is relative: 1e-12 of a large value, 1e-12 absolute near zero
    np.testing.assert_array_equal(near_optimal_actions(np.array([[1e6, 1e6 - 5e-7]])), [[True, True]])
    np.testing.assert_array_equal(near_optimal_actions(np.array([[1e6, 1e6 - 5e-6]])), [[True, False]])
    np.testing.assert_array_equal(near_optimal_actions(np.array([[0.0, -1.5e-12]])), [[True, False]])
    np.testing.assert_array_equal(near_optimal_actions(np.array([[0.0, -1e-12]])), [[True, True]])  # the edge is in
    with pytest.raises(ValueError) as error:
        near_optimal_actions(np.zeros(3))
    assert str(error.value) == "source: must be a SolveResult or an (S, A) array of Q-values, got shape (3,)"
    with pytest.raises(ValueError, match=r"margin: must be a finite number >= 0, got True"):
        near_optimal_actions(Q, margin=True)


def test_near_optimal_actions_of_a_result_widen_by_twice_its_error_bound():
    from marl.mdp import near_optimal_actions
    from marl.mdp.backup import SolveResult

    Q = np.array([[1.0, 0.99], [0.0, -0.025]])
    result = SolveResult(np.zeros(2), np.zeros(2, dtype=np.int64), Q, 1, 0.0, 0.01, "test")
    np.testing.assert_array_equal(near_optimal_actions(result), [[True, True], [True, False]])  # 0.01 <= 2 x 0.01 < 0.025
    np.testing.assert_array_equal(near_optimal_actions(result, margin=0.02), [[True, True], [True, True]])


# --- the MDP model: arrays in, files, copies ----------------------------------------------------


def masked_with_terminal_last() -> MDP:
    # three states, two actions; state 0's action 1 is masked; state 2 (the last) is terminal,
    # so the last rows of P are empty and nothing moves into state 1 from state 2.
    P = np.zeros((2, 3, 3))
    P[0, 0, 1], P[0, 1, 2] = 1.0, 1.0
    P[1, 1, 0] = 1.0
    mask = np.array([[True, False], [True, True], [True, True]])
    return MDP.from_arrays(P, np.array([[1.0, 0.0], [0.5, 2.0], [7.0, 7.0]]), 0.9, terminal=np.array([False, False, True]),
                           action_mask=mask, state_labels=["a", "b", "end"], action_labels=["go", "back"])


def test_from_arrays_keeps_terminal_mask_and_labels_and_the_full_shape():
    mdp = masked_with_terminal_last()
    assert mdp.P.shape == (6, 3) and mdp.P.dtype == np.float64
    assert list(mdp.terminal) == [False, False, True]
    assert mdp.action_mask.tolist() == [[True, False], [True, True], [True, True]]
    assert mdp.state_labels == ["a", "b", "end"] and mdp.action_labels == ["go", "back"]
    copy = mdp.with_gamma(0.5)
    assert copy.gamma == 0.5 and list(copy.terminal) == [False, False, True]
    assert copy.action_mask.tolist() == mdp.action_mask.tolist()
    assert copy.state_labels == ["a", "b", "end"] and copy.action_labels == ["go", "back"]
    assert (copy.P != mdp.P).nnz == 0 and np.array_equal(copy.R, mdp.R)


@pytest.mark.parametrize("P, R, message", [
    (np.zeros((1, 2, 3)), np.zeros(2),
     "P: every action's matrix must be square and of the same shape (2, 2); action 0 has (2, 3)"),
    ("P", np.zeros(2), "P: must be an (A, S, S) array or a non-empty list of A (S, S) matrices, got str"),
    ([np.eye(2), np.eye(2)], [np.eye(2)], "R: a per-transition reward needs 2 matrices of shape (2, 2), one per action"),
    ([np.eye(2)], [np.eye(3)], "R: a per-transition reward needs 1 matrices of shape (2, 2), one per action"),
    ([np.eye(2)], [], "R: must be an (A, S, S) array or a non-empty list of A (S, S) matrices, got list"),
])
def test_from_arrays_names_what_is_wrong(P, R, message):
    with pytest.raises(ValueError) as error:
        MDP.from_arrays(P, R, 0.9)
    assert str(error.value) == message


class Odd:
    """A label that is no Python literal: stored as its text."""

    def __repr__(self):
        return "<odd>"

    def __str__(self):
        return "odd one"


def test_save_and_load_round_trip_with_empty_last_rows_and_odd_labels(tmp_path):
    from marl.mdp import load

    mdp = masked_with_terminal_last()
    mdp = MDP(mdp.P, mdp.R, mdp.gamma, mdp.terminal, [Odd(), (1, 2), "end"], mdp.action_labels, mdp.action_mask)
    back = load(mdp.save(tmp_path / "m.npz"))
    assert back.P.shape == (6, 3) and (back.P != mdp.P).nnz == 0
    assert back.state_labels == ["odd one", (1, 2), "end"] and back.action_labels == ["go", "back"]
    assert list(back.terminal) == [False, False, True] and back.action_mask.tolist() == mdp.action_mask.tolist()


def test_save_and_load_name_the_bad_path(tmp_path):
    from marl.mdp import load

    with pytest.raises(ValueError) as error:
        two_state().save(tmp_path / "m.json")
    assert str(error.value) == f"path: an MDP file must end in .npz, got {str(tmp_path / 'm.json')!r}"
    with pytest.raises(ValueError) as error:
        load(tmp_path / "none.npz")
    assert str(error.value) == f"path: no such MDP file {str(tmp_path / 'none.npz')!r}"
    other = tmp_path / "other.npz"
    np.savez(other, meta=np.array('{"format": "something else"}'))
    with pytest.raises(ValueError) as error:
        load(other)
    assert str(error.value) == f"path: {str(other)!r} is not a 'marl-arena mdp v1' file (format 'something else')"


def test_load_never_unpickles(tmp_path):
    from marl.mdp import load

    path = two_state().save(tmp_path / "m.npz")
    with np.load(path) as f:
        arrays = dict(f)
    arrays["R"] = np.array([[1.0, 0.0], [3.0, object()]], dtype=object)  # a pickled array in an MDP file
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="allow_pickle"):
        load(path)


# --- bounds for any value vector -------------------------------------------------------------


def test_bellman_error_bound_is_the_distance_to_v_star_not_the_policy_gap():
    from marl.mdp import bellman_error_bound, policy_iteration

    mdp = MDP.from_arrays(np.array([[[0.1, 0.9], [0.7, 0.3]], [[0.3, 0.7], [0.2, 0.8]]]),
                          np.array([[0.3, 1.1], [2.7, -0.4]]), 0.9)
    V = policy_iteration(mdp).V
    shifted = V + 5.0  # its greedy policy is optimal (gap 0), but it is 5 away from V*
    assert 5.0 - 1e-9 <= bellman_error_bound(mdp, shifted) <= 5.0 + 1e-6
    assert bellman_error_bound(mdp, list(V)) < 1e-9


def test_save_and_load_keep_the_shape_when_no_move_enters_the_last_state(tmp_path):
    from marl.mdp import load

    P = np.zeros((1, 3, 3))
    P[0, 0, 1], P[0, 1, 0], P[0, 2, 0] = 1.0, 1.0, 1.0  # nothing moves into state 2
    mdp = MDP.from_arrays(P, np.array([1.0, 2.0, 3.0]), 0.5)
    back = load(mdp.save(tmp_path / "m.npz"))
    assert back.P.shape == (3, 3) and (back.P != mdp.P).nnz == 0


def test_proper_policy_takes_the_action_that_leads_out():
    from marl.mdp import proper_policy

    # state 0: action 0 stays for ever, action 1 moves to 1; state 1: action 0 stays, action 1 ends (state 2)
    P = np.zeros((2, 3, 3))
    P[0, 0, 0], P[0, 1, 1] = 1.0, 1.0
    P[1, 0, 1], P[1, 1, 2] = 1.0, 1.0
    mdp = MDP.from_arrays(P, np.zeros((3, 2)), 1.0, terminal=np.array([False, False, True]))
    np.testing.assert_array_equal(proper_policy(mdp), [1, 1, 0])
    stuck = MDP.from_arrays(P[:1], np.zeros(3), 1.0, terminal=np.array([False, False, True]))
    with pytest.raises(ValueError, match="no terminal state is reachable from state 0"):
        proper_policy(stuck)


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


# --- modified policy iteration ----------------------------------------------------------------


def three_states(rewards=((0.3, 0.1), (-0.6, 0.2), (0.45, -0.25)), gamma=0.9, terminal=None) -> MDP:
    P = np.array([[[0.1, 0.6, 0.3], [0.5, 0.5, 0.0], [0.0, 0.2, 0.8]],
                  [[0.7, 0.0, 0.3], [0.0, 0.1, 0.9], [0.4, 0.4, 0.2]]])
    if terminal is not None:
        P[:, terminal, :] = 0.0
    mask = None if terminal is None else np.arange(3) == terminal
    return MDP.from_arrays(P, np.array(rewards), gamma, terminal=mask)


def test_modified_policy_iteration_counts_its_backups_and_meets_its_bound():
    from marl.mdp import modified_policy_iteration, policy_iteration

    mdp = three_states()
    exact = policy_iteration(mdp).V
    result = modified_policy_iteration(mdp, tol=1e-9)
    assert result.method == "modified_policy_iteration" and result.converged is True
    outer = len(result.history)
    assert result.iterations == 20 * (outer - 1) + 1  # m = 20 by default: the last step stops after its greedy backup
    assert result.history[-1] <= 1e-9 < result.history[-2] and result.error_bound <= 1e-9  # stops at the first step within tol
    assert all(isinstance(b, float) for b in result.history)
    assert np.max(np.abs(result.V - exact)) <= result.error_bound
    five = modified_policy_iteration(mdp, tol=1e-9, m=5)
    assert five.iterations == 5 * (len(five.history) - 1) + 1 and np.max(np.abs(five.V - exact)) <= five.error_bound
    one = modified_policy_iteration(mdp, tol=1e-9, m=1)  # m = 1: value iteration from the lower bound
    assert one.iterations == len(one.history)


@pytest.mark.parametrize("rewards, terminal", [
    (((0.3, 0.1), (-0.6, 0.2), (0.45, -0.25)), None),  # a negative reward: start at min R / (1 - gamma)
    (((0.3, 0.1), (0.6, 0.2), (0.45, 0.25)), None),  # rewards >= 0: start at 0
    (((0.3, 0.1), (-0.6, 0.2), (2.5, 2.5)), 2),  # a terminal state starts at its reward
    (((0.3, 0.1), (-0.6, 0.2), (-2.5, -2.5)), 2),  # a terminal reward below every live one is no part of the start
])
def test_modified_policy_iteration_starts_from_the_documented_lower_bound(rewards, terminal):
    from marl.mdp import modified_policy_iteration
    from marl.mdp.backup import q_values
    from marl.warnings import MarlWarning

    mdp = three_states(rewards, 0.5, terminal)
    live = mdp.R[mdp.action_mask & ~mdp.terminal[:, None]]
    V0 = np.full(3, min(0.0, live.min()) / (1 - 0.5))
    if terminal is not None:
        V0[terminal] = mdp.R[terminal].max()
    TV0 = q_values(mdp, V0).max(axis=1)
    with pytest.warns(MarlWarning) as record:
        result = modified_policy_iteration(mdp, tol=1e-9, max_iter=1)
    assert result.residual == pytest.approx(np.max(np.abs(TV0 - V0)), rel=1e-12, abs=0.0)
    assert result.iterations == 20 and len(result.history) == 1 and result.converged is False
    assert str(record[0].message).startswith("modified_policy_iteration: 1 outer steps did not reach tol=1e-09 (error bound ")
    assert "marl/mdp" not in record[0].filename.replace("\\", "/")  # the warning points at the caller, not at marl.mdp


def test_modified_policy_iteration_terminal_states_keep_their_own_rewards():
    from marl.mdp import modified_policy_iteration

    P = np.zeros((1, 3, 3))
    P[0, 0, 1], P[0, 0, 2] = 0.5, 0.5  # state 0 ends in 1 (worth 10) or 2 (worth -4)
    mdp = MDP.from_arrays(P, np.array([0.0, 10.0, -4.0]), 0.5, terminal=np.array([False, True, True]))
    result = modified_policy_iteration(mdp, tol=1e-10, max_iter=3)
    np.testing.assert_allclose(result.V, [0.5 * (0.5 * 10 - 0.5 * 4), 10.0, -4.0], atol=1e-9)
    from marl.warnings import MarlWarning

    with pytest.warns(MarlWarning):  # one step from the start: terminals start at their own rewards, state 0 at 0
        first = modified_policy_iteration(mdp, tol=1e-10, max_iter=1)
    assert first.residual == pytest.approx(0.5 * (0.5 * 10 - 0.5 * 4), rel=1e-12, abs=0.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"m": 0}, "m: must be a positive integer (backups per policy), got 0"),
    ({"m": True}, "m: must be a positive integer (backups per policy), got True"),
    ({"m": 2.0}, "m: must be a positive integer (backups per policy), got 2.0"),
])
def test_modified_policy_iteration_rejects_bad_input(kwargs, message):
    from marl.mdp import modified_policy_iteration

    with pytest.raises(ValueError) as error:
        modified_policy_iteration(three_states(), **kwargs)
    assert str(error.value) == message
    with pytest.raises(ValueError) as error:
        modified_policy_iteration(three_states(gamma=1.0))
    assert str(error.value) == "mdp: modified_policy_iteration needs gamma < 1; use value_iteration or policy_iteration"


def test_modified_policy_iteration_default_tol_is_1e_8():
    from marl.mdp import modified_policy_iteration

    result = modified_policy_iteration(three_states(gamma=0.99), m=2)  # bounds 12, 0.12, ..., 1.1e-7, 1.1e-9
    assert result.history[-1] <= 1e-8 < result.history[-2] and len(result.history) == 6


# --- iterative policy evaluation ----------------------------------------------------------------


@pytest.mark.parametrize("rewards, terminal, gamma", [
    (((0.3, 0.1), (-0.6, 0.2), (0.45, -0.25)), None, 0.99),
    (((0.3, 0.1), (0.6, 0.2), (0.45, 0.25)), None, 0.99),
    (((-0.3, -0.1), (-0.6, -0.2), (-0.45, -0.25)), None, 0.995),
    (((0.3, 0.1), (-0.6, 0.2), (2.5, 2.5)), 2, 0.99),
    (((-0.3, -0.1), (-0.6, -0.2), (-3.0, -3.0)), 2, 0.99),
])
@pytest.mark.parametrize("tol", [1e-3, 1e-6])
def test_iterative_evaluation_meets_its_tolerance(rewards, terminal, gamma, tol):
    from marl.mdp import evaluate_policy

    mdp = three_states(rewards, gamma, terminal)
    for policy in ([0, 0, 0], [1, 0, 1], [0, 1, 1]):
        exact = evaluate_policy(mdp, np.array(policy), method="direct")
        approx = evaluate_policy(mdp, np.array(policy), method="iterative", tol=tol)
        scale = max(1.0, np.abs(mdp.R).max() / (1 - gamma))
        assert np.max(np.abs(approx - exact)) <= tol * scale


# --- relative value iteration: the documented iteration, sweep by sweep ---------------------------


def rvi_by_hand(mdp: MDP, sweeps: int, tau: float, ref: int):
    """The iteration of marl.mdp.average's docstring, written out: the bracket [lo, hi] of the gain
    after each sweep, widened by the round-off E of that sweep."""
    from marl.mdp.backup import backup_error
    from marl.mdp.model import UNIT

    S, A = mdp.shape
    s_min, s_max = mdp.row_sum_range
    defect = max(1.0 - s_min, s_max - 1.0, 0.0)
    h = np.zeros(S)
    halves = []
    for _ in range(sweeps):
        Q = mdp.R_masked + (mdp.P @ h).reshape(S, A)
        Th = Q.max(axis=1)
        d = Th - h
        scale = float(np.abs(h).max())
        E = backup_error(mdp, scale) + defect * scale + UNIT * float(np.abs(d).max())
        lo, hi = float(d.min()) - E, float(d.max()) + E
        halves.append((hi - lo) / 2.0)
        last_h = h
        h = (1.0 - tau) * h + tau * Th
        h -= h[ref]
    policy = Q.argmax(axis=1)
    gap = hi - float(np.min(Q[np.arange(S), policy] - last_h)) + E
    return last_h, Q, d, lo, hi, halves, gap


@pytest.mark.parametrize("sweeps, tau, ref", [(1, 0.5, 0), (2, 0.5, 0), (3, 0.3, 2), (5, 1.0, 1)])
def test_relative_value_iteration_reports_the_bracket_of_its_last_sweep(sweeps, tau, ref):
    from marl.mdp import relative_value_iteration
    from marl.warnings import MarlWarning

    mdp = three_states(gamma=1.0)
    h, Q, d, lo, hi, halves, gap = rvi_by_hand(mdp, sweeps, tau, ref)
    with pytest.warns(MarlWarning) as record:
        result = relative_value_iteration(mdp, tol=1e-12, max_iter=sweeps, tau=tau, ref=ref)
    assert result.converged is False and result.iterations == sweeps and result.method == "relative_value_iteration"
    assert result.history == pytest.approx(halves, rel=1e-12, abs=0.0)
    assert result.error_bound == pytest.approx((hi - lo) / 2.0, rel=1e-12, abs=0.0)
    assert result.gain == pytest.approx(lo + (hi - lo) / 2.0, rel=1e-12, abs=0.0)
    assert result.policy_gap == pytest.approx(gap, rel=1e-12, abs=0.0)
    assert result.residual == pytest.approx(float(np.max(np.abs(d))), rel=1e-12, abs=0.0)
    np.testing.assert_allclose(result.V, h, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(result.Q, Q, rtol=1e-12, atol=0.0)
    message = str(record[0].message)
    assert message.startswith(f"relative_value_iteration: {sweeps} sweeps did not reach tol=1e-12 (gain bound ")
    assert f"(gain bound {(hi - lo) / 2:.3g};" in message and "marl/mdp" not in record[0].filename.replace("\\", "/")


def test_relative_value_iteration_finds_the_best_gain():
    from itertools import product

    from marl.mdp import relative_value_iteration

    mdp = three_states(gamma=1.0)
    gains = []
    for policy in product(range(2), repeat=3):  # every deterministic policy's gain, from its stationary distribution
        P_pi = mdp.policy_matrix(np.array(policy)).toarray()
        w, v = np.linalg.eig(P_pi.T)
        pi = np.real(v[:, np.argmin(np.abs(w - 1))])
        pi /= pi.sum()
        gains.append(float(pi @ mdp.R[np.arange(3), list(policy)]))
    best = max(gains)
    result = relative_value_iteration(mdp)
    assert result.converged is True and result.error_bound <= 1e-8
    assert result.history[-1] == result.error_bound and result.iterations == len(result.history)
    assert abs(result.gain - best) <= result.error_bound
    assert result.history[-2] > 1e-8  # it stops at the first sweep within the default tol 1e-8
    assert gains[int(np.ravel_multi_index(result.policy, (2, 2, 2)))] >= best - result.policy_gap
    assert f"gain {result.gain:.10g} per step" in result.guarantee


def test_relative_value_iteration_stopped_early_still_bounds_its_policy_gap():
    """A bug the mutation run found: a run stopped by max_iter computed the policy gap with the bias
    one sweep after the one its Q-values came from, and could claim less than the true gap."""
    import warnings
    from itertools import product

    from marl.mdp import random_mdp, relative_value_iteration

    mdp = random_mdp(4, 2, 2, gamma=1.0, seed=47)
    gains = {}
    for policy in product(range(2), repeat=4):
        P_pi = mdp.policy_matrix(np.array(policy)).toarray()
        w, v = np.linalg.eig(P_pi.T)
        pi = np.real(v[:, np.argmin(np.abs(w - 1))])
        gains[policy] = float(pi @ mdp.R[np.arange(4), list(policy)] / pi.sum())
    best = max(gains.values())
    for sweeps in (1, 2, 3):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = relative_value_iteration(mdp, tol=1e-12, max_iter=sweeps)
        assert best - gains[tuple(int(a) for a in result.policy)] <= result.policy_gap + 1e-12
        np.testing.assert_allclose(result.Q, mdp.R_masked + (mdp.P @ result.V).reshape(4, 2), rtol=1e-12)


# --- gamma = 1: certificates of policy iteration and the LP --------------------------------------


def earning_path() -> MDP:
    # 0 -a0-> 1 earns 1, 0 -a1-> end earns 0.5; 1 -a0-> end earns 2, 1 -a1-> end earns 0; end = 2.
    P = np.zeros((2, 3, 3))
    P[0, 0, 1], P[1, 0, 2], P[0, 1, 2], P[1, 1, 2] = 1.0, 1.0, 1.0, 1.0
    return MDP.from_arrays(P, np.array([[1.0, 0.5], [2.0, 0.0], [0.0, 0.0]]), 1.0, terminal=np.array([False, False, True]))


def paying_path() -> MDP:
    # the same moves with costs: 0 -a0-> 1 costs 1, 0 -a1-> end costs 5; 1 -a0-> end costs 1, 1 -a1-> 0 costs 1.
    P = np.zeros((2, 3, 3))
    P[0, 0, 1], P[1, 0, 2], P[0, 1, 2], P[1, 1, 0] = 1.0, 1.0, 1.0, 1.0
    return MDP.from_arrays(P, np.array([[-1.0, -5.0], [-1.0, -1.0], [0.0, 0.0]]), 1.0, terminal=np.array([False, False, True]))


@pytest.mark.parametrize("solver", ["policy_iteration", "linear_programming"])
def test_gamma_1_with_positive_rewards_certifies_against_the_policy(solver):
    import marl.mdp as mdp_module

    result = getattr(mdp_module, solver)(earning_path())
    np.testing.assert_allclose(result.V, [3.0, 2.0, 0.0], atol=1e-9)
    np.testing.assert_array_equal(result.policy[:2], [0, 0])
    np.testing.assert_allclose(result.Q[:2], [[3.0, 0.5], [2.0, 0.0]], atol=1e-9)
    assert result.method == solver and result.converged is True and result.history == []
    assert isinstance(result.iterations, int) and result.iterations >= (solver == "policy_iteration")
    assert isinstance(result.residual, float)
    assert 0.0 < result.error_bound < 1e-9 and np.isnan(result.policy_gap)
    assert result.guarantee.startswith(f"{solver} (gamma = 1): max|V - V_pi| <= {result.error_bound:.3g} for the returned policy")
    assert "not certified independently" in result.guarantee


@pytest.mark.parametrize("solver", ["policy_iteration", "linear_programming"])
def test_gamma_1_with_costs_certifies_against_v_star(solver):
    import marl.mdp as mdp_module

    result = getattr(mdp_module, solver)(paying_path())
    np.testing.assert_allclose(result.V, [-2.0, -1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(result.Q[:2], [[-2.0, -5.0], [-1.0, -3.0]], atol=1e-9)
    assert isinstance(result.iterations, int) and isinstance(result.residual, float)
    np.testing.assert_array_equal(result.policy[:2], [0, 0])
    assert result.method == solver and result.converged is True and result.history == []
    assert 0.0 < result.error_bound < 1e-9
    assert result.error_bound <= result.policy_gap < 1e-9  # V_pi is certified from below too: the gap adds its bound
    assert result.guarantee.startswith(f"{solver} (gamma = 1): max|V - V*| <= {result.error_bound:.3g}")
    assert "zero-reward end components collapsed" in result.guarantee


def test_total_reward_bound_measures_the_distance_to_v_star():
    from marl.mdp import bellman_error_bound

    mdp = paying_path()
    exact = np.array([-2.0, -1.0, 0.0])
    assert bellman_error_bound(mdp, exact) < 1e-9
    for shift in (0.25, -0.25):
        off = exact + np.array([shift, shift, 0.0])
        assert abs(shift) - 1e-9 <= bellman_error_bound(mdp, off) <= abs(shift) + 1e-6


def test_total_reward_bound_of_a_v_whose_greedy_policy_never_ends():
    """A bug the mutation run found: at gamma = 1, a V whose greedy policy loops for ever (here
    0 -> 1 -> 0) made bellman_error_bound raise "its linear system is singular" instead of falling
    back to a proper policy as documented."""
    from marl.mdp import bellman_error_bound

    looping = np.array([1.0, 2.0, 0.0])  # V* + 3 off the exit: going round looks better than leaving
    assert 3.0 - 1e-9 <= bellman_error_bound(paying_path(), looping) <= 3.0 + 1e-6


def test_exit_layers_name_the_state_that_cannot_reach_an_exit():
    from marl.mdp import proper_policy

    P = np.zeros((1, 3, 3))
    P[0, 1, 1], P[0, 2, 0] = 1.0, 1.0  # 0 is terminal, 2 reaches it, 1 loops for ever
    mdp = MDP.from_arrays(P, np.zeros(3), 1.0, terminal=np.array([True, False, False]), state_labels=["end", "loop", "way"])
    with pytest.raises(ValueError, match="no terminal state is reachable from state 'loop'"):
        proper_policy(mdp)


# --- the MDP's own checks, message by message -----------------------------------------------------


def small_parts():
    import scipy.sparse as sp

    P = sp.csr_array(np.array([[1.0, 0], [0, 1.0], [0.5, 0.5], [0, 1.0]]))
    return P, np.array([[1.0, 0.0], [0.0, 2.0]])


def _bad_cases():
    import scipy.sparse as sp

    P, _ = small_parts()
    rows = lambda data: sp.csr_array(np.array(data))  # noqa: E731
    return [
        (dict(R=np.zeros((0, 2))), "R: must be a 2-d array of shape (n_states, n_actions) with both >= 1, got shape (0, 2)"),
        (dict(R=np.zeros((2, 0))), "R: must be a 2-d array of shape (n_states, n_actions) with both >= 1, got shape (2, 0)"),
        (dict(R=np.zeros(2)), "R: must be a 2-d array of shape (n_states, n_actions) with both >= 1, got shape (2,)"),
        (dict(gamma=True), "gamma: must be a number in [0, 1], got True"),
        (dict(gamma="0.5"), "gamma: must be a number in [0, 1], got '0.5'"),
        (dict(gamma=1.01), "gamma: must be a number in [0, 1], got 1.01"),
        (dict(gamma=-0.01), "gamma: must be a number in [0, 1], got -0.01"),
        (dict(terminal=np.array([1, 0])), "terminal: must be a bool array of shape (2,), got int64 (2,)"),
        (dict(terminal=np.array([True])), "terminal: must be a bool array of shape (2,), got bool (1,)"),
        (dict(action_mask=np.ones((2, 2), dtype=int)), "action_mask: must be a bool array of shape (2, 2), got int64 (2, 2)"),
        (dict(action_mask=np.ones((2, 1), dtype=bool)), "action_mask: must be a bool array of shape (2, 2), got bool (2, 1)"),
        (dict(action_mask=np.array([[True, True], [False, False]]), state_labels=["s", "t"]),
         "action_mask: every non-terminal state needs an action; state 't' has none"),
        (dict(R=np.array([[np.inf, 0.0], [0.0, 0.0]])), "R: every expected reward must be a finite number"),
        (dict(state_labels=["a"]), "state_labels: need 2 labels, got 1"),
        (dict(action_labels=["x", "y", "z"]), "action_labels: need 2 labels, got 3"),
        (dict(P=np.eye(4, 2)), "P: must be a scipy.sparse matrix of shape (4, 2), got ndarray"),
        (dict(P=sp.csr_array(np.ones((3, 2)))), "P: shape must be (n_states * n_actions, n_states) = (4, 2) to match R, got (3, 2)"),
        (dict(P=rows([[np.nan, 1.0], [0, 1.0], [0.5, 0.5], [0, 1.0]])), "P: every probability must be a finite number"),
        (dict(P=rows([[1.5, -0.5], [0, 1.0], [0.5, 0.5], [0, 1.0]])), "P: probabilities must lie in [0, 1], got values in [-0.5, 1.5]"),
        (dict(P=rows([[1.0, 0], [0, 1.0], [0.5, 0.5], [0, 0.9]]), state_labels=["s", "t"], action_labels=["x", "y"]),
         "P: rows must sum to 1 within 1e-09; the row of state 't', action 'y' sums to 0.9 (1 bad rows in all)"),
        (dict(terminal=np.array([False, True])),
         "P: a terminal state's row must be empty (sum 0) within 1e-09; the row of state 1, action 0 sums to 1 (2 bad rows in all)"),
    ]


@pytest.mark.parametrize("index", range(21))
def test_mdp_refuses_bad_parts_by_name(index):
    P, R = small_parts()
    kwargs, message = _bad_cases()[index]
    args = dict(P=P, R=R, gamma=0.5)
    args.update(kwargs)
    with pytest.raises(ValueError) as error:
        MDP(**args)
    assert str(error.value) == message


def test_mdp_accepts_the_edges_and_keeps_what_it_is_given():
    import scipy.sparse as sp

    P, R = small_parts()
    for gamma in (0, 1.0, np.float32(0.5)):
        assert type(MDP(P, R, gamma).gamma) is float
    # a masked action's entries are ignored and stored as 0; a terminal's actions all exist
    mask = np.array([[True, False], [True, True]])
    mdp = MDP(P, np.array([[1.0, 9.0], [0.0, 2.0]]), 0.5, action_mask=mask)
    assert mdp.R.tolist() == [[1.0, 0.0], [0.0, 2.0]] and mdp.P[1].nnz == 0 and mdp.P.nnz == 4
    assert mdp.action_mask is not mask and mask.tolist() == [[True, False], [True, True]]  # the caller's mask is copied
    assert mdp.R_masked.tolist() == [[1.0, -np.inf], [0.0, 2.0]]
    duplicated = sp.coo_array((np.array([0.5, 0.5, 1.0, 0.5, 0.5, 1.0]), (np.array([0, 0, 1, 2, 2, 3]), np.array([0, 0, 1, 0, 1, 1]))), shape=(4, 2))
    summed = MDP(duplicated.tocsr(), R, 0.5)
    assert summed.P[0, 0] == 1.0 and summed.P.has_canonical_format
    zeros = sp.csr_array((np.array([1.0, 0.0, 1.0, 0.5, 0.5, 1.0]), np.array([0, 1, 1, 0, 1, 1]), np.array([0, 2, 3, 5, 6])), shape=(4, 2))
    assert MDP(zeros, R, 0.5).P.nnz == 5  # a stored zero is dropped
    assert MDP(P, R, 0.5).state_labels == [0, 1] and MDP(P, R, 0.5).action_labels == [0, 1]


@pytest.mark.parametrize("policy, message", [
    (np.array([0, 1.0]), "policy: must be an integer array of shape (2,), got float64 (2,)"),
    (np.array([0]), "policy: must be an integer array of shape (2,), got int64 (1,)"),
    (np.array([0, 2]), "policy: actions must lie in [0, 1], got values in [0, 2]"),
    (np.array([-1, 0]), "policy: actions must lie in [0, 1], got values in [-1, 0]"),
    (np.array([1, 0]), "policy: state 's' takes action 'y', which its action_mask forbids"),
])
def test_check_policy_names_what_is_wrong(policy, message):
    P, R = small_parts()
    mdp = MDP(P, R, 0.5, state_labels=["s", "t"], action_labels=["x", "y"], action_mask=np.array([[True, False], [True, True]]))
    with pytest.raises(ValueError) as error:
        mdp.check_policy(policy)
    assert str(error.value) == message
    assert mdp.check_policy(np.array([0, 1], dtype=np.int32)).dtype == np.int64
    np.testing.assert_array_equal(mdp.policy_rows(np.array([0, 1])), [0, 3])


# --- evaluating given policies and the solvers' own checks ----------------------------------------


def masked_two() -> MDP:
    P, R = small_parts()
    return MDP(P, R, 0.5, state_labels=["s", "t"], action_mask=np.array([[True, False], [True, True]]))


@pytest.mark.parametrize("policy, message", [
    (np.ones((2, 3)), "policy: a stochastic policy must be a (2, 2) array of probabilities, got float64 (2, 3)"),
    (np.array([["a", "b"], ["c", "d"]]), "policy: a stochastic policy must be a (2, 2) array of probabilities, got <U1 (2, 2)"),
    (np.array([[np.nan, 0], [0.5, 0.5]]), "policy: probabilities must be finite and >= 0"),
    (np.array([[1.5, -0.5], [0.5, 0.5]]), "policy: probabilities must be finite and >= 0"),
    (np.array([[0.9, 0], [0.5, 0.5]]), "policy: each state's probabilities must sum to 1; state 's' sums to 0.9"),
    (np.array([[0.5, 0.5], [0.5, 0.5]]), "policy: state 's' gives probability to an action its action_mask forbids"),
])
def test_stochastic_policies_are_checked(policy, message):
    from marl.mdp import evaluate_policy

    with pytest.raises(ValueError) as error:
        evaluate_policy(masked_two(), policy)
    assert str(error.value) == message


def test_stochastic_and_deterministic_values():
    from marl.mdp import evaluate_policy

    mdp = masked_two()
    # s: stay, earning 1 (V = 2 at gamma 0.5); t: 1/4 of "x" (0 reward, to s/t evenly), 3/4 of "y" (2, stay in t)
    # V_t = 0.25 * (0 + 0.5 * (2 + V_t) / 2) + 0.75 * (2 + 0.5 V_t)  =>  V_t = 26 / 9
    np.testing.assert_allclose(evaluate_policy(mdp, np.array([[1.0, 0.0], [0.25, 0.75]])), [2.0, 26 / 9], rtol=1e-12)
    np.testing.assert_allclose(evaluate_policy(mdp, np.array([[1, 0], [0, 1]])), [2.0, 4.0], rtol=1e-12)  # integer table
    np.testing.assert_allclose(evaluate_policy(mdp, np.array([0, 1])), [2.0, 4.0], rtol=1e-12)
    with pytest.raises(ValueError) as error:
        evaluate_policy(mdp, np.array([0, 0]), method="lu")
    assert str(error.value) == "method: must be one of 'auto', 'direct', 'iterative', got 'lu'"
    with pytest.raises(ValueError) as error:
        evaluate_policy(mdp.with_gamma(1.0), np.array([0, 0]))
    assert str(error.value) == ("policy: at gamma = 1 a policy may loop forever only where it earns exactly 0; from state 's' "
                                "it never reaches a terminal state and keeps earning 1")


@pytest.mark.parametrize("kwargs, message", [
    (dict(tol=0), "tol: must be a positive finite number, got 0"),
    (dict(tol=True), "tol: must be a positive finite number, got True"),
    (dict(max_iter=0), "max_iter: must be a positive integer, got 0"),
    (dict(max_iter=True), "max_iter: must be a positive integer, got True"),
    (dict(method="x"), "method: must be one of ('jacobi', 'gauss-seidel'), got 'x'"),
])
def test_value_iteration_refuses_bad_input(kwargs, message):
    from marl.mdp import value_iteration

    with pytest.raises(ValueError) as error:
        value_iteration(masked_two(), **kwargs)
    assert str(error.value) == message


@pytest.mark.parametrize("kwargs, message", [
    (dict(max_iter=0), "max_iter: must be a positive integer, got 0"),
    (dict(method="x"), "method: must be one of 'auto', 'direct', 'iterative', got 'x'"),
])
def test_policy_iteration_refuses_bad_input(kwargs, message):
    from marl.mdp import policy_iteration

    with pytest.raises(ValueError) as error:
        policy_iteration(masked_two(), **kwargs)
    assert str(error.value) == message


def test_modified_policy_iteration_of_terminal_states_only():
    from marl.mdp import modified_policy_iteration

    mdp = MDP.from_arrays(np.zeros((1, 2, 2)), np.array([3.0, -1.0]), 0.9, terminal=np.array([True, True]))
    np.testing.assert_allclose(modified_policy_iteration(mdp).V, [3.0, -1.0])
