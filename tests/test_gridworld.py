"""marl.gridworld: the course's worked backups, shipped worlds solved three ways, bad specs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from marl import gridworld, motion
from marl.mdp import evaluate_policy, policy_iteration, q_values, value_iteration

NORTH, SOUTH, WEST, EAST = range(4)  # gridworld.ACTIONS order


def first_backup(world: gridworld.GridWorld) -> np.ndarray:
    """Q = R(s) + gamma * sum P V_0, with the course's V_0 (0 on ordinary cells, terminals worth their reward)."""
    return q_values(world.mdp, world.initial_values())


def q_at(world, Q, cell, action):
    return Q[world.index[cell], action]


# --- the course's worked one-step backups (002_18ed3663ca1feb80.txt) ------------------------------
# The course draws several worlds; each number below says which layout it comes from.
# Coordinates are ours: (row, col), row 0 on top.


def test_course_backups_in_the_pit_world():
    # Shipped "pit": +10 goal top right (0,3), -100 pit below it (1,3), living -1, gamma 0.9.
    world = gridworld.shipped("pit")
    Q = first_backup(world)
    # The course's s=(3,3): no terminal next to the bottom-right cell (3,3), so every move gives
    # Q = -1 + 0.9 * (0.8*0 + 0.1*0 + 0.1*0) = -1.
    np.testing.assert_allclose(Q[world.index[(3, 3)]], [-1.0] * 4, atol=1e-12)
    # The course's s=(1,0): a cell whose right neighbour is the +10 goal and whose other
    # neighbours are ordinary, here (0,2). "Up" slips east into the goal with 0.1:
    # Q = -1 + 0.9 * (0.8*0 + 0.1*0 + 0.1*10) = -0.1; "right" heads for it with 0.8: 6.2.
    assert q_at(world, Q, (0, 2), NORTH) == pytest.approx(-0.1, abs=1e-12)
    assert q_at(world, Q, (0, 2), EAST) == pytest.approx(6.2, abs=1e-12)
    assert Q[world.index[(0, 2)]].max() == pytest.approx(6.2, abs=1e-12)  # "V(s) = max_a Q = 6.2"


def test_course_backup_17_2():
    # The course's s=(0,0) with R(s) = 10 and the cell above it worth 10: 10 + 0.9 * 0.8 * 10 = 17.2.
    # Layout (course (x, y) = (0, 0) is our bottom-left (1, 0)): a '$' cell rewarding 10 under a +10 goal;
    # moving west is blocked (stays, V_0 = 0), east is an ordinary cell (V_0 = 0).
    world = gridworld.from_toml(
        """
        layout = ["+.", "$."]
        living_reward = -1.0
        gamma = 0.9
        slip = 0.1
        [terminals]
        "+" = 10.0
        [rewards]
        "$" = 10.0
        """
    )
    Q = first_backup(world)
    assert q_at(world, Q, (1, 0), NORTH) == pytest.approx(17.2, abs=1e-12)
    assert Q[world.index[(1, 0)]].max() == pytest.approx(17.2, abs=1e-12)  # "V(s) = 17.2"


def test_course_backup_8_2():
    # Q((0,0), right) = 8.2 belongs to a world whose right neighbour is worth 10 and one side
    # neighbour -100: the '$' cell (0,0) rewards 10, the +10 goal is east of it, the -100 pit south
    # of it, and north is the edge (a blocked slip stays, V_0 = 0):
    # 10 + 0.9 * (0.8*10 + 0.1*(-100) + 0.1*0) = 8.2.
    world = gridworld.from_toml(
        """
        layout = ["$+", "-."]
        living_reward = -1.0
        gamma = 0.9
        slip = 0.1
        [terminals]
        "+" = 10.0
        "-" = -100.0
        [rewards]
        "$" = 10.0
        """
    )
    Q = first_backup(world)
    assert q_at(world, Q, (0, 0), EAST) == pytest.approx(8.2, abs=1e-12)


def test_course_backups_in_the_two_exit_world():
    # Shipped "two_exits": terminals worth 10 at s11 = (0,0) and s24 = (1,3), deterministic moves.
    # Course: Q(s12, down) = -1 + gamma * 0 = -1 and Q(s12, left) = -1 + 0.9 * 10 = 8.
    world = gridworld.shipped("two_exits")
    Q = first_backup(world)
    assert q_at(world, Q, (0, 1), SOUTH) == pytest.approx(-1.0, abs=1e-12)
    assert q_at(world, Q, (0, 1), WEST) == pytest.approx(8.0, abs=1e-12)


def test_classic_world_matches_the_textbook_values():
    # Russell & Norvig, Fig. 17.3: utilities of the 3 x 4 world at living reward -0.04.
    world = gridworld.shipped("classic")
    V = world.grid(world.solve("vi").V)
    expected = [[0.812, 0.868, 0.918, 1.0], [0.762, None, 0.660, -1.0], [0.705, 0.655, 0.611, 0.388]]
    for row, expected_row in zip(V, expected):
        for v, e in zip(row, expected_row):
            assert (v is None) == (e is None)
            if e is not None:
                assert v == pytest.approx(e, abs=5e-4)
    arrows = world.policy_grid(world.solve("vi").policy)
    assert arrows == [["east", "east", "east", None], ["north", None, "north", None], ["north", "west", "west", "west"]]


def test_pit_world_policy_keeps_away_from_the_pit():
    world = gridworld.shipped("pit")
    arrows = world.policy_grid(world.solve("pi").policy)
    # East of (1,2) is the pit, and even "north" would slip east into it with 0.1: it backs off west.
    assert arrows[1][2] == "west"
    assert arrows[2][3] == "south"  # right under the pit: step away from it


# --- solvers agree on every shipped world ---------------------------------------------------------


@pytest.mark.parametrize("name", gridworld.shipped_names())
def test_vi_pi_and_evaluation_agree_on_shipped_worlds(name):
    world = gridworld.shipped(name)
    mdp = world.mdp
    vi = value_iteration(mdp, tol=1e-11)
    pi = policy_iteration(mdp)
    assert np.max(np.abs(vi.V - pi.V)) <= 1e-8
    assert np.max(np.abs(evaluate_policy(mdp, vi.policy) - pi.V)) <= 1e-8
    # A terminal's value is its reward, exactly.
    for cell in world.cells:
        if world.is_terminal(cell):
            assert vi.V[world.index[cell]] == world.reward(cell) == pi.V[world.index[cell]]


def test_shipped_worlds_exist():
    assert {"classic", "pit", "two_exits"} <= set(gridworld.shipped_names())


@pytest.mark.parametrize("name", gridworld.shipped_names())
def test_transitions_are_the_motion_model(name):
    world = gridworld.shipped(name)
    P = world.mdp.P.toarray()
    A = len(gridworld.ACTIONS)
    for s, cell in enumerate(world.cells):
        for a, action in enumerate(gridworld.ACTIONS):
            row = P[s * A + a]
            if world.is_terminal(cell):
                assert not row.any()
                continue
            expected = np.zeros(len(world.cells))
            for nxt, p in motion.transition(world.plan, cell, action, world.slip).items():
                expected[world.index[nxt]] += p
            np.testing.assert_allclose(row, expected, atol=1e-15)


def test_load_by_name_and_by_path(tmp_path):
    spec = Path(gridworld.__file__).parent / "worlds" / "classic.toml"
    by_path = gridworld.load(spec)
    by_name = gridworld.load("classic")
    assert by_path.plan.rows == by_name.plan.rows
    with pytest.raises(ValueError, match="unknown world 'nope'; shipped worlds are"):
        gridworld.load("nope")
    with pytest.raises(ValueError, match="no such file"):
        gridworld.load(tmp_path / "missing.toml")


def test_grid_marks_walls_with_none():
    world = gridworld.shipped("classic")
    table = world.grid(range(len(world.cells)))
    assert table[1][1] is None and table[0][0] == 0 and len(table) == 3 and len(table[0]) == 4


# --- bad specs give clear errors -----------------------------------------------------------------

GOOD = {
    "layout": ["...+", ".#.-", "...."],
    "living_reward": -0.04,
    "gamma": 1.0,
    "slip": 0.1,
    "terminals": {"+": 1.0, "-": -1.0},
}


@pytest.mark.parametrize(
    "change, message",
    [
        ({"layout": ["..#+", "..#-", "..#."]}, r"gamma = 1: no terminal state is reachable from state \(0, 0\)"),
        ({"terminals": {}, "layout": ["....", ".#..", "...."]}, "no terminal state is reachable"),
        ({"living_reward": 0.1}, r"gamma = 1: a policy can cycle forever through states .* V\* = \+inf"),
        ({"slip": 0.5}, r"slip: must lie in \[0, 0.5\)"),
        ({"slip": -0.1}, r"slip: must lie in \[0, 0.5\)"),
        ({"layout": ["...+", ".X.-", "...."]}, r"unknown cell character 'X' at row 1, column 1"),
        ({"layout": ["...+", ".C.-", "...."]}, r"unknown cell character 'C'"),
        ({"layout": ["...+", ".#-", "...."]}, "every row must have the same length"),
        ({"layout": "...+"}, "layout: must be a non-empty list of row strings"),
        ({"gamma": 1.5}, r"gamma: must lie in \[0, 1\]"),
        ({"living_reward": "cheap"}, "living_reward: must be a finite number"),
        ({"terminals": {"+": 1.0, "-": -1.0, "*": 3.0}}, r"declared but appear nowhere"),
        ({"terminals": {"++": 1.0}}, "keys must be single characters"),
        ({"terminals": {"+": 1.0, "-": "bad"}}, "must be a finite number"),
        ({"rewards": {"+": 2.0}}, "both as terminals and as rewards"),
        ({"colour": "red"}, r"unknown keys \['colour'\]"),
    ],
)
def test_bad_specs(change, message):
    spec = {**GOOD, **change}
    with pytest.raises(ValueError, match=message):
        gridworld.from_spec(spec)


def test_missing_keys_and_bad_toml():
    spec = dict(GOOD)
    del spec["gamma"]
    with pytest.raises(ValueError, match=r"missing keys \['gamma'\]"):
        gridworld.from_spec(spec)
    with pytest.raises(ValueError, match="not valid TOML"):
        gridworld.from_toml("layout = [")


def test_discounted_world_needs_no_terminal():
    world = gridworld.from_spec({**GOOD, "gamma": 0.9, "terminals": {}, "layout": ["....", ".#..", "...."]})
    assert np.allclose(world.solve("vi").V, -0.04 / (1 - 0.9), atol=1e-9)


def test_unknown_method():
    with pytest.raises(ValueError, match="method: must be 'vi'"):
        gridworld.shipped("classic").solve("mc")


@pytest.mark.parametrize("name", gridworld.shipped_names())
@pytest.mark.parametrize("tol", [1e-2, 1e-4, 1e-7])
def test_value_iteration_tolerance_is_a_guarantee_on_shipped_worlds(name, tol):
    # Includes the undiscounted classic world, where the stopping rule is the episodic bound.
    world = gridworld.shipped(name)
    exact = policy_iteration(world.mdp).V
    result = value_iteration(world.mdp, tol=tol)
    assert np.max(np.abs(result.V - exact)) <= tol
    assert result.error_bound <= tol
