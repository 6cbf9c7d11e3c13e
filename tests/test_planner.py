"""policies.warehouse.planner: the VI policy's simulated return matches V(start), and nothing tried beats it."""

from __future__ import annotations

import numpy as np
import pytest

from envs import warehouse_v0
from policies.warehouse.planner import NearestStationPolicy, ValueIterationPolicy
from policies.random_policy import RandomPolicy

GAMMA = 0.9
HORIZON = 150  # gamma^150 = 1.4e-7: truncation hardly matters, and the test uses the exact finite-horizon value anyway
EPISODES = 200


def make_env():
    return warehouse_v0.parallel_env(layout="tiny", n_robots=1, max_cycles=HORIZON, n_rays=0, n_neighbours=0)


def discounted_returns(env, policy, episodes: int = EPISODES) -> np.ndarray:
    """Discounted return of each seeded episode from the start cell. Seeds are shared across
    policies, and the env draws one slip number per step whatever the action, so all
    policies see the same random stream (common random numbers)."""
    returns = np.zeros(episodes)
    agent = env.possible_agents[0]
    for episode in range(episodes):
        observations, _ = env.reset(seed=episode)
        discount = 1.0
        while env.agents:
            observations, rewards, _, _, _ = env.step(policy.act(observations))
            returns[episode] += discount * rewards[agent]
            discount *= GAMMA
    return returns


def finite_horizon_value(planner: ValueIterationPolicy, horizon: int) -> float:
    """E[sum_{t < horizon} gamma^t r_t] from the start state under the planner's policy, exactly."""
    mdp = planner.wmdp.mdp
    P_pi = mdp.policy_matrix(planner.table)
    R_pi = mdp.R[np.arange(mdp.n_states), planner.table]
    V = np.zeros(mdp.n_states)
    for _ in range(horizon):
        V = R_pi + GAMMA * (P_pi @ V)
    return float(V[planner.wmdp.start_state])


@pytest.fixture(scope="module")
def env():
    return make_env()


@pytest.fixture(scope="module")
def planner(env):
    return ValueIterationPolicy(env, gamma=GAMMA)


@pytest.fixture(scope="module")
def planner_returns(env, planner):
    return discounted_returns(env, planner)


def test_start_is_the_spawn_cell(env, planner):
    env.reset(seed=0)
    assert env.robot_cells == [(2, 0)] and env.loaded == [False]
    assert planner.wmdp.label(planner.wmdp.start_state) == ((2, 0), False)


def test_simulated_return_matches_v_start(env, planner, planner_returns):
    v_start = planner.start_value
    v_horizon = finite_horizon_value(planner, HORIZON)
    assert abs(v_horizon - v_start) < 1e-5  # the episode cut-off is negligible at gamma 0.9
    mean = planner_returns.mean()
    se = planner_returns.std(ddof=1) / np.sqrt(len(planner_returns))
    print(f"\nV(start) = {v_start:.4f}; simulated mean discounted return = {mean:.4f} +- {se:.4f} (SE, {EPISODES} episodes)")
    assert se > 0
    assert abs(mean - v_horizon) <= 3 * se


def test_no_other_policy_beats_it(env, planner, planner_returns):
    others = {"random": RandomPolicy(env, seed=0), "nearest station": NearestStationPolicy(env)}
    best = planner_returns.mean()
    for name, policy in others.items():
        returns = discounted_returns(env, policy)
        print(f"\n{name}: mean discounted return {returns.mean():.4f} (planner {best:.4f})")
        assert returns.mean() <= best, name
    # The exact values say the same (no sampling noise): the heuristic's V is below V* at the start.
    mdp = planner.wmdp.mdp
    from marl.mdp import evaluate_policy

    heuristic = np.array(
        [NearestStationPolicy(env)._best_move(*planner.wmdp.label(s)) for s in range(mdp.n_states)], dtype=np.int64
    )
    assert evaluate_policy(mdp, heuristic)[planner.wmdp.start_state] <= planner.start_value + 1e-9


def test_planner_acts_for_every_agent_of_a_fleet():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=3, max_cycles=20)
    observations, _ = env.reset(seed=1)
    planner = ValueIterationPolicy(env, gamma=GAMMA)
    actions = planner.act(observations)
    assert set(actions) == set(env.possible_agents)
    for i, agent in enumerate(env.possible_agents):
        assert actions[agent] == planner.table[planner.wmdp.state(env.robot_cells[i], env.loaded[i])]
    env.step(actions)


def test_save_and_load_round_trip(env, planner, tmp_path):
    path = planner.save(tmp_path / "planner.json")
    loaded = ValueIterationPolicy.load(path, env=env)
    assert np.array_equal(loaded.table, planner.table)
    assert loaded.start_value == planner.start_value
    other = warehouse_v0.parallel_env(layout="tiny", n_robots=1, slip=0.2)
    with pytest.raises(ValueError, match=r"solved for another warehouse \(differs in \['slip'\]\)"):
        ValueIterationPolicy.load(path, env=other)
    (tmp_path / "junk.json").write_text("{}")
    with pytest.raises(ValueError, match="is not a saved ValueIterationPolicy"):
        ValueIterationPolicy.load(tmp_path / "junk.json", env=env)
    with pytest.raises(ValueError, match="no file at"):
        ValueIterationPolicy.load(tmp_path / "missing.json", env=env)


def test_policy_iteration_gives_the_same_table(env, planner):
    pi = ValueIterationPolicy(env, gamma=GAMMA, method="pi")
    assert np.max(np.abs(pi.solution.V - planner.solution.V)) <= 1e-7
    with pytest.raises(ValueError, match="method: must be 'vi'"):
        ValueIterationPolicy(env, method="qlearning")
