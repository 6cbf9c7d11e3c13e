"""The shared motion model: distributions, sampling, blocked moves."""

import numpy as np
import pytest

from marl import floorplan as fp
from marl.motion import Action, direction_distribution, check_slip, sample_directions, successor, transition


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
        from marl.motion import OFFSETS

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
    plan = fp.parse(["C#", ".."])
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
