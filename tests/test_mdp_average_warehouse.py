"""Average reward on the warehouse: relative value iteration's best delivery rate matches the
exact cycle of its policy and a long simulation of the garment planner in the physics."""

from __future__ import annotations

import numpy as np
import pytest

from envs import warehouse_v0
from envs.warehouse import mdp as extract
from policies.warehouse.planner import ValueIterationPolicy

STEPS = 12_000
BATCHES = 20


@pytest.fixture(scope="module")
def garment():
    wmdp = extract.extract(layout="garment")
    return wmdp, extract.best_delivery_cycle(wmdp)


def test_best_cycle_beats_the_discounted_policy_and_is_its_own_policy_cycle(garment):
    wmdp, best = garment
    assert best.cycle == pytest.approx(48.748, abs=5e-4)  # the independent check's best achievable cycle
    lo, hi = best.cycle_range
    assert lo <= best.cycle <= hi and hi - lo < 1e-8
    assert extract.delivery_cycle(wmdp, best.result.policy).cycle == pytest.approx(best.cycle, abs=1e-7)
    from marl.mdp import value_iteration

    discounted = extract.delivery_cycle(wmdp, value_iteration(wmdp.mdp, tol=1e-8).policy).cycle
    assert discounted == pytest.approx(48.895, abs=5e-4) and discounted > hi


def test_simulated_delivery_rate_matches_the_gain(garment):
    wmdp, best = garment
    env = warehouse_v0.parallel_env(layout="garment", n_robots=1, max_cycles=STEPS + 10, n_rays=0, n_neighbours=0)
    planner = ValueIterationPolicy(env, _solution=best.result)
    observations, _ = env.reset(seed=0)
    deliveries = np.zeros(STEPS)
    for t in range(STEPS):
        was_loaded = bool(env.loaded[0])
        observations, _, _, _, _ = env.step(planner.act(observations))
        deliveries[t] = was_loaded and not env.loaded[0]
    env.close()
    burn = 200  # the first delivery takes longer than a cycle
    batches = deliveries[burn:].reshape(BATCHES, -1).mean(axis=1)  # batch means: the steps are correlated
    rate, se = batches.mean(), batches.std(ddof=1) / np.sqrt(BATCHES)
    assert deliveries.sum() > 200
    assert abs(rate - best.result.gain) <= 3 * se, (rate, best.result.gain, se)
