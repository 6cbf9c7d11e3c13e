"""envs.warehouse.mdp: the warehouse MDP by hand, against the physics simulator, and its delivery cycle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from marl import motion
from envs.warehouse.mdp import delivery_cycle, extract
from envs.warehouse.mdp_check import sample_transitions
from marl.mdp import value_iteration

STAY, NORTH, SOUTH, WEST, EAST = (int(a) for a in motion.Action)

# tiny:  C..M   (0,0) Cutting, (0,3) Makeup
#        .#..   (1,1) obstacle
#        R...   (2,0) spawn


@pytest.fixture(scope="module")
def tiny():
    return extract(layout="tiny")


def row(wmdp, cell, loaded, action) -> dict:
    """The next-state distribution as {(cell, loaded): p}."""
    P = wmdp.mdp.P
    r = wmdp.state(cell, loaded) * wmdp.mdp.n_actions + action
    start, end = P.indptr[r], P.indptr[r + 1]
    return {wmdp.label(int(s)): float(p) for s, p in zip(P.indices[start:end], P.data[start:end])}


def reward(wmdp, cell, loaded, action) -> float:
    return float(wmdp.mdp.R[wmdp.state(cell, loaded), action])


def test_states_and_actions(tiny):
    assert tiny.mdp.shape == (2 * 11, 5)  # 11 free cells, empty or loaded; the env's 5 actions
    assert tiny.label(tiny.start_state) == ((2, 0), False)
    assert tiny.mdp.action_labels == ["stay", "north", "south", "west", "east"]


def test_transitions_by_hand(tiny):
    # A loaded robot east of (0,2) heads into Makeup (0,3) with 0.8 and delivers (becomes empty);
    # slipping north hits the edge (stays), slipping south enters (1,2).
    assert row(tiny, (0, 2), True, EAST) == pytest.approx({((0, 3), False): 0.8, ((0, 2), True): 0.1, ((1, 2), True): 0.1})
    # An empty robot entering Cutting picks up.
    west = row(tiny, (0, 1), False, WEST)
    # west of (0,1) is C (0,0): 0.8 picks up; slips: south is the obstacle (1,1) -> stays, north is the edge -> stays.
    assert west == pytest.approx({((0, 0), True): 0.8, ((0, 1), False): 0.2})
    # Staying on a station does nothing; an empty robot entering Makeup stays empty.
    assert row(tiny, (0, 0), False, STAY) == {((0, 0), False): 1.0}
    assert row(tiny, (0, 3), True, STAY) == {((0, 3), True): 1.0}
    assert row(tiny, (0, 2), False, EAST)[((0, 3), False)] == pytest.approx(0.8)


def test_transitions_are_the_motion_model(tiny):
    for s in range(tiny.mdp.n_states):
        cell, loaded = tiny.label(s)
        for action in motion.Action:
            by_cell: dict = {}
            for (nxt, _), p in row(tiny, cell, loaded, int(action)).items():
                by_cell[nxt] = by_cell.get(nxt, 0.0) + p
            assert by_cell == pytest.approx(motion.transition(tiny.plan, cell, action, 0.1))


def test_rewards_by_hand(tiny):
    living, delivery, collision = -0.01, 1.0, -0.05
    # Loaded, east of (0,2): deliver with 0.8, bump the north edge with 0.1.
    assert reward(tiny, (0, 2), True, EAST) == pytest.approx(living + 0.8 * delivery + 0.1 * collision)
    # Empty on C (0,0) heading north: the edge (0.8) and the west slip (0.1) are both blocked.
    assert reward(tiny, (0, 0), False, NORTH) == pytest.approx(living + 0.9 * collision)
    # Staying never collides; entering M empty delivers nothing.
    assert reward(tiny, (1, 0), False, STAY) == pytest.approx(living)
    assert reward(tiny, (0, 2), False, EAST) == pytest.approx(living + 0.1 * collision)


def test_rewards_follow_the_config():
    wmdp = extract(layout="tiny", delivery_reward=5.0, living_penalty=-0.2, collision_penalty=0.0, slip=0.0)
    assert reward(wmdp, (0, 2), True, EAST) == pytest.approx(-0.2 + 5.0)
    assert reward(wmdp, (0, 0), False, NORTH) == pytest.approx(-0.2)


def test_shaping_term_is_included():
    # phi = -(path left in the delivery cycle); on tiny the shortest Cutting -> Makeup path is 3.
    # Empty at (2,0) moving north (slip 0) lands on (1,0): phi goes from -(2+3) to -(1+3).
    base = extract(layout="tiny", slip=0.0)
    shaped = extract(layout="tiny", slip=0.0, shaping=0.5)
    gain = reward(shaped, (2, 0), False, NORTH) - reward(base, (2, 0), False, NORTH)
    assert gain == pytest.approx(0.5 * (0.99 * -4.0 + 5.0))
    # Picking up at (0,0) from (1,0) costs no potential: -(1+3) -> -3 (3 left to Makeup).
    gain = reward(shaped, (1, 0), False, NORTH) - reward(base, (1, 0), False, NORTH)
    assert gain == pytest.approx(0.5 * (0.99 * -3.0 + 4.0))


def test_bad_arguments():
    with pytest.raises(ValueError, match=r"gamma must lie in \[0, 1\)"):
        extract(layout="tiny", gamma=1.0)
    with pytest.raises(ValueError, match="continuous"):
        extract(layout="tiny", continuous=True)
    with pytest.raises(ValueError, match="not a free cell"):
        extract(layout="tiny").state((1, 1), False)


# --- the delivery cycle -------------------------------------------------------------------------


def test_delivery_cycle_without_slip_is_the_path_length():
    # No slip: R (2,0) -> (1,0) -> C (0,0) picks up, -> (0,1) -> (0,2) -> M (0,3) delivers: 5 steps;
    # then M -> C and back along the top row: 3 + 3 = 6 steps per cycle.
    wmdp = extract(layout="tiny", slip=0.0, gamma=0.95)
    result = value_iteration(wmdp.mdp)
    cycle = delivery_cycle(wmdp, result.policy)
    assert cycle.first_delivery == pytest.approx(5.0, abs=1e-9)
    assert cycle.cycle == pytest.approx(6.0, abs=1e-9)


def test_delivery_cycle_rejects_a_policy_that_never_delivers(tiny):
    with pytest.raises(ValueError, match="never delivers"):
        delivery_cycle(tiny, np.zeros(tiny.mdp.n_states, dtype=np.int64))  # always stay


# --- the physics simulator agrees with the MDP --------------------------------------------------


@pytest.fixture(scope="module")
def tiny_samples(tiny):
    # Every (state, action) of tiny at least 2,000 times in warehouse_v0 (about 30 s of physics).
    return sample_transitions(tiny, samples=2000, seed=0)


def test_simulator_transitions_match_the_mdp(tiny, tiny_samples, record_property):
    check = tiny_samples.compare(tiny)
    print("\n" + check.summary())
    record_property("worst_transition_gap", check.worst_gap)
    assert check.min_samples >= 2000
    assert check.worst_gap <= 0.03
    # The rewards the env paid agree with R(s, a) too (deliveries, collisions, living penalty).
    assert check.worst_reward_gap <= 0.03


def test_the_check_catches_a_wrong_model(tiny, tiny_samples):
    # The same samples against an MDP that assumes more slip: the gap is plain to see.
    wrong = extract(dataclasses.replace(tiny.config, slip=0.15))
    assert tiny_samples.compare(wrong).worst_gap > 0.05


def test_sampling_is_deterministic():
    wmdp = extract(layout="tiny")
    a = sample_transitions(wmdp, samples=5, seed=3)
    b = sample_transitions(wmdp, samples=5, seed=3)
    assert np.array_equal(a.counts, b.counts) and a.steps == b.steps
