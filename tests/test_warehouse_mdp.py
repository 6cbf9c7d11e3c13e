"""envs.warehouse.mdp: the warehouse MDP by hand, against the physics simulator, its delivery cycle,
and the upper reference of a fleet (robots times one robot's)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import sparse, stats

from marl import motion
from envs.warehouse.mdp import delivery_cycle, extract, upper_reference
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


@pytest.mark.parametrize("slip", [0.0, 0.1])
def test_shaped_values_are_the_values_less_k_phi_when_shaping_gamma_is_gamma(slip):
    """Potential-based shaping (Ng et al. 1999) with the MDP's own discount moves every value by
    -k * phi(s), phi read with the state's own load bit: V_shaped = V - k phi, and the optimal
    policy's values likewise (the policy itself may break ties differently)."""
    from envs.warehouse.stations import delivery_potential

    base = extract(layout="tiny", slip=slip, gamma=0.9)
    shaped = extract(layout="tiny", slip=slip, gamma=0.9, shaping=0.5, shaping_gamma=0.9)
    phi = delivery_potential(base.plan)
    potential = np.array([phi[int(loaded)][cell] for cell, loaded in base.mdp.state_labels])
    assert len(set(potential.tolist())) > 2 and not np.array_equal(potential[0::2], potential[1::2])
    V, V_shaped = value_iteration(base.mdp, tol=1e-11).V, value_iteration(shaped.mdp, tol=1e-11).V
    np.testing.assert_allclose(V_shaped, V - 0.5 * potential, rtol=0, atol=1e-9)


def test_upper_reference_of_a_two_step_rcm_plan_is_one_delivery():
    # R C M in a row, no slip: step 1 enters C (pick), step 2 enters M (deliver); then 2 steps a cycle.
    got = [upper_reference({"layout": ["RCM"], "n_robots": 1, "max_cycles": m, "slip": 0.0})["deliveries_per_episode"]
           for m in (1, 2, 3, 4)]
    assert got == pytest.approx([0.0, 1.0, 1.0, 2.0], abs=1e-9)
    two = upper_reference({"layout": ["RCM"], "n_robots": 3, "max_cycles": 2, "slip": 0.0})
    assert two["deliveries_per_episode"] == pytest.approx(3.0) and two["single_robot_cycle_steps"] == pytest.approx(2.0)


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


def test_the_upper_reference_of_a_fleet_is_robots_times_one_robot():
    # Without slip one robot on tiny delivers at steps 5, 11, 17, ...: 16 times in 100 steps.
    one = upper_reference({"layout": "tiny", "n_robots": 1, "max_cycles": 100, "slip": 0.0})
    assert one["deliveries_per_episode"] == pytest.approx(16.0, abs=1e-6)
    for n in (2, 3, 7):
        fleet = upper_reference({"layout": "tiny", "n_robots": n, "max_cycles": 100, "slip": 0.0})
        assert fleet["single_robot_deliveries_per_episode"] == pytest.approx(16.0, abs=1e-6)
        assert fleet["deliveries_per_episode"] == pytest.approx(16.0 * n, abs=1e-6)
    # No n_robots given: the env's default fleet (4 robots).
    assert upper_reference({"layout": "tiny", "max_cycles": 100, "slip": 0.0})["deliveries_per_episode"] == pytest.approx(64.0, abs=1e-6)


# --- the physics simulator agrees with the MDP --------------------------------------------------


@pytest.fixture(scope="module")
def tiny_samples(tiny):
    # Every (state, action) of tiny at least 2,000 times in warehouse_v0 (about 30 s of physics).
    return sample_transitions(tiny, samples=2000, seed=0)


#: Family-wise error rate of the simulator-vs-MDP tests: a correct model fails with at most this
#: chance over all its tests together (and, the sampling being seeded, never at random).
ALPHA = 1e-3


def transition_tests(samples, wmdp):
    """Chi-square goodness of fit of the simulator's landing counts to P(s' | s, a).

    Returns (impossible, row_p, global_p): rows where the simulator reached a state the
    model gives probability 0 (a model error by itself); per (state, action) row with two or
    more possible outcomes the p-value of Pearson's chi-square test; and the p-value of the
    sum of all rows' statistics (chi-square with the summed degrees of freedom), which pools
    a small error that every row shares (a wrong slip) into one sharp test.
    """
    P, counts = wmdp.mdp.P.toarray(), samples.counts
    impossible, row_p, total, dof = [], [], 0.0, 0
    for r in range(len(P)):
        support = P[r] > 0
        if counts[r][~support].any():
            impossible.append(r)
            continue
        if support.sum() < 2:
            continue
        expected = counts[r].sum() * P[r][support]
        statistic = float(((counts[r][support] - expected) ** 2 / expected).sum())
        row_p.append(stats.chi2.sf(statistic, support.sum() - 1))
        total, dof = total + statistic, dof + int(support.sum()) - 1
    return impossible, np.array(row_p), float(stats.chi2.sf(total, dof))


def model_fits(samples, wmdp, alpha=ALPHA) -> bool:
    """No impossible landing, every row passes Holm's step-down test, and the pooled test passes;
    the two halves of ``alpha`` go to the per-row family and to the pooled test (Bonferroni)."""
    impossible, row_p, global_p = transition_tests(samples, wmdp)
    holm = np.sort(row_p) * (len(row_p) - np.arange(len(row_p)))  # p_(k) * (m - k + 1), k from 1
    return not impossible and bool(np.all(holm > alpha / 2)) and global_p > alpha / 2


def test_simulator_transitions_match_the_mdp(tiny, tiny_samples, record_property):
    check = tiny_samples.compare(tiny)
    print("\n" + check.summary())
    record_property("worst_transition_gap", check.worst_gap)
    assert check.min_samples >= 2000
    impossible, row_p, global_p = transition_tests(tiny_samples, tiny)
    record_property("pooled_chi2_p", global_p)
    assert impossible == []
    assert model_fits(tiny_samples, tiny)


def test_simulator_rewards_match_the_mdp(tiny, tiny_samples):
    # Mean reward received per (s, a) against R(s, a): a z-test per pair (Bonferroni); pairs
    # whose reward never varied must match exactly.
    n = tiny_samples.samples
    mean = tiny_samples.reward_sum / n
    var = np.maximum(tiny_samples.reward_sq / n - mean**2, 0.0)
    R = tiny.mdp.R
    fixed = var < 1e-18
    assert np.allclose(mean[fixed], R[fixed], atol=1e-9)
    z = np.abs(mean[~fixed] - R[~fixed]) / np.sqrt(var[~fixed] / n[~fixed])
    assert np.all(2 * stats.norm.sf(z) * (~fixed).sum() > ALPHA)


def test_the_check_catches_a_model_off_by_0_02(tiny, tiny_samples):
    # The same samples against an MDP whose slip is 0.02 too high (0.12 each side, 0.76 straight):
    # the pooled test rejects it (its p-value is below 1e-100 at 2,000 samples per pair), while
    # the worst single gap, the old check, stays under 0.05.
    wrong = extract(dataclasses.replace(tiny.config, slip=0.12))
    assert not model_fits(tiny_samples, wrong)
    assert transition_tests(tiny_samples, wrong)[2] < 1e-100


def test_the_check_catches_one_wrong_row(tiny, tiny_samples):
    # A model wrong in one (state, action) only: the intended move 0.06 more likely than it is,
    # one slip 0.06 less. Only that row's test can see it, after Holm's correction.
    cell, action = (0, 2), EAST
    wmdp = extract(layout="tiny")
    P = wmdp.mdp.P.toarray()
    r = wmdp.state(cell, False) * wmdp.mdp.n_actions + action
    straight, side = int(np.argmax(P[r])), int(np.flatnonzero((P[r] > 0) & (P[r] < P[r].max()))[0])
    P[r, straight] += 0.06
    P[r, side] -= 0.06
    wrong = dataclasses.replace(wmdp, mdp=dataclasses.replace(wmdp.mdp, P=sparse.csr_array(P)))
    assert model_fits(tiny_samples, wmdp) and not model_fits(tiny_samples, wrong)


def test_sampling_is_deterministic():
    wmdp = extract(layout="tiny")
    a = sample_transitions(wmdp, samples=5, seed=3)
    b = sample_transitions(wmdp, samples=5, seed=3)
    assert np.array_equal(a.counts, b.counts) and a.steps == b.steps
