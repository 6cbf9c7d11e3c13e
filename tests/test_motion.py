"""The shared motion model: the intended move and its slips (one uniform draw per robot, each
action's left and right sides), sampling, neighbour cells and world offsets, blocked moves, and
the slip parameter's range and messages."""

import numpy as np
import pytest

from envs.warehouse import layouts
from marl import floorplan as fp
from marl.motion import (
    OFFSET_XY,
    OFFSETS,
    SIDES,
    Action,
    check_slip,
    direction_distribution,
    executed_directions,
    neighbour,
    sample_directions,
    successor,
    transition,
)


def test_default_textbook_split_is_08_01_01():
    dist = dict(direction_distribution(Action.NORTH, 0.1))
    assert dist == pytest.approx({Action.NORTH: 0.8, Action.WEST: 0.1, Action.EAST: 0.1})


def test_stay_never_slips_and_zero_slip_is_deterministic():
    assert direction_distribution(Action.STAY, 0.3) == [(Action.STAY, 1.0)]
    assert direction_distribution(Action.EAST, 0.0) == [(Action.EAST, 1.0)]


@pytest.mark.parametrize("action", list(Action))
def test_distribution_sums_to_one_and_sides_are_perpendicular(action):
    dist = direction_distribution(action, 0.2)
    assert sum(p for _, p in dist) == pytest.approx(1.0)
    for direction, _ in dist[1:]:
        # A slip is a quarter turn: its offset is orthogonal to the intended one.
        assert np.dot(OFFSETS[direction], OFFSETS[action]) == 0


def test_sampled_frequencies_match_the_distribution():
    rng = np.random.default_rng(7)
    draws = sample_directions(np.full(200_000, int(Action.SOUTH)), 0.1, rng)
    freq = {d: np.mean(draws == int(d)) for d in (Action.SOUTH, Action.EAST, Action.WEST)}
    assert freq[Action.SOUTH] == pytest.approx(0.8, abs=0.005)
    assert freq[Action.EAST] == pytest.approx(0.1, abs=0.005)
    assert freq[Action.WEST] == pytest.approx(0.1, abs=0.005)


def test_sampling_draws_one_number_per_robot_whatever_the_actions():
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    sample_directions(np.zeros(4, dtype=int), 0.1, a)
    sample_directions(np.array([1, 2, 3, 4]), 0.1, b)
    assert a.random() == b.random()


def test_blocked_moves_stay_put_and_outcomes_merge():
    plan = fp.parse([".#", ".."])  # the core plan: floor and wall only
    assert successor(plan, (0, 0), Action.EAST) == (0, 0)  # wall
    assert successor(plan, (0, 0), Action.NORTH) == (0, 0)  # off the plan
    assert successor(plan, (0, 0), Action.SOUTH) == (1, 0)
    # North from (0,0): intended off-plan (stay), slips west (off-plan, stay) or east (wall, stay).
    assert transition(plan, (0, 0), Action.NORTH, 0.1) == pytest.approx({(0, 0): 1.0})
    assert transition(plan, (0, 0), Action.SOUTH, 0.1) == pytest.approx({(1, 0): 0.8, (0, 0): 0.1 + 0.1})


@pytest.mark.parametrize("slip", [-0.1, 0.5, 0.7, float("nan"), "0.1", True])
def test_bad_slip_names_the_parameter_and_range(slip):
    with pytest.raises(ValueError, match=r"slip: must .*\[0, 0\.5\)"):
        check_slip(slip)


def test_one_uniform_draw_picks_intended_left_right_at_the_documented_thresholds():
    slip = 0.1
    actions = np.array([Action.NORTH] * 6 + [Action.STAY] * 2)
    u = np.array([0.0, 0.7999, 0.8, 0.8999, 0.9, 0.9999, 0.5, 0.95])
    got = executed_directions(actions, u, slip)
    # below 1 - 2 slip: intended; below 1 - slip: the left side (west of north); else the right side (east)
    assert got.tolist() == [Action.NORTH, Action.NORTH, Action.WEST, Action.WEST, Action.EAST, Action.EAST,
                            Action.STAY, Action.STAY]
    for action in (Action.SOUTH, Action.WEST, Action.EAST):
        left, right = SIDES[action]
        assert executed_directions(np.array([action] * 3), np.array([0.1, 0.85, 0.95]), slip).tolist() == [action, left, right]


def test_sample_directions_reads_the_generator_once_per_robot():
    actions = np.array([1, 2, 3, 4, 0, 1], dtype=np.int64)
    u = np.random.default_rng(7).random(6)
    got = sample_directions(actions, 0.2, np.random.default_rng(7))
    np.testing.assert_array_equal(got, executed_directions(actions, u, 0.2))
    assert sample_directions(np.array([]), 0.1, np.random.default_rng(0)).shape == (0,)
    assert sample_directions([1, 1], 0.0, np.random.default_rng(0)).tolist() == [1, 1]  # a list is fine too


def test_sides_are_left_and_right_of_the_heading():
    # looking north, west is on the left; looking south, east is; looking west, south is; looking east, north is
    assert SIDES[Action.NORTH] == (Action.WEST, Action.EAST)
    assert SIDES[Action.SOUTH] == (Action.EAST, Action.WEST)
    assert SIDES[Action.WEST] == (Action.SOUTH, Action.NORTH)
    assert SIDES[Action.EAST] == (Action.NORTH, Action.SOUTH)
    assert direction_distribution(Action.EAST, 0.25) == [(Action.EAST, 0.5), (Action.NORTH, 0.25), (Action.SOUTH, 0.25)]
    assert direction_distribution(2, 0.0) == [(Action.SOUTH, 1.0)]  # zero-probability sides are left out


def test_neighbours_and_world_offsets():
    assert [neighbour((3, 5), a) for a in Action] == [(3, 5), (2, 5), (4, 5), (3, 4), (3, 6)]
    np.testing.assert_array_equal(OFFSET_XY, [[0, 0], [0, -1], [0, 1], [-1, 0], [1, 0]])  # x east, y south
    plan = layouts.builtin("tiny")  # C..M / .#.. / R...
    assert successor(plan, (2, 1), Action.NORTH) == (2, 1)  # into the rack: stays
    assert successor(plan, (2, 1), Action.EAST) == (2, 2)
    assert successor(plan, (0, 0), Action.NORTH) == (0, 0)  # off the plan: stays
    assert transition(plan, (0, 0), Action.WEST, 0.1) == {(0, 0): pytest.approx(0.9), (1, 0): pytest.approx(0.1)}


@pytest.mark.parametrize("slip", [0.0, 0.25, 0.4999])
def test_slip_accepts_its_range_and_returns_a_float(slip):
    assert check_slip(slip) == slip and type(check_slip(slip)) is float
    assert type(check_slip(0)) is float


@pytest.mark.parametrize("slip, message", [
    (0.5, "slip: must lie in [0, 0.5) (probability of veering to EACH side; the intended move keeps 1 - 2*slip), got 0.5"),
    (-0.01, "slip: must lie in [0, 0.5) (probability of veering to EACH side; the intended move keeps 1 - 2*slip), got -0.01"),
    (float("nan"), "slip: must be a number in [0, 0.5), got nan"),
    ("0.1", "slip: must be a number in [0, 0.5), got '0.1'"),
])
def test_slip_messages(slip, message):
    with pytest.raises(ValueError) as error:
        check_slip(slip)
    assert str(error.value) == message
    with pytest.raises(ValueError, match=r"^warehouse slip: must"):
        check_slip(slip, name="warehouse slip")
